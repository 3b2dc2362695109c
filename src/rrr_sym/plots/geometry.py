"""Where an arm is drawn: the plane a planar arm moves in, and equal scales for one that moves in 3D.

An arm whose frame origins stay in one plane over the whole run
(`motion_plane`) is drawn in 2D, in that plane (`in_plane` gives its
coordinates); any other is drawn in 3D with equal axis scales
(`equal_scales`).  The tool-path figure and the animation both draw so.
"""
from __future__ import annotations

import numpy as np

__all__ = ["PLANAR_TOLERANCE", "motion_plane", "in_plane", "equal_scales"]

#: Frame origins within this fraction of the motion's extent of one plane make a planar arm (`motion_plane`).
PLANAR_TOLERANCE = 1e-6


def motion_plane(points, tolerance: float = PLANAR_TOLERANCE):
    """The plane the points stay in, or None: ``(origin, u, v, names)`` for drawing a planar arm in 2D.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Positions (m), e.g. every frame origin at every sample (``model.frame_origins(result.q)``).
    tolerance : float
        Largest distance from the plane, as a fraction of the points' extent.

    Returns
    -------
    tuple or None
        None if the points span 3D. Otherwise ``origin`` (3,), ``u``, ``v``
        (orthonormal, (3,)) with a point p drawn at ``((p - origin) u, (p - origin) v)``,
        and ``names`` of the two axes: ``("x", "y")``, ``("x", "z")``,
        ``("y", "z")`` for a plane parallel to a coordinate plane (``origin``
        is then 0, so the coordinates are the base frame's), else ``("u", "v")``.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        return None
    extent = float(np.ptp(p, axis=0).max())
    tol = tolerance * extent
    eye = np.eye(3)
    for k, names in ((2, ("x", "y")), (1, ("x", "z")), (0, ("y", "z"))):
        if np.ptp(p[:, k]) <= tol:  # a plane of constant x, y or z: draw in the base frame's coordinates
            u, v = (eye[i] for i in range(3) if i != k)
            return np.zeros(3), u, v, names
    centre = p.mean(axis=0)
    vt = np.linalg.svd(p - centre, full_matrices=False)[2]
    if np.abs((p - centre) @ vt[2]).max() <= tol:
        return centre, vt[0], vt[1], ("u", "v")
    return None


def in_plane(points, plane):
    """The coordinates ``(x, y)`` of points in a plane of `motion_plane`, each of shape (...).

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Positions (m).
    plane : tuple
        ``(origin, u, v, names)`` as `motion_plane` returns it.
    """
    origin, u, v, _ = plane
    d = np.asarray(points, dtype=float) - origin
    return d @ u, d @ v


def equal_scales(ax, points):
    """Equal x, y, z scales on a 3D axis: limits of one span around the points, and a cubic box.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.axes3d.Axes3D
    points : array_like, shape (..., 3)
        Positions (m) the axis must show.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.08, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))

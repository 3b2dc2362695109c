"""The GIF of an arm following a simulated motion.

`animate` draws every frame's still parts once and only the arm, its trace
and the clock per frame (`matplotlib` redraws the whole figure otherwise); an
arm moving in one plane (`rrr_sym.plots.geometry.motion_plane`) is drawn in
2D in that plane.
"""
from __future__ import annotations

import pathlib

import numpy as np

from .geometry import equal_scales, in_plane, motion_plane
from .style import controller_title, pyplot

__all__ = ["animate"]


def animate(result, model, path: pathlib.Path, fps: int = 25) -> pathlib.Path:
    """A GIF of the arm following the motion (matplotlib's PillowWriter); returns ``path``.

    Every frame has labelled axes (m, equal scales) and the time; an arm
    moving in one plane (`motion_plane`) is drawn in 2D in that plane.

    Parameters
    ----------
    result : SimulationResult
    model : rrr_sym.Model
        For the arm's frames and tool positions.
    path : pathlib.Path
        The GIF to write.
    fps : int
        Frames per second (the samples are thinned to match).
    """
    plt = pyplot()
    step = max(1, int(round(1.0 / (fps * result.dt)))) if result.dt else 1
    frames = np.arange(0, len(result.t), step)
    if frames[-1] != len(result.t) - 1:
        frames = np.append(frames, len(result.t) - 1)
    origins = model.frame_origins(result.q)
    arms = origins[frames]
    tool = origins[:, -1]
    plane = motion_plane(origins)
    title = f"{model.name} — {controller_title(result)}"
    if plane is not None:
        fig, ax = plt.subplots(figsize=(5, 5))
        x, y = in_plane(arms, plane)
        tx, ty = in_plane(tool, plane)
        ax_, ay_ = in_plane(origins, plane)
        centre = ((ax_.min() + ax_.max()) / 2, (ay_.min() + ay_.max()) / 2)
        half = max(float(np.ptp(ax_)), float(np.ptp(ay_)), 1e-3) / 2 * 1.1
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{plane[3][0]} (m)")
        ax.set_ylabel(f"{plane[3][1]} (m)")
        ax.grid(alpha=0.3)
        (line,) = ax.plot([], [], "-o", color="0.2", lw=3, ms=4)
        (trace,) = ax.plot([], [], color="C0", lw=1)

        def put(k, upto):
            line.set_data(x[k], y[k])
            trace.set_data(tx[:upto], ty[:upto])
    else:
        fig = plt.figure(figsize=(5.4, 5.4))
        ax = fig.add_subplot(projection="3d")
        equal_scales(ax, origins)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        (line,) = ax.plot([], [], [], "-o", color="0.2", lw=3, ms=4)
        (trace,) = ax.plot([], [], [], color="C0", lw=1)

        def put(k, upto):
            line.set_data_3d(*arms[k].T)
            trace.set_data_3d(tool[:upto, 0], tool[:upto, 1], tool[:upto, 2])
    fig.suptitle(title, fontsize="medium")
    clock = ax.set_title("t = 0.00 s")
    fig.tight_layout()
    _write_gif(fig, (line, trace, clock), len(frames), lambda k: (put(k, frames[k] + 1),
               clock.set_text(f"t = {result.t[frames[k]]:.2f} s")), path, fps)
    plt.close(fig)
    return path


def _write_gif(fig, moving, count, update, path, fps):
    """Draw the still parts of ``fig`` once, then per frame only the ``moving`` artists, into a GIF.

    matplotlib's animation writers redraw the whole figure (axes, ticks,
    labels) for every frame, most of the time of a GIF; here the background
    is kept as pixels and restored under each frame.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = FigureCanvasAgg(fig)
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for k in range(count):
        canvas.restore_region(background)
        update(k)
        for artist in moving:
            fig.draw_artist(artist)
        frames.append(Image.fromarray(np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])))
    # one palette, from the last frame (the whole trace drawn), for every frame: quantizing each is slow
    palette = frames[-1].quantize(colors=64, dither=Image.Dither.NONE)
    images = [frame.quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]
    images[0].save(str(path), format="GIF", save_all=True, append_images=images[1:],
                   duration=int(round(1000 / fps)), loop=0)

"""Every figure of the package: a simulation's (the seed paper's Figs 8-11 and more), comparisons, tuning, studies.

Each function takes a `SimulationResult` and returns a matplotlib Figure;
`save_all` writes them one per file (`SimulationResult.plot` draws them too),
`compare` overlays several runs, `tune_figures` draws a tuning's before and
after, `plot_study` a study's run table (heat maps, lines, histograms and
empirical CDFs of a metric over the study's axes). The command line selects the Agg backend unless asked to ``--show``
the figures.

Every figure shows each joint in its own unit (`rrr_sym.model.units.JointUnits`):
deg (or rad), deg/s, N m for a revolute joint; m, m/s, N for a prismatic one.
``units`` is a `JointUnits`, or ``"deg"``/``"rad"`` with the joint types of
the model (or of the result's ``joint_types``).

How the figures are drawn, so that a reader sees what happened:

- the desired motion is a wide light band under a thin line of the actual one
  (both stay visible when they coincide);
- axes are scaled to the data; a torque limit is drawn (and in the legend)
  when it is within `LIMIT_REACH` times the joint's peak torque, otherwise the
  legend says ``limit ±10 N m, off scale``; ``demanded`` appears where the
  demand was saturated;
- titles name the controller (``Joint torque — ctc (computed torque)``);
- the tool path is drawn in 3D with equal axis scales, with top (x-y) and side
  (x-z) views; an arm whose frame origins stay in one plane over the whole run
  (`motion_plane`) is drawn in 2D, in that plane. So is its animation.

The figures live in one module per job: `run` (one simulation), `animation`
(its GIF), `comparison` (several runs), `tune` (a gain tuning), `study` (a
study's run table); `style` and `geometry` hold what they share.
"""
from __future__ import annotations

from .._core.text import text_table
from .animation import animate
from .comparison import COMPARISONS, compare, compare_metrics, compare_table
from .geometry import PLANAR_TOLERANCE, motion_plane
from .run import ADAPTIVE_FIGURES, FIGURES, LABELLED_PARAMETERS, figure, save_all
from .study import (CELL_LABELS, ECDF_POINTS, MAX_TICKS, STUDY_BINS, STUDY_DECADES, STUDY_FAILURES, plot_study,
                    study_figure)
from .style import CONTROLLER_NAMES, LIMIT_REACH
from .tune import tune_figures

__all__ = ["FIGURES", "ADAPTIVE_FIGURES", "COMPARISONS", "CONTROLLER_NAMES", "LIMIT_REACH", "text_table", "figure",
           "save_all", "animate", "motion_plane", "compare", "compare_metrics", "compare_table",
           "tune_figures", "study_figure", "plot_study"]

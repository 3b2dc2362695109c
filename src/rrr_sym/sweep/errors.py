"""The two errors of a study: one that cannot be run (bad input), and one stopped by a fault."""
from __future__ import annotations

from ..errors import RunFailed
from ..task import TaskError

__all__ = ["StudyError", "StudyFailed"]


class StudyError(TaskError):
    """A study that cannot be run: a one-line message naming the file, the key and what was expected
    (a `rrr_sym.task.TaskError`, as a bad task file's)."""


class StudyFailed(RunFailed):
    """A study stopped by a fault (not by its runs: a diverged run is a row)."""

"""Aligned text tables: the one layout of the tables the commands and reports print.

`text_table` lays out the metric tables of ``rrr-simulate`` and ``rrr-tune``,
the comparison of `rrr_sym.plots.compare_table` and a study's summary
(`rrr_sym.sweep.report.summary_text`).  It draws nothing, so the plotting and
the report modules share it without importing each other.
"""
from __future__ import annotations

__all__ = ["text_table"]


def text_table(rows, indent: str = "") -> list[str]:
    """Rows of cells (strings) as aligned lines: the first column left-aligned, the others right-aligned.

    The one layout of the tables the commands print (metrics, comparisons, tuning results).

    Parameters
    ----------
    rows : sequence of sequence of str
        Every row with the same number of cells.
    indent : str
        Put before every line.

    Returns
    -------
    list of str
        One line per row, without trailing spaces.
    """
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    return [indent + "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                               for c, (cell, w) in enumerate(zip(r, widths))).rstrip() for r in rows]

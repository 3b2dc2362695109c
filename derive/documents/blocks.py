"""The document model of the equations documents: blocks that both the LaTeX and the Markdown renderer print.

A document is a list of blocks: `Heading`, `Contents` (the table of
contents), `Para` (prose), `Equations` (one aligned block of displayed
equations) and `Table`.  Prose is a `Text` of pieces built by `prose`,
`math` and `code` (and ``("u", unit)`` for a unit); `numbered_sections` gives
the numbers both renderers print.
"""
from __future__ import annotations

__all__ = ["Text", "prose", "math", "code", "Heading", "Contents", "Para", "Equations", "Table", "numbered_sections"]


class Text:
    """A run of prose: ("t", text), ("m", inline math), ("c", code name) and ("u", unit) pieces."""

    def __init__(self, *pieces):
        self.pieces = list(pieces)


def prose(text):
    """Prose."""
    return ("t", text)


def math(tex):
    """Inline math."""
    return ("m", tex)


def code(text):
    """A name, in typewriter type."""
    return ("c", text)


class Heading:
    """A heading: level 0 the title, 1 a numbered section, 2 a numbered subsection."""

    def __init__(self, level: int, text: Text):
        self.level, self.text = level, text


class Contents:
    """The table of contents: a linked list of the sections that follow."""


class Para:
    """A paragraph of prose."""

    def __init__(self, text: Text):
        self.text = text


class Equations:
    """Displayed equations: rows of (lhs, [line, ...]); one aligned block."""

    def __init__(self, rows):
        self.rows = rows


class Table:
    """A table: headers and rows of `Text` cells; ``spec`` is the LaTeX column spec."""

    def __init__(self, spec: str, headers, rows):
        self.spec, self.headers, self.rows = spec, headers, rows


def numbered_sections(blocks) -> list[tuple[int, str, Text]]:
    """The numbered sections and subsections: (level, number, title), in order."""
    out = []
    section = subsection = 0
    for block in blocks:
        if isinstance(block, Heading) and block.level >= 1:
            if block.level == 1:
                section += 1
                subsection = 0
                out.append((1, f"{section}", block.text))
            else:
                subsection += 1
                out.append((2, f"{section}.{subsection}", block.text))
    return out

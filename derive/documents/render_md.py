"""The equations documents as GitHub-flavoured Markdown, with ``$$`` math blocks and pipe tables."""
from __future__ import annotations

import re

from .blocks import Contents, Equations, Heading, Para, Table, Text, numbered_sections

__all__ = ["render_md"]


_MD_SPECIAL = set("\\`*_[]|#$")


def _md_text(text: str) -> str:
    """Escape prose for Markdown (``<`` only where it could open an HTML tag)."""
    out = []
    for k, ch in enumerate(text):
        after = text[k + 1 : k + 2]
        if ch in _MD_SPECIAL or (ch == "<" and (after.isalpha() or after in ("/", "!", "?"))):
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


def _text_md(text: Text, cell: bool = False) -> str:
    out = []
    for kind, s in text.pieces:
        if kind == "t":
            out.append(_md_text(s))
        elif kind == "m":
            out.append(f"${s}$")
        elif kind == "c":
            out.append(f"`{s}`")
        else:  # unit
            out.append(_md_text(s))
    joined = "".join(out)
    return joined.replace("|", r"\|") if cell else joined


def _md_comment_line(line: str) -> str:
    """A banner line inside an HTML comment, which ``-->`` (or ``--!>``) would end."""
    while "-->" in line or "--!>" in line:
        line = line.replace("-->", "- ->").replace("--!>", "- -!>")
    return line.rstrip()


def _md_anchor(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def render_md(blocks, banner) -> str:
    """The Markdown source of a document.

    Parameters
    ----------
    blocks : list
        The document's blocks (`derive.documents.blocks`).
    banner : list of str
        Lines that open the file in one ``<!-- ... -->`` comment.
    """
    out = ["<!--", *(_md_comment_line(line) for line in banner), "-->", ""]
    sections = iter(numbered_sections(blocks))
    toc = numbered_sections(blocks)
    for block in blocks:
        if isinstance(block, Heading):
            if block.level == 0:
                out += [f"# {_text_md(block.text)}", ""]
            else:
                _, number, _ = next(sections)
                marks = "##" if block.level == 1 else "###"
                out += [f"{marks} {number}. {_text_md(block.text)}", ""]
        elif isinstance(block, Contents):
            out.append("**Contents**")
            out.append("")
            for level, number, text in toc:
                title = f"{number}. {_text_md(text)}"
                indent = "  " if level == 2 else ""
                out.append(f"{indent}- [{title}](#{_md_anchor(title)})")
            out.append("")
        elif isinstance(block, Para):
            out += [_text_md(block.text), ""]
        elif isinstance(block, Equations):
            out += ["$$", r"\begin{aligned}"]
            rows = []
            for lhs, lines in block.rows:
                body = [f"{lhs} &= {lines[0]}"] + [rf"&\quad {line}" for line in lines[1:]]
                rows.append(" \\\\\n".join(body))
            out.append(" \\\\[0.5ex]\n".join(rows))
            out += [r"\end{aligned}", "$$", ""]
        elif isinstance(block, Table):
            out.append("| " + " | ".join(_text_md(h, cell=True) for h in block.headers) + " |")
            aligns = {"l": ":---", "r": "---:", "c": ":---:"}
            spec = re.sub(r"p\{[^}]*\}", "l", block.spec)
            out.append("| " + " | ".join(aligns.get(ch, "---") for ch in spec) + " |")
            for row in block.rows:
                out.append("| " + " | ".join(_text_md(c, cell=True) for c in row) + " |")
            out.append("")
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n"

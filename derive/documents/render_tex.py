"""The equations documents as LaTeX: a stand-alone ``article`` that compiles with one plain ``pdflatex`` pass.

Only ``amsmath``, ``geometry`` and ``hyperref`` of texlive-latex-base are
used; prose is escaped to ASCII and LaTeX commands, tables are cut every
`TABLE_ROWS` rows (a ``tabular`` does not break across pages).
"""
from __future__ import annotations

import re
import unicodedata

from .blocks import Contents, Equations, Heading, Para, Table, Text, numbered_sections

__all__ = ["render_tex", "TABLE_ROWS"]


_TEX_ESCAPES = {
    "\\": r"\textbackslash{}",
    "{": r"\{",
    "}": r"\}",
    "_": r"\_",
    "^": r"\^{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "~": r"\textasciitilde{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "|": r"\textbar{}",
    '"': "''",
}

_UNICODE_TEX = {
    "\u2013": "--",
    "\u2014": "---",
    "\u2018": "`",
    "\u2019": "'",
    "\u201c": "``",
    "\u201d": "''",
    "\u00a0": "~",
    "\u00b2": r"\textsuperscript{2}",
    "\u00b3": r"\textsuperscript{3}",
    "\u00b0": r"\ensuremath{^\circ}",
    "\u00b5": r"\ensuremath{\mu}",
    "\u03bc": r"\ensuremath{\mu}",
    "\u00b1": r"\ensuremath{\pm}",
    "\u00d7": r"\ensuremath{\times}",
    "\u2212": "-",
}


def _tex_text(text: str) -> str:
    """Escape prose for LaTeX; non-ASCII characters become ASCII or LaTeX commands."""
    out = []
    for ch in text:
        if ch in _TEX_ESCAPES:
            out.append(_TEX_ESCAPES[ch])
        elif ord(ch) < 128:
            out.append(ch if ch.isprintable() else " ")
        elif ch in _UNICODE_TEX:
            out.append(_UNICODE_TEX[ch])
        else:
            base = unicodedata.normalize("NFKD", ch)
            accents = {"\u0301": "'", "\u0300": "`", "\u0308": '"', "\u0302": "^", "\u0303": "~", "\u0327": "c"}
            if len(base) == 2 and base[0].isascii() and base[1] in accents:
                cmd = accents[base[1]]
                out.append(rf"\{cmd}{{{base[0]}}}" if cmd != "c" else rf"\c{{{base[0]}}}")
            else:
                ascii_ = "".join(c for c in base if c.isascii() and c.isprintable())
                out.append(_tex_text(ascii_) if ascii_ else "?")
    return "".join(out)


def _render_code_tex(s):
    return rf"\texttt{{{_tex_text(s)}}}"


def _unit_tex(unit: str) -> str:
    parts = []
    for tok in unit.split():
        m = re.fullmatch(r"(.*?)\^(-?\d+)", tok)
        if m:
            parts.append(f"{_tex_text(m.group(1))}$^{{{m.group(2)}}}$")
        else:
            parts.append(_tex_text(tok))
    return r"\,".join(parts)


def _text_tex(text: Text) -> str:
    out = []
    for kind, s in text.pieces:
        if kind == "t":
            out.append(_tex_text(s))
        elif kind == "m":
            out.append(f"${s}$")
        elif kind == "c":
            out.append(_render_code_tex(s))
        else:  # unit
            out.append(_unit_tex(s))
    return "".join(out)


#: Rows per table in the .tex file: a ``tabular`` does not break across pages, and
#: ``longtable`` would need a second pdflatex pass.
TABLE_ROWS = 36


def render_tex(blocks, banner, stem: str) -> str:
    """The LaTeX source of a document.

    Parameters
    ----------
    blocks : list
        The document's blocks (`derive.documents.blocks`).
    banner : list of str
        Lines that open the file as ``% `` comments.
    stem : str
        The file name without ``.tex``, for the build line of the banner.
    """
    out = [f"% {line}".rstrip() for line in banner]
    out.append(f"% build: pdflatex {stem}.tex (one pass), or make pdf")
    out += [
        r"\documentclass[10pt]{article}",
        r"\usepackage[margin=2cm]{geometry}",
        r"\usepackage{amsmath}",
        r"\usepackage[bookmarks=false,hidelinks]{hyperref}",
        r"\allowdisplaybreaks",
        r"\setlength{\parindent}{0pt}",
        r"\setlength{\parskip}{0.6ex}",
        r"\begin{document}",
        "",
    ]
    sections = iter(numbered_sections(blocks))
    toc = numbered_sections(blocks)
    for block in blocks:
        if isinstance(block, Heading):
            if block.level == 0:
                out += [r"\begin{center}", rf"\Large\bfseries {_text_tex(block.text)}", r"\end{center}", ""]
            else:
                _, number, _ = next(sections)
                command = r"\section" if block.level == 1 else r"\subsection"
                out += [rf"\hypertarget{{s{number}}}{{}}{command}{{{_text_tex(block.text)}}}", ""]
        elif isinstance(block, Contents):
            out.append(r"\textbf{Contents}\\")
            for level, number, text in toc:
                indent = r"\quad " if level == 2 else ""
                out.append(rf"{indent}\hyperlink{{s{number}}}{{{number}\enspace {_text_tex(text)}}}\\")
            out.append("")
        elif isinstance(block, Para):
            out += [_text_tex(block.text), ""]
        elif isinstance(block, Equations):
            out.append(r"\begin{align*}")
            rows = []
            for lhs, lines in block.rows:
                body = [f"{lhs} &= {lines[0]}"] + [rf"&\quad {line}" for line in lines[1:]]
                rows.append(" \\\\\n".join(body))
            out.append(" \\\\[0.5ex]\n".join(rows))
            out += [r"\end{align*}", ""]
        elif isinstance(block, Table):
            head = " & ".join(_text_tex(h) for h in block.headers) + r" \\"
            for start in range(0, max(len(block.rows), 1), TABLE_ROWS):
                out += [r"\begin{center}", rf"\begin{{tabular}}{{{block.spec}}}", r"\hline", head, r"\hline"]
                for row in block.rows[start : start + TABLE_ROWS]:
                    out.append(" & ".join(_text_tex(c) for c in row) + r" \\")
                out += [r"\hline", r"\end{tabular}", r"\end{center}", ""]
    out.append(r"\end{document}")
    return "\n".join(out) + "\n"

"""The equations of a model as a document: what ``Model.equations`` returns.

`python -m derive` writes each model's equations twice: ``equations.md`` /
``equations.tex`` in symbols (every parameter kept, as the generated
functions take it) and ``equations_numeric.md`` / ``equations_numeric.tex``
with the robot file's numbers substituted.  This module reads those files;
it does not import SymPy.
"""
from __future__ import annotations

import dataclasses
import pathlib
import re

__all__ = ["Equations", "read_equations"]

_DISPLAY = re.compile(r"^\$\$\n(.*?)\n\$\$$", re.S | re.M)


@dataclasses.dataclass(frozen=True)
class Equations:
    """A model's equations document.

    Attributes
    ----------
    markdown : str
        The Markdown document (GitHub-flavoured, ``$$`` display math).
    latex : str
        The stand-alone LaTeX document (``pdflatex`` compiles it in one pass).
    markdown_path, latex_path : pathlib.Path
        The files they were read from.
    numeric : bool
        True for the document with the robot file's numbers substituted.

    Notes
    -----
    In Jupyter the object shows as its Markdown (``_repr_markdown_``);
    ``_repr_latex_`` gives the displayed equations alone, for front ends that
    render LaTeX but not Markdown.  ``str()`` is the Markdown text.
    """

    markdown: str
    latex: str
    markdown_path: pathlib.Path
    latex_path: pathlib.Path
    numeric: bool

    def _repr_markdown_(self) -> str:
        return self.markdown

    def _repr_latex_(self) -> str:
        return "\n\n".join(f"$${block}$$" for block in _DISPLAY.findall(self.markdown))

    def __str__(self) -> str:
        return self.markdown

    def __repr__(self) -> str:
        kind = "numeric" if self.numeric else "symbolic"
        return f"<rrr_sym.Equations ({kind}) {str(self.markdown_path)!r}>"


def read_equations(folder, numeric: bool = False) -> Equations:
    """The equations document of the model in ``folder``.

    Raises
    ------
    TypeError
        ``numeric`` is not a bool.
    FileNotFoundError
        The folder has no such document (a model derived before the numeric
        document existed): the message says how to regenerate it.
    """
    if not isinstance(numeric, bool):
        raise TypeError(f"equations: numeric must be True or False, got {numeric!r}")
    folder = pathlib.Path(folder)
    stem = "equations_numeric" if numeric else "equations"
    paths = (folder / f"{stem}.md", folder / f"{stem}.tex")
    texts = []
    for path in paths:
        try:
            texts.append(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FileNotFoundError(
                f"equations: {path} does not exist; derive the model again "
                f"(make derive, or python -m derive ROBOT.toml --out DIR) to write it"
            ) from None
    return Equations(texts[0], texts[1], paths[0], paths[1], numeric)

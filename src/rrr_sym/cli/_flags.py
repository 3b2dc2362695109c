"""The flags of the task keys, for the command lines' argparse parsers."""
from __future__ import annotations

import argparse
import re

from ..task import CONST_FLAGS, KEYS, flag_of


def add_flags(parser: argparse.ArgumentParser, names, keys=None) -> None:
    """Add the flags of ``names`` to ``parser``; values stay strings, checked later by `rrr_sym.task.resolve`.

    ``keys`` (e.g. `rrr_sym.task.PLAN_KEYS`) wins over `rrr_sym.task.KEYS` for the names it holds.
    """
    for name in names:
        key = (keys or {}).get(name) or KEYS[name]
        if name in CONST_FLAGS:
            flag, const, text = CONST_FLAGS[name]
            parser.add_argument(flag, dest=name, action="store_const", const=const, default=None, help=text)
            continue
        kwargs = {"dest": name, "help": key.help, "default": None}
        if key.kind == "choice":
            kwargs["choices"] = key.options
        if key.kind in ("joints", "scenarios"):
            kwargs["nargs"] = "+"
        elif key.kind == "poses":
            kwargs["nargs"], kwargs["action"] = "+", "append"
        elif key.kind == "numbers":
            kwargs["nargs"] = key.size
        if key.metavar is not None:
            kwargs["metavar"] = key.metavar
        parser.add_argument(key.flag, **kwargs)


def in_flags(text: str, names) -> str:
    """A library message with the argument names among ``names`` as the flags that set them.

    ``max_iter`` becomes ``--max-iter``, and ``position_limits='stop'`` becomes ``--position-limits stop``;
    a name in quotes (a task file's ``key 'max_iter'``) stays as it is.
    """
    if not names:
        return text
    pattern = r"(?<!['\"])\b(" + "|".join(map(re.escape, names)) + r")\b(?:=(['\"])([^'\"]*)\2)?"
    return re.sub(pattern, lambda m: flag_of(m[1]) + (f" {m[3]}" if m[2] else ""), text)

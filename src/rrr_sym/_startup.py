"""Signals that arrive while a command of the package is still importing (standard library only).

``python -m rrr_sym.plan`` imports the package, NumPy, CasADi and SciPy
before its ``main`` runs and takes over Ctrl-C and SIGTERM
(`rrr_sym.cli._process.run_command`); a signal in that second would print a
KeyboardInterrupt traceback from inside an import.  When the process is one
of the package's commands (``python -m rrr_sym.<module>`` or an ``rrr-*``
console script), `quiet_while_importing` makes such a signal end it at once
with the command's own exit code and word (130 ``interrupted``, 143
``terminated``): nothing has been written yet.  Imported as a library, the
package leaves the signals alone.
"""
from __future__ import annotations

import os
import signal
import sys


def _is_command() -> bool:
    argv = getattr(sys, "orig_argv", None) or []
    if "-m" in argv[:-1]:
        module = argv[argv.index("-m") + 1]
        return module == "rrr_sym" or module.startswith("rrr_sym.")
    return os.path.basename(sys.argv[0] if sys.argv else "").startswith("rrr-")


def _exit(code: int, word: str):
    def handler(signum, frame):
        try:
            sys.stderr.write(f"{word}\n")
            sys.stderr.flush()
        finally:
            os._exit(code)

    return handler


def quiet_while_importing() -> None:
    """In a command's process (see the module docstring), Ctrl-C and SIGTERM exit at once, quietly, until the
    command installs its own handling."""
    if not _is_command() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return
    signal.signal(signal.SIGINT, _exit(130, "interrupted"))
    signal.signal(signal.SIGTERM, _exit(128 + signal.SIGTERM, "terminated"))

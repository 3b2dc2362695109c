"""The command lines: ``python -m rrr_sym.simulate``, ``tune``, ``plan``, ``identify`` and ``sweep``.

Each is thin: argparse, the task (`rrr_sym.task`: one schema for task
files, gains files and flags), the library call, and the outputs written
atomically (`_process.staged_outputs`); `_process.run_command` turns how a
run ends into its exit code.  The library never imports this package.
"""

"""The command lines ``python -m rrr_sym.simulate`` and ``python -m rrr_sym.tune``.

`task` holds the one schema both read their task files, gains files and
flags through; `simulate` and `tune` are thin: check the whole task, run
the library, write the outputs atomically (`rrr_sym._files.staged_files`).
"""

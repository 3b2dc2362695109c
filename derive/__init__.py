"""Build time: a robot file (TOML) derived by SymPy into the dynamics and emitted as CasADi, C and documents.

The only file I/O is in `derive.__main__` (``python -m derive``, ``make derive``).
"""

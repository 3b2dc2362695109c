"""``python -m rrr_sym.sweep``: the study command line (`rrr_sym.cli.sweep`)."""
from ..cli.sweep import main

if __name__ == "__main__":  # not when a walk over the package imports this module
    raise SystemExit(main())

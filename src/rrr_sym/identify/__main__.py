"""``python -m rrr_sym.identify``: the identification command line (`rrr_sym.cli.identify`)."""
from ..cli.identify import main

if __name__ == "__main__":  # not when a walk over the package imports this module
    raise SystemExit(main())

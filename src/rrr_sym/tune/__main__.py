"""``python -m rrr_sym.tune``: the command line of `rrr_sym.cli.tune`."""
from ..cli.tune import main

if __name__ == "__main__":  # importing this module (a walk over the package) does not run the command
    raise SystemExit(main())

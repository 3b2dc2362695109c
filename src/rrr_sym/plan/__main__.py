"""``python -m rrr_sym.plan``: the command line of `rrr_sym.cli.plan`."""
from ..cli.plan import main

if __name__ == "__main__":  # importing this module (a walk over the package) does not run the command
    raise SystemExit(main())

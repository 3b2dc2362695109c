"""``python -m rrr_sym.simulate``: the command line of `rrr_sym.cli.simulate`."""
from ..cli.simulate import main

if __name__ == "__main__":
    raise SystemExit(main())

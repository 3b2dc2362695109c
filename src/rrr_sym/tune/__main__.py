"""``python -m rrr_sym.tune``: the command line of `rrr_sym.cli.tune`."""
from ..cli.tune import main

raise SystemExit(main())

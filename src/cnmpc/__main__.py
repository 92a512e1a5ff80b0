"""``python -m cnmpc``: the same command line as ``cnmpc`` and ``python -m cnmpc.cli``."""

from cnmpc.cli import main

raise SystemExit(main())

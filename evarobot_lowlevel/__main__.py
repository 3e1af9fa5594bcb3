"""`python -m evarobot_lowlevel` is the `evarobot` command line."""

from evarobot_lowlevel.cli import main

raise SystemExit(main())

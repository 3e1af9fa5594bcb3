"""`python -m evarobot_lowlevel.nodes NAME [--ros-args ...]`: start one node (see nodes/entry.py)."""

import sys

from evarobot_lowlevel.nodes.entry import main

sys.exit(main())

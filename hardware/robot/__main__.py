"""``python -m hardware.robot``: the robot daemon (the same as ``bcfrepl-robotd``)."""

import sys

from .robotd import main

sys.exit(main())

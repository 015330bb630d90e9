"""The physical rig of the paper (Sec. 4.1 - 4.2): device drivers, the robot-side daemon, the link.

Laptop side: :mod:`hardware.backends` builds a :class:`bcfrepl.rig.devices.Rig` from a TOML
configuration (servos and power through the daemon, load cell, motion capture, clock
alignment). Robot side: :mod:`hardware.robotd` (``bcfrepl-robotd``) runs on the
Raspberry Pi 4B in the head. :mod:`hardware.emulators` stands in for every device in tests.
"""

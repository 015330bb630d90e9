"""The physical rig of the paper (Sec. 4.1 - 4.2): device drivers, the robot-side daemon, the link.

Robot side (on the Raspberry Pi 4B in the head): :mod:`hardware.robot.robotd` (``bcfrepl-robotd``)
with :mod:`~hardware.robot.protocol`, :mod:`~hardware.robot.servos`, :mod:`~hardware.robot.sensors`,
:mod:`~hardware.robot.clock`, :mod:`~hardware.robot.config`, :mod:`~hardware.robot.keys`, :mod:`~hardware.robot.fakes`
and the servo part of :mod:`~hardware.robot.rig_calibration`. They import numpy, pyzmq and the
device packages (dynamixel-sdk, pyserial, smbus2, gpiod, nidaqmx, tomli-w: inside the drivers
that need them), and of bcfrepl only :mod:`bcfrepl.cpg` (with :mod:`bcfrepl.native`); never
mujoco, dm_control or torch.

Laptop side: :mod:`hardware.laptop.backends` builds a :class:`bcfrepl.rig.devices.Rig` from a TOML
configuration (servos and power through the daemon, load cell, motion capture through
:mod:`~hardware.laptop.natnet`, clock alignment; imports bcfrepl.rig.devices and bcfrepl.params);
:mod:`hardware.laptop.emulators` stands in for every device in tests, its physical world through
bcfrepl.sim (MuJoCo); :mod:`hardware.laptop.measurements` writes the measured blocks of
hardware/README.md through bcfrepl.blocks. bcfrepl reaches this package only through
``importlib`` (bcfrepl.rig.trials, bcfrepl.rig.cli), never by an import statement.
"""

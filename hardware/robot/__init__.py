"""The robot side of the rig (the Raspberry Pi 4B in the head, paper Sec. 4.1): daemon, drivers, protocol.

:mod:`~hardware.robot.robotd` (``bcfrepl-robotd``, or ``python -m hardware.robot``) with
:mod:`~hardware.robot.protocol`, :mod:`~hardware.robot.servos`, :mod:`~hardware.robot.sensors`,
:mod:`~hardware.robot.clock`, :mod:`~hardware.robot.config`, :mod:`~hardware.robot.keys`,
:mod:`~hardware.robot.fakes` and :mod:`~hardware.robot.rig_calibration`. They import numpy,
pyzmq and the device packages (inside the drivers that need them), and of bcfrepl only
:mod:`bcfrepl.cpg` (with :mod:`bcfrepl.native`); never mujoco, dm_control or torch, and nothing
of :mod:`hardware.laptop` (tests/test_architecture.py).
"""

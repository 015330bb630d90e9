"""Physical device backends of the rig (paper Sec. 4): NOT IMPLEMENTED YET (the next issue).

``bcfrepl rig run ... --backend hardware`` loads this file and calls :func:`make_rig`.
Each class below is the place for one real device behind the interfaces of
``bcfrepl.rig.devices``; today each raises ``HardwareNotImplemented`` naming what the
implementation needs. Nothing here talks to hardware, and nothing here is done.
"""
from __future__ import annotations

from bcfrepl.rig.devices import (HardwareNotImplemented, LoadCell, MotionCapture, PowerSensor,  # noqa: F401
                                 Rig, ServoBus)

NEEDS = {
    "servo bus": ("the servo model and protocol (PWM via a PCA9685-type driver, or a serial bus such as "
                  "Dynamixel / LX-16A), port and baud rate, servo IDs head to tail, zero offsets and "
                  "direction of each joint, angle resolution, read-back support"),
    "load cell": ("the data recorder's interface (USB DAQ / serial / file export), sampling rate, channel "
                  "map to Fx Fy Fz, calibration N per volt per axis, axis orientation relative to the robot"),
    "motion capture": ("the camera system's streaming protocol (e.g. NatNet / VRPN / vendor SDK), host and "
                       "port, rigid-body name of the head markers, the pool frame (origin, axes), latency"),
    "power sensor": ("the sensor (e.g. an INA219/INA226 on the Pi's I2C bus), address, shunt resistance, "
                     "sampling rate, and where it sits (battery or servo rail)"),
    "clock": "a monotonic clock shared by the Pi and the logger, and how device timestamps map onto it",
}


def _missing(device: str):
    raise HardwareNotImplemented(f"the physical {device} backend is not written yet (next issue); "
                                 f"it needs {NEEDS[device]} -- see hardware/README.md")


class HardwareServoBus:  # to implement bcfrepl.rig.devices.ServoBus
    def __init__(self, *args, **kw):
        _missing("servo bus")


class HardwareLoadCell:  # to implement LoadCell
    def __init__(self, *args, **kw):
        _missing("load cell")


class HardwareMocap:  # to implement MotionCapture
    def __init__(self, *args, **kw):
        _missing("motion capture")


class HardwarePowerSensor:  # to implement PowerSensor
    def __init__(self, *args, **kw):
        _missing("power sensor")


def make_rig(mount: str, params, seed: int) -> Rig:
    """The physical rig's devices for one trial (raises until the next issue implements them)."""
    servos = HardwareServoBus()  # raises HardwareNotImplemented
    raise AssertionError("unreachable", servos)

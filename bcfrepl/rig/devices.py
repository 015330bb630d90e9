"""The rig's device interfaces: servo bus, load cell, motion capture, power sensor, clock.

Paper Sec. 4: a Raspberry Pi 4B in the head drives four position servos; on the thrust
rig the head sits on a rod whose load cell feeds an amplifier and a data recorder; four
infrared cameras track markers on the head; the robot draws its power from a battery.
:mod:`bcfrepl.rig.trials` talks only to these interfaces, so a trial runs unchanged on
the simulated twin (:mod:`bcfrepl.rig.sim_twin`) or on the physical devices (backends in
``hardware/``: drivers, the robot daemon, emulators).

Conventions: times in seconds on the rig's clock (t = 0 at the start of the trial);
angles in rad, head to tail; forces in N in the mount frame (x forward, y left, z up);
poses in the pool frame (x, y on the water surface, z up) in metres. Each ``read``
returns every sample that *arrived* since the previous call, as numpy arrays with the
sample's measurement time ``t_s`` and (for devices with transport delay) its arrival
time ``arrival_s``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


class DeviceFault(RuntimeError):
    """A device reports a fault (lost bus, overload, tracking lost ...): the trial stops safely."""


class HardwareNotImplemented(NotImplementedError):
    """The physical backend cannot be loaded (the ``hardware`` package does not import)."""


@dataclass
class Samples:
    """A block of timestamped samples: ``t_s`` (n,), ``arrival_s`` (n,), ``values`` {name: (n, ...)}."""

    t_s: np.ndarray
    arrival_s: np.ndarray
    values: dict

    def __len__(self) -> int:
        return len(self.t_s)


class Clock(ABC):
    """The rig's time. ``wait_until`` blocks (hardware) or advances the physics (twin)."""

    @abstractmethod
    def now_s(self) -> float: ...

    @abstractmethod
    def wait_until(self, t_s: float) -> None: ...


class ServoBus(ABC):
    """The position servos on their bus (Sec. 4.1: position servos in every segment)."""

    n_joints: int
    joint_range_rad: float

    @abstractmethod
    def set_targets(self, angles_rad: np.ndarray) -> None:
        """Send one target per joint (rad), head to tail; clipped to the joint range."""

    @abstractmethod
    def read_angles(self) -> tuple[float, np.ndarray]:
        """(measurement time, angles in rad) as the servos report them now."""

    def safe_pose(self) -> None:
        """Straight body: every target 0 rad."""
        self.set_targets(np.zeros(self.n_joints))


class LoadCell(ABC):
    """The thrust mount's load cell through amplifier and data recorder (Sec. 4.2, Fig. 4)."""

    rate_hz: float

    @abstractmethod
    def tare(self, seconds: float = 0.5) -> np.ndarray:
        """Zero the cell at rest; returns the offsets removed (N, x y z)."""

    @abstractmethod
    def read(self) -> Samples:
        """Force samples since the last call: values ``force_N`` (n, 3)."""


class MotionCapture(ABC):
    """The infrared cameras over the pool tracking the head's markers (Sec. 4.2)."""

    rate_hz: float

    @abstractmethod
    def read(self) -> Samples:
        """Head poses since the last call: values ``position_m`` (n, 3), ``quat_xyzw`` (n, 4),
        ``yaw_rad`` (n,). Frames the cameras missed are absent (gaps)."""


class PowerSensor(ABC):
    """Battery voltage and current of the whole robot (the P_in of eq. 11)."""

    rate_hz: float

    @abstractmethod
    def read(self) -> Samples:
        """Samples since the last call: values ``voltage_V``, ``current_A``, ``power_W`` (n,)."""


@dataclass
class Rig:
    """The devices of one trial. ``load_cell`` is None off the mount, ``mocap`` may be None
    where no cameras are set up."""

    backend: str
    clock: Clock
    servos: ServoBus
    load_cell: LoadCell | None
    mocap: MotionCapture | None
    power: PowerSensor | None
    config: dict  #: the backend's configuration and calibrations (goes into the log's metadata)

    def close(self) -> None:
        for d in (self.servos, self.load_cell, self.mocap, self.power):
            close = getattr(d, "close", None)
            if close is not None:
                close()


def yaw_to_quat_xyzw(yaw_rad: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by ``yaw_rad`` about z, (n, 4)."""
    yaw = np.asarray(yaw_rad, float)
    return np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], axis=-1)


def quat_xyzw_to_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw about z of quaternions (x, y, z, w), (n, 4) -> (n,)."""
    q = np.asarray(q, float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

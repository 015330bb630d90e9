"""The physics core: many BCFbots stepped natively by MuJoCo, each driven by its own CPG.

:class:`BatchSim` couples a :class:`bcfrepl.cpg.CPG` batch with a
``mujoco.batch.Batch`` of the same model. One call of :meth:`BatchSim.run` integrates
the CPGs in C for a chunk of physics steps, then hands MuJoCo the per-step commands
and lets it step every simulation on its thread pool, recording the sensors after each
step. A servo that takes a new set point only every 1 / ``servo_update_rate_hz`` gets its
commands through a zero-order hold (:meth:`BatchSim.hold`, on the whole command array at once).
No Python runs per physics step; the sensor records and commands are bit-identical at
any thread count and for any chunking of the same total, and the time axis agrees to rounding
(a chunked run adds its chunks' durations: ~1e-16 s) (tests/test_sim.py).

Everything that simulates (the gait evaluator, the dm_control tasks' physics, the
TorchRL environment, the rig's simulated twin) goes through this one path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import mujoco.batch
import numpy as np

from .cpg import CPG, CPGConfig
from .model import make_model, midline_site_names
from .params import RobotParams


@dataclass
class SensorLayout:
    """Slices of named quantities in MuJoCo's sensordata vector."""

    slices: dict

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SensorLayout:
        sl = {}
        for i in range(model.nsensor):
            adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
            sl[model.sensor(i).name] = slice(adr, adr + dim)
        return cls(sl)

    def get(self, sensordata: np.ndarray, name: str) -> np.ndarray:
        return sensordata[..., self.slices[name]]

    def stack(self, sensordata: np.ndarray, names: list[str]) -> np.ndarray:
        """(..., len(names), dim) array of several sensors of equal dimension."""
        return np.stack([sensordata[..., self.slices[n]] for n in names], axis=-2)


class Trace:
    """Per-physics-step signals of one run, decoded from sensordata; arrays are (B, T, ...)."""

    def __init__(
        self,
        sensordata: np.ndarray,
        layout: SensorLayout,
        params: RobotParams,
        t0_s: float,
        dt_s: float,
        commands: np.ndarray,
    ):
        self.sensordata, self.layout, self.params = sensordata, layout, params
        T = sensordata.shape[1]
        self.time_s = t0_s + dt_s * (np.arange(T) + 1)  # sensors are read after each step
        self.dt_s = dt_s
        self.unstable = np.zeros(sensordata.shape[0], bool)  #: set by BatchSim.run
        self.joint_cmd_rad = commands  #: CPG output alpha sent to the servos, (B, T, N)
        self._names = [f"{{}}{i + 1}" for i in range(params.n_joints)]

    def _joint(self, prefix):
        return self.layout.stack(self.sensordata, [n.format(prefix) for n in self._names])[..., 0]

    @cached_property
    def joint_pos_rad(self) -> np.ndarray:
        """Measured joint angles, (B, T, N)."""
        return self._joint("q")

    @cached_property
    def joint_vel_rad_s(self) -> np.ndarray:
        return self._joint("qd")

    @cached_property
    def servo_torque_Nm(self) -> np.ndarray:
        """Torque each servo applies to its joint, (B, T, N): its position loop's output less its back-EMF
        (the torque-speed line's damping, modelled as joint damping; 0 for the ideal servo)."""
        b = self.params.servo_back_emf_damping_Nms_per_rad
        tau = self._joint("tau")
        return tau - b * self.joint_vel_rad_s if b > 0 else tau

    @cached_property
    def midline_xyz_m(self) -> np.ndarray:
        """World positions of nose, joints and fin tip, head to tail, (B, T, P, 3)."""
        return self.layout.stack(self.sensordata, [f"pos_{s}" for s in midline_site_names(self.params)])

    @cached_property
    def head_xy_m(self) -> np.ndarray:
        """World position of the head's centre, (B, T, 2)."""
        return self.layout.get(self.sensordata, "pos_head")[..., :2]

    @cached_property
    def head_xaxis(self) -> np.ndarray:
        return self.layout.get(self.sensordata, "head_xaxis")

    @cached_property
    def mount_force_N(self) -> np.ndarray:
        """Force the robot exerts on the mount, world frame (x forward), (B, T, 2).

        Minus the load cell's force on the head: positive Fx pushes the mount forward.
        """
        if "loadcell_x" not in self.layout.slices:
            raise AttributeError("no mount in this model (mount='swim')")
        return -np.concatenate(
            [self.layout.get(self.sensordata, "loadcell_x"), self.layout.get(self.sensordata, "loadcell_y")], axis=-1
        )

    @cached_property
    def heading_rad(self) -> np.ndarray:
        """Head yaw from its x axis, unwrapped over time, (B, T)."""
        return np.unwrap(np.arctan2(self.head_xaxis[..., 1], self.head_xaxis[..., 0]), axis=-1)

    def select(self, t_from_s: float, t_to_s: float | None = None) -> np.ndarray:
        """Boolean mask of the steps with t_from < t <= t_to."""
        t_to_s = np.inf if t_to_s is None else t_to_s
        return (self.time_s > t_from_s + 1e-9) & (self.time_s <= t_to_s + 1e-9)


class BatchSim:
    """``nsim`` BCFbots of one parameter set and mount, each with its own CPG.

    Example::

        sim = BatchSim(load_params("default"), "thrust", nsim=8)
        sim.cpg.set(psi_rad=np.linspace(0.2, 1.5, 8)[:, None]); sim.reset()
        trace = sim.run(1500)   # 3 s at 2 ms
        trace.mount_force_N.shape   # (8, 1500, 2)
    """

    def __init__(
        self,
        params: RobotParams,
        mount: str = "thrust",
        nsim: int = 1,
        nthread: int = 0,
        cpg_config: CPGConfig = CPGConfig(),
    ):
        self.params = params
        self.mount = mount
        self.model = make_model(self.params, mount)
        self.nsim = int(nsim)
        self.nthread = int(nthread)
        self.batch = mujoco.batch.Batch(self.model, self.nsim, nthread=self.nthread, persistent=False)
        self.cpg = CPG(self.nsim, self.params.n_joints, cpg_config)
        self.layout = SensorLayout.of(self.model)
        self.dt_s = float(self.model.opt.timestep)
        self.n_joints = self.params.n_joints
        rate = self.params.servo_update_rate_hz
        self.servo_period_s = 1.0 / rate if np.isfinite(rate) else 0.0  #: 0: the servos follow every step
        self.time_s = 0.0
        self.reset()

    def reset(self, *, warm: bool = False):
        """All robots straight and at rest, CPGs phase-locked at their current lags, t = 0."""
        self.batch.reset()
        self.cpg.reset(warm=warm)
        self.time_s = 0.0
        self._held = np.zeros((self.nsim, self.n_joints))  #: the servos' set points under a zero-order hold
        self._held_sample = -1  #: index of the update that set them (-1: none yet)
        self.unstable = np.zeros(self.nsim, bool)  #: simulations MuJoCo stopped (warnings rose)

    def run(self, nsteps: int, commands: np.ndarray | None = None) -> Trace:
        """Advance every robot ``nsteps`` physics steps; return what the sensors read.

        ``commands``: joint commands (B, nsteps, N) to send instead of the CPG's (e.g. the
        rig twin's servo bus, or a DRL-only policy); the CPG is then not advanced.
        """
        nsteps = int(nsteps)
        if commands is None:
            cmds = self.cpg.rollout(nsteps, self.dt_s)
        else:
            cmds = np.asarray(commands, float)
            if cmds.shape != (self.nsim, nsteps, self.n_joints):
                raise ValueError(f"commands must be {(self.nsim, nsteps, self.n_joints)}, got {cmds.shape}")
        ctrl = np.zeros((self.nsim, nsteps, self.model.nu))
        ctrl[..., : self.n_joints] = self.hold(cmds) if self.servo_period_s > 0 else cmds
        warn0 = np.array(self.batch.warning, copy=True)
        rec = self.batch.rollout(nsteps, ctrl, record=("sensordata",))
        trace = Trace(rec["sensordata"], self.layout, self.params, self.time_s, self.dt_s, cmds)
        # MuJoCo stops stepping a simulation whose warning counters rise (an unstable
        # integration); its records then repeat its last state. Flag it, never use it.
        self.unstable |= np.any(np.array(self.batch.warning) > warn0, axis=tuple(range(1, warn0.ndim)))
        trace.unstable = self.unstable.copy()
        self.time_s += nsteps * self.dt_s
        return trace

    def hold(self, cmds: np.ndarray) -> np.ndarray:
        """The set points the servos act on: ``cmds`` (B, T, N), one per physics step from ``time_s``, held
        from one servo update (every ``servo_period_s``, at t = 0, T, 2T, ...) to the next (a zero-order
        hold: a hobby servo reads its pulse once per PWM frame). Vectorised; the held value carries over
        between calls."""
        T = cmds.shape[1]
        t = self.time_s + self.dt_s * np.arange(T)
        sample = np.floor(t / self.servo_period_s + 1e-9).astype(np.int64)
        prev = np.concatenate([[self._held_sample], sample[:-1]])
        new = sample != prev
        src = np.maximum.accumulate(np.where(new, np.arange(T), -1))
        out = np.where((src >= 0)[None, :, None], cmds[:, np.maximum(src, 0)], self._held[:, None, :])
        if T:
            self._held = out[:, -1].copy()
            self._held_sample = int(sample[-1])
        return out

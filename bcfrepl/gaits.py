"""Open-loop CPG gaits evaluated on the mount and in free swimming (paper Sec. 3.4, 5, 6).

A :class:`Gait` is a CPG set point (neighbour lags, amplitudes, offsets, frequency) and a
head. :func:`evaluate` runs a batch of gaits twice, all simulations of a batch stepped
natively by ``mujoco.batch`` on every core:

1. on the thrust mount (``mount_cycles`` tail beats): F_a = mean sqrt(Fx^2 + Fy^2) over
   the last cycle (eq. 10b read as the mean over one tail-beat cycle), the mean thrust Fx
   and lateral force Fy, the body wave, the input power;
2. swimming freely from rest, straight and at rest with the CPG phase-locked
   (``swim_cycles`` tail beats; metrics over the last ``swim_window_cycles``): signed
   speed along the heading, heading, yaw rate, fin-track and body wavelengths, tail-beat
   frequency and amplitude, input power, CoT and CoTu, and the amplitude each joint reaches
   (``joint_amplitudes_rad``, their mean ``joint_amplitude_rad``; on the mount
   ``joint_amplitude_mount_rad``): what the servos leave of the commanded amplitude.

``bcfrepl gait`` is this function for one gait, so a gait map and a single run agree to
the last digit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .analysis import energetics as en
from .analysis import kinematics as kin
from .cpg import CPGConfig
from .model import midline_arclength_m
from .params import RobotParams
from .sim import BatchSim, Trace

GAIT_NAMES = ("anguilliform", "sub-carangiform", "carangiform")


@dataclass(frozen=True)
class Gait:
    """One CPG set point. ``psi_rad`` has n_joints - 1 neighbour lags (psi > 0: head-to-tail
    wave); ``amp_rad`` and ``offsets_rad`` have one value per joint."""

    psi_rad: tuple
    freq_hz: float = 1.0
    amp_rad: tuple = (0.3, 0.3, 0.3, 0.3)
    offsets_rad: tuple = (0.0, 0.0, 0.0, 0.0)
    head: str | None = None  #: None: the parameter set's head

    @classmethod
    def make(cls, psi, freq_hz=1.0, amp=0.3, offsets=0.0, head=None, n_joints=4) -> Gait:
        """Build from scalars or sequences; a scalar lag/amplitude/offset is shared."""

        def vec(x, n, what):
            v = np.atleast_1d(np.asarray(x, float))
            if v.size == 1:
                v = np.repeat(v, n)
            if v.size != n:
                raise ValueError(f"{what}: expected 1 or {n} values, got {v.size}")
            return tuple(float(a) for a in v)

        return cls(
            vec(psi, n_joints - 1, "psi"),
            float(freq_hz),
            vec(amp, n_joints, "amp"),
            vec(offsets, n_joints, "offsets"),
            head,
        )

    def validate(self, params: RobotParams) -> None:
        """Raise ValueError naming the offending argument."""
        n = params.n_joints
        if len(self.psi_rad) != n - 1:
            raise ValueError(f"psi: expected {n - 1} lags, got {len(self.psi_rad)}")
        if not all(math.isfinite(x) for x in self.psi_rad):
            raise ValueError("psi: lags must be finite numbers")
        if not (math.isfinite(self.freq_hz) and self.freq_hz > 0):
            raise ValueError(f"freq: must be > 0 Hz, got {self.freq_hz}")
        if self.freq_hz > 10:
            raise ValueError(f"freq: {self.freq_hz} Hz is beyond what the servos can follow (max 10 Hz)")
        for a, d in zip(self.amp_rad, self.offsets_rad):
            if a < 0 or not math.isfinite(a):
                raise ValueError(f"amp: must be >= 0 rad, got {a}")
            if abs(a) + abs(d) > params.joint_range_rad:
                raise ValueError(
                    f"amp: amplitude {a} + offset {d} rad exceeds the joint range +-{params.joint_range_rad} rad"
                )
        if self.head not in (None, "big", "small"):
            raise ValueError(f"head: must be 'big' or 'small', got {self.head!r}")


@dataclass(frozen=True)
class EvalConfig:
    """How long each trial runs and which part is analysed."""

    mount_cycles: int = 3  #: tail beats on the mount; F_a over the last one
    swim_cycles: int = 12  #: tail beats of free swimming from rest
    swim_window_cycles: int = 4  #: the last cycles analysed for speed, wavelengths, power
    nthread: int = 0  #: MuJoCo threads (0: every core)
    batch_size: int = 64  #: simulations per mujoco.batch call (bounds memory)
    cpg: CPGConfig = field(default_factory=CPGConfig)


def _group_key(g: Gait, params: RobotParams):
    return (g.head or params.head, g.freq_hz)


def evaluate(
    gaits,
    params: RobotParams,
    config: EvalConfig = EvalConfig(),
    progress: bool = False,
    swim: bool = True,
) -> list[dict]:
    """Evaluate gaits; one result dict per gait, in input order (see module doc)."""
    gaits = list(gaits)
    for g in gaits:
        g.validate(params)
    results: list[dict | None] = [None] * len(gaits)
    groups: dict = {}
    for i, g in enumerate(gaits):
        groups.setdefault(_group_key(g, params), []).append(i)
    jobs = []
    for key, idx in groups.items():
        for k in range(0, len(idx), config.batch_size):
            jobs.append((key, idx[k : k + config.batch_size]))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(gaits), desc="gaits", unit="gait")
    for (head, freq), idx in jobs:
        p = params.replace(head=head) if head != params.head else params
        batch = [gaits[i] for i in idx]
        mount = _run(p, "thrust", batch, freq, config.mount_cycles, config)
        swimr = _run(p, "swim", batch, freq, config.swim_cycles, config) if swim else None
        for j, i in enumerate(idx):
            results[i] = _metrics(batch[j], p, mount, swimr, j, config)
        if bar is not None:
            bar.update(len(idx))
    if bar is not None:
        bar.close()
    return results  # type: ignore[return-value]


def _run(p: RobotParams, mount: str, batch: list[Gait], freq_hz: float, cycles: int, config: EvalConfig) -> Trace:
    sim = BatchSim(p, mount, nsim=len(batch), nthread=config.nthread, cpg_config=config.cpg)
    sim.cpg.set(
        freq_hz=freq_hz,
        psi_rad=np.array([g.psi_rad for g in batch]),
        amp_rad=np.array([g.amp_rad for g in batch]),
        offset_rad=np.array([g.offsets_rad for g in batch]),
    )
    sim.reset()
    nsteps = int(round(cycles / freq_hz / sim.dt_s))
    return sim.run(nsteps)


def _midline(trace: Trace, j: int, p: RobotParams, mask) -> kin.Midline:
    return kin.Midline(
        trace.time_s[mask],
        trace.midline_xyz_m[j, mask, :, :2],
        np.array(midline_arclength_m(p)),
        trace.head_xy_m[j, mask],
    )


NUMERIC_OUTPUTS = (
    "mean_force_N",
    "mean_thrust_N",
    "mean_lateral_N",
    "peak_force_N",
    "body_wavelength_mount_cm",
    "power_mount_W",
    "joint_lag_wavelength_cm",
    "speed_cm_s",
    "heading_deg",
    "yaw_rate_deg_s",
    "track_wavelength_cm",
    "track_wavelength_std_cm",
    "body_wavelength_cm",
    "tail_beat_hz",
    "amplitude_cm",
    "power_W",
    "mechanical_power_W",
    "cot_J_per_m",
    "cotu_J_per_rad",
    "joint_amplitude_rad",
    "joint_amplitude_mount_rad",
)


def _metrics(g: Gait, p: RobotParams, mount: Trace, swim: Trace | None, j: int, config: EvalConfig) -> dict:
    T = 1.0 / g.freq_hz
    out: dict = {
        "psi_rad": list(g.psi_rad),
        "freq_hz": g.freq_hz,
        "amp_rad": list(g.amp_rad),
        "offsets_rad": list(g.offsets_rad),
        "head": p.head,
        "params": p.name,
        "params_digest": p.digest(),
    }
    unstable = bool(mount.unstable[j] or (swim is not None and swim.unstable[j]))
    out["unstable"] = unstable
    if unstable:  # MuJoCo stopped this simulation: report no numbers rather than wrong ones
        import warnings

        warnings.warn(
            f"gait psi={g.psi_rad} f={g.freq_hz} offsets={g.offsets_rad}: the simulation became "
            f"unstable (MuJoCo warnings); its results are NaN. Try a smaller timestep_s.",
            stacklevel=2,
        )
        for k in NUMERIC_OUTPUTS:
            out[k] = float("nan")
        out["measured_lags_rad"] = [float("nan")] * len(g.psi_rad)
        out["joint_amplitudes_rad"] = out["joint_amplitudes_mount_rad"] = [float("nan")] * len(g.amp_rad)
        return out
    # --- mount ---
    m = mount.select(mount.time_s[-1] - T)
    F = mount.mount_force_N[j, m]
    out["mean_force_N"] = float(np.sqrt((F**2).sum(-1)).mean())
    out["mean_thrust_N"] = float(F[:, 0].mean())
    out["mean_lateral_N"] = float(F[:, 1].mean())
    out["peak_force_N"] = float(np.sqrt((F**2).sum(-1)).max())
    ml = _midline(mount, j, p, m)
    out["body_wavelength_mount_cm"] = kin.body_wavelength(ml, g.freq_hz)["wavelength_cm"]
    out["power_mount_W"] = float(en.input_power_W(mount.servo_torque_Nm[j, m], mount.joint_vel_rad_s[j, m], p).mean())
    out["joint_lag_wavelength_cm"] = kin.joint_lag_wavelength_cm(g.psi_rad, p.joint_spacing_m)
    out["measured_lags_rad"] = [float(x) for x in kin.phase_lags(mount.joint_pos_rad[j, m], mount.time_s[m], g.freq_hz)]
    out["joint_amplitudes_mount_rad"] = _joint_amplitudes(mount.joint_pos_rad[j, m])
    out["joint_amplitude_mount_rad"] = float(np.mean(out["joint_amplitudes_mount_rad"]))
    if swim is None:
        return out
    # --- free swimming ---
    w = swim.select(swim.time_s[-1] - config.swim_window_cycles * T)
    ms = _midline(swim, j, p, w)
    hd = swim.heading_rad[j, w]
    t = swim.time_s[w]
    out["speed_cm_s"] = kin.forward_speed_cm_s(swim.head_xy_m[j, w], hd, t)
    out["heading_deg"] = float(np.degrees(kin.wrap_angle(hd.mean())))
    out["yaw_rate_deg_s"] = kin.yaw_rate_deg_s(hd, t)
    tw = kin.track_wavelength(ms)
    out["track_wavelength_cm"] = tw["mean_cm"]
    out["track_wavelength_std_cm"] = tw["std_cm"]
    out["body_wavelength_cm"] = kin.body_wavelength(ms, g.freq_hz)["wavelength_cm"]
    out["tail_beat_hz"] = kin.tail_beat_frequency(ms)
    out["amplitude_cm"] = kin.tail_beat_amplitude_cm(ms)
    P = en.input_power_W(swim.servo_torque_Nm[j, w], swim.joint_vel_rad_s[j, w], p)
    out["power_W"] = float(P.mean())
    out["mechanical_power_W"] = float(
        en.mechanical_power_W(swim.servo_torque_Nm[j, w], swim.joint_vel_rad_s[j, w]).mean()
    )
    out["cot_J_per_m"] = en.cost_of_transport_J_per_m(out["power_W"], out["speed_cm_s"])
    out["cotu_J_per_rad"] = en.cost_of_turning_J_per_rad(out["power_W"], out["yaw_rate_deg_s"])
    out["joint_amplitudes_rad"] = _joint_amplitudes(swim.joint_pos_rad[j, w])
    out["joint_amplitude_rad"] = float(np.mean(out["joint_amplitudes_rad"]))
    return out


def _joint_amplitudes(q) -> list:
    """Amplitude each joint reaches, half its peak-to-peak angle over the window (T, N): what a servo
    limited in torque, speed or update rate leaves of the commanded amplitude (a rig's trial log reads
    the same from the servos' positions)."""
    return [float(x) for x in 0.5 * (q.max(axis=0) - q.min(axis=0))]


def evaluate_one(gait: Gait, params: RobotParams, config: EvalConfig = EvalConfig()) -> dict:
    return evaluate([gait], params, config)[0]


def traces(
    gaits, params: RobotParams, mount: str = "swim", cycles: int | None = None, config: EvalConfig = EvalConfig()
) -> list[dict]:
    """The time series behind :func:`evaluate` for plots: per gait, a dict with the Midline
    (world frame), heading, mount force (thrust mount) and time, from the same simulation."""
    p = params
    out = []
    for g in gaits:
        g.validate(p)
        pg = p.replace(head=g.head) if g.head and g.head != p.head else p
        n = cycles or (config.swim_cycles if mount == "swim" else config.mount_cycles)
        tr = _run(pg, mount, [g], g.freq_hz, n, config)
        all_t = np.ones_like(tr.time_s, bool)
        d = {
            "time_s": tr.time_s,
            "midline": _midline(tr, 0, pg, all_t),
            "heading_rad": tr.heading_rad[0],
            "joint_pos_rad": tr.joint_pos_rad[0],
            "unstable": bool(tr.unstable[0]),
        }
        if mount == "thrust":
            d["mount_force_N"] = tr.mount_force_N[0]
        out.append(d)
    return out

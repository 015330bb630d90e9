"""The rig's trials: thrust on the mount, free swimming, turning, backward (paper Sec. 5.2, 6).

One controller for every experiment and every backend. :func:`run_trial` builds the rig
(``backend='sim'``: the MuJoCo twin of :mod:`bcfrepl.rig.sim_twin`; ``'hardware'``: the
physical devices of ``hardware/``, configured by a TOML file), runs the CPG of eq. 9 at a fixed
control rate on the controller's side (as the Raspberry Pi does), sends its output to the
servo bus, and writes everything the devices report into one MCAP log
(:mod:`bcfrepl.logs`).

===========  =======================  =====================================================
kind         rig                      gait
===========  =======================  =====================================================
thrust       head on the load cell    as given (Sec. 5.2, Fig. 6c, 7)
swim         free in the pool         offsets 0 (Sec. 6.1, Fig. 8 left, Table 1)
turn         free in the pool         offsets D = [0, .3, .3, .3] rad (Sec. 6.2, Fig. 8 right)
backward     free, small head         default the named ``backward`` gait (Sec. 6.3, Fig. 9)
===========  =======================  =====================================================

Where the gait runs (``control``): on a robot whose daemon runs the CPG (the hardware
backend, ``control='auto'`` or ``'robot'``), the trial sends the CPG's set points once (and at
a gait switch) and the link's own I/O thread sends the heartbeat; each tick of the trial's loop
logs every feedback message of the robot (its own timestamps, what its CPG commanded and its
state, what the servos reached) and drains the sensors, so no stall of this loop reaches the
gait. Otherwise (the twin, or ``control='laptop'``: the low-level streaming mode), each control
tick (period 1 / ``control_hz``) reads the servo angles, sends the CPG's output alpha(t), logs
joints and CPG state, drains the load cell, motion capture and power sensor into the log, then
waits for the next tick on the rig's clock (the twin steps its physics there, one chunk per
tick). On the mount the load cell is tared at rest for
``tare_s`` first. A gait switch (``switch_to`` at ``switch_at_s``) changes the CPG's set
points mid-trial, which the oscillators follow smoothly (Sec. 1). Ctrl-C (or a device
fault) stops the trial cleanly: servos to the straight safe pose, the stop logged as an
event, the file finished.
"""

from __future__ import annotations

import gc
import importlib
import importlib.util
import json
import math
import os
import platform
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import paths
from ..cpg import CPG, CPGConfig
from ..errors import UsageError
from ..gaits import Gait
from ..logs import TrialWriter
from ..params import PRESETS, RobotParams
from ..provenance import git_commit
from .devices import DeviceFault, HardwareNotImplemented, Rig
from .named_gaits import NamedGait, load_gait

KINDS = ("thrust", "swim", "turn", "backward")
BACKENDS = ("sim", "hardware")
CONTROLS = ("auto", "robot", "laptop")
TURN_OFFSETS_RAD = (0.0, 0.3, 0.3, 0.3)  #: D of Sec. 6.2
DEFAULT_GAIT = {
    "thrust": "sub-carangiform",
    "swim": "sub-carangiform",
    "turn": "sub-carangiform",
    "backward": "backward",
}


@dataclass
class TrialSpec:
    """What one trial does (every field goes into the log's metadata)."""

    kind: str = "thrust"
    gait: str = ""  #: a named gait or a gait JSON file ('' = the kind's default)
    freq_hz: float = 1.0  #: tail-beat frequency f (Hz); the gait's own frequency is replaced
    seconds: float = 10.0  #: duration of the CPG run (after the tare)
    #: control rate of the Pi (assumption; the paper gives none), the rate of the robot's
    #: daemon (hardware/robotd.py). The servos hold each target and follow it with the twin's
    #: first-order servo response.
    control_hz: float = 100.0
    seed: int = 0  #: every random draw of the twin's devices
    #: the parameter set of the twin, whole (the log stores it with its digest); default: the set
    #: ``default`` names when the spec is made. Names are resolved where a trial starts (``bcfrepl
    #: rig run --params``, a notebook), never here.
    params: RobotParams = field(default_factory=lambda: PRESETS["default"])
    tare_s: float = 0.5  #: load-cell zeroing at rest before the trial (mount only)
    switch_to: str = ""  #: optional gait to switch to ...
    switch_at_s: float = math.inf  #: ... at this trial time (s after start)
    safe_pose_s: float = 0.5  #: the end: targets ramp to 0 over 80 % of this, then hold
    realtime: bool = False  #: pace the twin at wall-clock speed (hardware always is)
    #: the hardware backend's laptop configuration (TOML, hardware/README.md); '' = hardware/EMULATED.toml
    hardware_config: str = ""
    #: where the CPG runs: 'robot' (the daemon, set points + heartbeat), 'laptop' (joint targets
    #: streamed every tick), 'auto' (the robot where its daemon runs the CPG, else the laptop)
    control: str = "auto"
    cpg: dict = field(default_factory=lambda: asdict(CPGConfig()))

    def validate(self) -> None:
        if not isinstance(self.params, RobotParams):
            raise TypeError(
                f"TrialSpec.params: a RobotParams, got {type(self.params).__name__} {self.params!r} "
                "(resolve a name once where the trial starts: bcfrepl.params.load_params)"
            )
        if self.kind not in KINDS:
            raise UsageError(f"kind: must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.control not in CONTROLS:
            raise UsageError(f"--control: must be one of {', '.join(CONTROLS)}, got {self.control!r}")
        for name, v, lo in (
            ("freq", self.freq_hz, 0),
            ("seconds", self.seconds, 0),
            ("control-hz", self.control_hz, 0),
        ):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
                raise UsageError(f"--{name}: must be a number > {lo}, got {v!r}")
        if self.freq_hz > 5:
            raise UsageError(f"--freq: {self.freq_hz} Hz is beyond the servos (at most 5 Hz)")
        if self.control_hz > 500:
            raise UsageError(f"--control-hz: at most 500 Hz (the twin's physics runs at 500 Hz), got {self.control_hz}")
        if self.control_hz < 4 * self.freq_hz:
            raise UsageError(
                f"--control-hz: {self.control_hz} Hz is too slow for a {self.freq_hz} Hz tail beat "
                f"(need >= {4 * self.freq_hz} Hz)"
            )


def resolve_gait(spec: TrialSpec, which: str | None = None) -> NamedGait:
    """The trial's gait (or its switch target) adjusted to the kind: frequency, offsets, head."""
    name = (spec.switch_to if which == "switch" else spec.gait) or DEFAULT_GAIT[spec.kind]
    try:
        ng = load_gait(name)
    except ValueError as e:
        raise UsageError(f"--{'switch-to' if which == 'switch' else 'gait'}: {e}") from None
    g = ng.gait
    offsets = (
        TURN_OFFSETS_RAD
        if spec.kind == "turn"
        else (g.offsets_rad if spec.kind == "thrust" else (0.0,) * len(g.amp_rad))
    )
    head = "small" if spec.kind == "backward" else (g.head or "big")
    g = Gait(g.psi_rad, float(spec.freq_hz), g.amp_rad, tuple(offsets), head)
    return NamedGait(ng.name, g, ng.provenance)


def make_rig(backend: str, mount: str, params, seed: int, hardware_config: str = "") -> Rig:
    """The devices of one trial on ``backend`` ('sim' or 'hardware', configured by ``hardware_config``)."""
    if backend == "sim":
        from .sim_twin import make_sim_rig

        return make_sim_rig(mount, params, seed)
    if backend == "hardware":
        # hardware/ is a sibling package (the Pi's daemon and the device drivers); imported here
        # only, so nothing in bcfrepl depends on it at import time
        if str(paths.ROOT) not in sys.path and importlib.util.find_spec("hardware") is None:
            sys.path.insert(0, str(paths.ROOT))
        try:
            backends = importlib.import_module("hardware.backends")
            config_error = importlib.import_module("hardware.config").ConfigError
        except ImportError as e:
            raise HardwareNotImplemented(f"the hardware package does not import ({e})") from None
        try:
            return backends.make_rig(mount, params, seed, hardware_config or None)
        except config_error as e:
            raise UsageError(f"--config: {e}") from None
    raise UsageError(f"--backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")


@dataclass
class TrialResult:
    path: Path
    stop_reason: str  #: 'completed' | 'interrupted' | 'fault: ...'
    duration_s: float  #: trial time actually run (s)
    wall_s: float  #: wall-clock time taken
    counts: dict  #: messages per topic

    @property
    def ok(self) -> bool:
        return self.stop_reason == "completed"


def _json_cpg(cpg: CPG, name: str) -> dict:
    f = lambda a: [float(x) for x in np.asarray(a).ravel()]  # noqa: E731
    return {
        "phase_rad": f(np.mod(cpg.phase[0], 2 * np.pi)),
        "amp_rad": f(cpg.amp[0]),
        "offset_rad": f(cpg.offset[0]),
        "freq_hz": float(cpg.freq_hz[0]),
        "psi_rad": f(cpg.psi_rad[0]),
        "amp_target_rad": f(cpg.amp_target_rad[0]),
        "offset_target_rad": f(cpg.offset_target_rad[0]),
        "gait": name,
    }


def _drain_and_watch_mocap(rig: Rig, w: TrialWriter, t: float, seen_s: float, warned: bool) -> tuple[float, bool]:
    """:func:`_drain` the sensors, then warn once when motion capture has sent no frame for 0.2 s;
    returns the time of the last mocap frame and whether the warning stands."""
    info = _drain(rig, w)
    if info["last_mocap_s"] is not None:
        return info["last_mocap_s"], False
    if rig.mocap is not None and not warned and t - seen_s > 0.2:
        w.log("WARNING", f"motion capture: no frame for {t - seen_s:.2f} s", t)
        return seen_s, True
    return seen_s, warned


def _drain(rig: Rig, w: TrialWriter) -> dict:
    """Write every sample that arrived since the last tick; returns the mocap gap info."""
    if rig.load_cell is not None:
        s = rig.load_cell.read()
        F = s.values.get("force_N")
        for i in range(len(s)):
            w.write(
                "/mount/force",
                {"frame_id": "mount", "force_N": {"x": float(F[i, 0]), "y": float(F[i, 1]), "z": float(F[i, 2])}},
                s.t_s[i],
                s.arrival_s[i],
            )
    last_mocap = None
    if rig.mocap is not None:
        s = rig.mocap.read()
        for i in range(len(s)):
            p, q = s.values["position_m"][i], s.values["quat_xyzw"][i]
            w.write(
                "/mocap/head",
                {
                    "frame_id": "pool",
                    "pose": {
                        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                        "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
                    },
                },
                s.t_s[i],
                s.arrival_s[i],
            )
        if len(s):
            last_mocap = float(s.t_s[-1])
    if rig.power is not None:
        s = rig.power.read()
        for i in range(len(s)):
            w.write(
                "/power",
                {k: float(s.values[k][i]) for k in ("voltage_V", "current_A", "power_W")},
                s.t_s[i],
                s.arrival_s[i],
            )
    return {"last_mocap_s": last_mocap}


def _write_feedback(w: TrialWriter, rows: list, names: list, feedback: str, gait_name: str) -> tuple:
    """Log the robot's feedback messages: /servo/joints (what its CPG commanded, the goal written,
    the angles read back where the servos report them) and /cpg/state, at the robot's tick times.
    Returns (time of the last row or None, its fb)."""
    f = lambda a: [float("nan") if x is None else float(x) for x in a]  # noqa: E731
    last = (None, None)
    for t, fb in rows:
        if fb.get("cmd_rad") is None:
            continue
        msg = {
            "name": names,
            "command_rad": f(fb["cmd_rad"]),
            "goal_rad": f(fb["goal_rad"]),
            "feedback": feedback,
            "t_robot_s": float(fb["t_read_s"]),
        }
        if feedback == "measured" and fb.get("angles_rad") is not None:
            msg["measured_rad"] = f(fb["angles_rad"])
        w.write("/servo/joints", msg, t)
        c = fb.get("cpg")
        if c:
            w.write("/cpg/state", {**c, "gait": gait_name, "t_robot_s": float(fb["t_read_s"])}, t)
        last = (t, fb)
    return last


class _DeferredInterrupt:
    """Ctrl-C during a trial, taken at the next tick instead of wherever the signal lands.

    A KeyboardInterrupt raised inside the log writer (half-way through a chunk) can lose the
    messages written after it; the handler only sets ``requested``, and the control loop raises
    KeyboardInterrupt at a tick boundary. A second Ctrl-C raises at once (a stuck loop stays
    stoppable). Outside the main thread signals cannot be caught: Python's default holds there.
    """

    def __init__(self):
        self.requested = False
        self._old = None

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) not in (
            signal.SIG_IGN,
            None,
        ):
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def check(self) -> None:
        if self.requested:
            self.requested = False  # a further Ctrl-C (in the ramp to the safe pose) is deferred again
            raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


@dataclass
class _TrialRun:
    """What the steps of :func:`run_trial` share: the resolved gait and rig, the open log, the clock."""

    spec: TrialSpec
    out: Path
    backend: str
    ng: NamedGait
    ng_switch: NamedGait | None
    params: object
    rig: Rig
    w: TrialWriter
    cpg: CPG
    robot_cpg: bool
    feedback_kind: str
    names: list
    period: float
    substeps: int
    wall0: float = 0.0
    t_start: float = 0.0
    stop: str = "completed"
    t_run: float = 0.0
    max_late: float = 0.0
    bar: object = None
    gait_name: str = ""  #: the gait running now (the switch gait after a switch)


def run_trial(spec: TrialSpec, out, backend: str = "sim", progress: bool = True) -> TrialResult:
    """Run one trial and write its MCAP log to ``out``; see the module doc.

    Steps: :func:`_prepare` (gait, parameter set, rig, the log's header), :func:`_start` (safe
    pose, tare, the start events), the control loop (:func:`_laptop_cpg_loop` ticks the CPG here;
    :func:`_robot_cpg_loop` watches the robot's), and always :func:`_stop` (safe pose, the stop
    event and end record, the log and the rig closed). Ctrl-C is taken at a tick boundary
    (:class:`_DeferredInterrupt`), never inside the log writer.
    """
    run = _prepare(spec, Path(out), backend)
    with _DeferredInterrupt() as interrupt:
        try:
            _start(run)
            if progress:
                from tqdm.auto import tqdm

                nticks = int(round(spec.seconds * spec.control_hz))
                run.bar = tqdm(total=nticks, desc=f"{spec.kind} {run.ng.name}", unit="tick", leave=False)
            (_robot_cpg_loop if run.robot_cpg else _laptop_cpg_loop)(run, interrupt)
        except KeyboardInterrupt:
            run.stop = "interrupted"
        except DeviceFault as e:
            run.stop = f"fault: {e}"
        except ValueError as e:  # a set point the laptop refused before sending (it names the field)
            run.stop = f"refused: {e}"
            raise
        finally:
            _stop(run)
    return TrialResult(run.out, run.stop, run.t_run, time.time() - run.wall0, dict(run.w.counts))


def _prepare(spec: TrialSpec, out: Path, backend: str) -> _TrialRun:
    """Resolve the gait and the parameter set, build the rig, open the log with its header."""
    spec.validate()
    ng = resolve_gait(spec)
    ng_switch = resolve_gait(spec, "switch") if spec.switch_to else None
    g = ng.gait
    params = spec.params
    try:
        g.validate(params)
    except ValueError as e:
        raise UsageError(f"--gait: {e}") from None
    base_digest, base_name = params.digest(), params.name
    params = params.replace(head=g.head)
    mount = "thrust" if spec.kind == "thrust" else "swim"
    if out.parent and not out.parent.exists():
        raise UsageError(f"--out: directory {out.parent} does not exist")
    rig = make_rig(backend, mount, params, spec.seed, spec.hardware_config)
    meta = {
        "kind": spec.kind,
        "backend": backend,
        "spec": {**asdict(spec), "params": {"name": spec.params.name, "digest": spec.params.digest()}},
        "gait": ng.to_json(),
        "switch_gait": ng_switch.to_json() if ng_switch else None,
        "freq_hz": spec.freq_hz,
        "rig": rig.config,
        "params": params.to_dict(),
        "params_digest": params.digest(),
        "commit": git_commit(),
        "host": platform.node(),
        "joint_names": [f"joint{i + 1}" for i in range(params.n_joints)],
        "start_wall_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    w = TrialWriter(out, meta)
    cpg = CPG(1, params.n_joints, CPGConfig(**spec.cpg))
    cpg.set(
        freq_hz=g.freq_hz, psi_rad=np.array(g.psi_rad), amp_rad=np.array(g.amp_rad), offset_rad=np.array(g.offsets_rad)
    )
    cpg.reset()
    servos = rig.servos
    robot_cpg = spec.control == "robot" or (spec.control == "auto" and getattr(servos, "runs_cpg", False))
    if robot_cpg and not getattr(servos, "runs_cpg", False):
        rig.close()
        w.close()
        raise UsageError(f"--control robot: backend {backend} runs no CPG on the robot (use --control laptop)")
    feedback_kind = getattr(servos, "feedback_kind", "measured")
    w.add_metadata(
        "control",
        {
            "cpg_on": "robot" if robot_cpg else "laptop",
            "servo_feedback": feedback_kind,
            "robot": (getattr(rig, "link", None).config if robot_cpg else None),
        },
    )
    if pd_ := ng.provenance.get("params_digest"):
        if pd_ != base_digest:
            w.log(
                "WARNING",
                f"gait {ng.name} was found on parameter set {ng.provenance.get('params')} ({pd_}); "
                f"this trial runs {base_name} ({base_digest}): regenerate the named gaits "
                f"(bcfrepl rig gaits --regenerate)",
                rig.clock.now_s(),
            )
    period = 1.0 / spec.control_hz
    run = _TrialRun(
        spec, out, backend, ng, ng_switch, params, rig, w, cpg, robot_cpg, feedback_kind,
        meta["joint_names"], period, max(1, int(round(period / 0.002))),
    )  # fmt: skip
    run.wall0, run.t_start, run.gait_name = time.time(), rig.clock.now_s(), ng.name
    return run


def _start(run: _TrialRun) -> None:
    """Safe pose, tare the load cell at rest (on the mount), log the start; on the robot, send the gait."""
    rig, w, spec, g = run.rig, run.w, run.spec, run.ng.gait
    rig.servos.safe_pose()
    if rig.load_cell is not None and spec.tare_s > 0:
        off = rig.load_cell.tare(spec.tare_s)
        w.add_metadata(
            "calibration",
            {"load_cell_tare_N": [float(x) for x in off], "tare_s": spec.tare_s, "at_s": rig.clock.now_s()},
        )
    _drain(rig, w)
    run.t_start = rig.clock.now_s()
    w.add_metadata("start", {"start_s": run.t_start})
    w.log(
        "INFO",
        f"trial start: {spec.kind}, gait {run.ng.name} (psi {list(g.psi_rad)} rad), f = {g.freq_hz} Hz, "
        f"backend {run.backend}",
        run.t_start,
    )
    if run.backend != "sim":  # a full garbage collection of a big heap (a notebook kernel) can stall the
        gc.collect()  # loop for longer than the robot's 200 ms watchdog: freeze what exists now
        gc.freeze()
    if run.robot_cpg:
        r = rig.servos.start_gait(g.freq_hz, g.psi_rad, g.amp_rad, g.offsets_rad)
        w.log("INFO", f"gait on the robot: set points {json.dumps(r.get('setpoints'))}", run.t_start)


def _joints_msg(run: _TrialRun, cmd, q) -> dict:
    """One /servo/joints row of the laptop's loop: the command sent and the angles read. Servos
    that report nothing back (PWM, ``feedback_kind`` 'commanded') return the goal last written:
    it is logged as ``goal_rad``, never as a measured angle."""
    key = "measured_rad" if run.feedback_kind == "measured" else "goal_rad"
    msg = {"name": run.names, "command_rad": [float(x) for x in cmd], key: [float(x) for x in q]}
    if run.feedback_kind != "measured":
        msg["feedback"] = run.feedback_kind
    return msg


def _laptop_cpg_loop(run: _TrialRun, interrupt: _DeferredInterrupt) -> None:
    """Each tick: read the servos, send the CPG's output, log joints and CPG state, integrate the
    CPG over the tick, drain the sensors, wait for the next tick on the rig's clock."""
    spec, rig, w, cpg, servos, clock = run.spec, run.rig, run.w, run.cpg, run.rig.servos, run.rig.clock
    period, t_start = run.period, run.t_start
    switched, gait_name = False, run.ng.name
    mocap_seen, mocap_warned = t_start, False
    for k in range(int(round(spec.seconds * spec.control_hz))):
        interrupt.check()
        t = t_start + k * period
        if run.ng_switch is not None and not switched and t - t_start >= spec.switch_at_s - 1e-9:
            gs = run.ng_switch.gait
            cpg.set(psi_rad=np.array(gs.psi_rad), amp_rad=np.array(gs.amp_rad), offset_rad=np.array(gs.offsets_rad))
            switched, gait_name = True, run.ng_switch.name
            run.gait_name = gait_name
            w.log("INFO", f"gait switch: {run.ng.name} -> {run.ng_switch.name} (psi {list(gs.psi_rad)} rad)", t)
        run.max_late = max(run.max_late, clock.now_s() - t)
        t_meas, q = servos.read_angles()
        cmd = cpg.output()[0]
        servos.set_targets(cmd)
        w.write("/servo/joints", _joints_msg(run, cmd, q), t_meas)
        w.write("/cpg/state", _json_cpg(cpg, gait_name), t)
        cpg.rollout(run.substeps, period / run.substeps)
        mocap_seen, mocap_warned = _drain_and_watch_mocap(rig, w, t, mocap_seen, mocap_warned)
        clock.wait_until(t + period)
        if spec.realtime or run.backend != "sim":
            lag = run.wall0 + (clock.now_s() - t_start) - time.time()
            if lag > 0:
                time.sleep(lag)
        run.t_run = clock.now_s() - t_start
        if run.bar is not None:
            run.bar.update(1)


def _robot_cpg_loop(run: _TrialRun, interrupt: _DeferredInterrupt) -> None:
    """The gait runs on the robot: each tick logs its feedback, switches the gait when due,
    checks the link and drains the sensors."""
    spec, rig, w, servos, clock = run.spec, run.rig, run.w, run.rig.servos, run.rig.clock
    period, t_start = run.period, run.t_start
    switched, gait_name = False, run.ng.name
    mocap_seen, mocap_warned = t_start, False
    for k in range(int(round(spec.seconds * spec.control_hz))):
        interrupt.check()
        t = t_start + (k + 1) * period
        if run.ng_switch is not None and not switched and t - t_start >= spec.switch_at_s - 1e-9:
            gs = run.ng_switch.gait
            servos.set_gait(gs.freq_hz, gs.psi_rad, gs.amp_rad, gs.offsets_rad)
            switched = True
            w.log(
                "INFO",
                f"gait switch: {run.ng.name} -> {run.ng_switch.name} (psi {list(gs.psi_rad)} rad)",
                clock.now_s(),
            )
        run.max_late = max(run.max_late, clock.now_s() - (t - period))
        servos.link.check()
        _write_feedback(w, servos.feedback(), run.names, run.feedback_kind, gait_name)
        gait_name = run.gait_name = run.ng_switch.name if switched else gait_name
        mocap_seen, mocap_warned = _drain_and_watch_mocap(rig, w, t, mocap_seen, mocap_warned)
        clock.wait_until(t)
        run.t_run = clock.now_s() - t_start
        if run.bar is not None:
            run.bar.update(1)


def _stop(run: _TrialRun) -> None:
    """Log the stop, bring the servos to the straight safe pose, write the end record, close all.

    The laptop's CPG ramps to the straight pose over ``safe_pose_s``, ticking and logging (a step
    jerks the body); the robot's CPG ramps the gait out itself and is logged until it holds
    straight; after a fault the servos are sent straight at once. A Ctrl-C here skips the ramp,
    never the end record.
    """
    rig, w, servos, clock, spec, period = run.rig, run.w, run.rig.servos, run.rig.clock, run.spec, run.period
    if run.bar is not None:
        run.bar.close()
    now = clock.now_s()
    stop = run.stop
    level = "INFO" if stop == "completed" else ("WARNING" if stop == "interrupted" else "ERROR")
    try:
        w.log(level, f"trial stop: {stop} after {now - run.t_start:.2f} s; servos to the safe pose", now)
        if run.robot_cpg:
            servos.safe_pose()
            t_end = time.monotonic() + float(servos.link.config.get("gait_ramp_s", 0.5)) + spec.safe_pose_s + 0.5
            while time.monotonic() < t_end:
                _, fb = _write_feedback(w, servos.feedback(), run.names, run.feedback_kind, run.gait_name)
                _drain(rig, w)
                if fb is not None and fb.get("mode") != "cpg" and max(abs(x or 0.0) for x in fb["goal_rad"]) < 1e-3:
                    break
                time.sleep(period)
            servos.end_heartbeat()
        elif stop.startswith("fault"):
            servos.safe_pose()
        else:
            last = np.asarray(run.cpg.output()[0]) if stop == "completed" or run.t_run > 0 else np.zeros(len(run.names))
            nk = max(1, int(round(spec.safe_pose_s / period)))
            for k in range(nk):
                tq, q = servos.read_angles()
                cmd = last * max(0.0, 1.0 - (k + 1) / (0.8 * nk))
                servos.set_targets(cmd)
                w.write("/servo/joints", _joints_msg(run, cmd, q), tq)
                _drain(rig, w)
                clock.wait_until(now + (k + 1) * period)
    except (KeyboardInterrupt, DeviceFault):
        pass
    align = getattr(rig, "clock_alignment", None)
    if align is not None:
        try:
            w.add_metadata("clock_alignment", align())
        except Exception as e:  # the alignment report must never keep the log from closing
            w.add_metadata("clock_alignment", {"error": f"{type(e).__name__}: {e}"})
    gc.unfreeze()
    w.add_metadata(
        "end",
        {
            "stop_reason": stop,
            "duration_s": run.t_run,
            "wall_s": time.time() - run.wall0,
            "max_tick_late_s": run.max_late,
            "counts": dict(w.counts),
        },
    )
    w.close()
    rig.close()


def default_out(spec: TrialSpec) -> Path:
    g = spec.gait or DEFAULT_GAIT[spec.kind]
    g = Path(g).stem if os.sep in g or g.endswith(".json") else g
    return Path(f"{spec.kind}_{g}_{spec.freq_hz:g}hz_seed{spec.seed}.mcap")


def bench() -> dict:
    """Throughput of the twin: trial seconds per wall second (median of 3 runs, 5 s thrust
    and swim trials at the default control rate, logging included)."""
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as d:
        for kind in ("thrust", "swim"):
            rates = []
            for i in range(3):
                r = run_trial(TrialSpec(kind=kind, seconds=5.0, seed=i), Path(d) / f"{kind}{i}.mcap", progress=False)
                rates.append(r.duration_s / r.wall_s)
            out[f"twin_{kind}_realtime_factor"] = float(np.median(rates))
    for k, v in out.items():
        print(f"{k:36s} {v:8.1f} x real time")
    return out

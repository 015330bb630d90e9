"""``bcfrepl-robotd``: the daemon on the robot's Raspberry Pi 4B (paper Sec. 4.1).

The gait runs here: the daemon integrates the CPG of eq. 9 (the suite's own
:mod:`bcfrepl.cpg`, which needs numpy only) at the servo-loop rate and sends its output to the
servos; the laptop sends **set points** (``gait``: a named gait, or lags, frequency,
amplitudes, offsets) and a **heartbeat** (``hb``), as the paper's laptop sends the Pi high-level
commands. A set-point change takes effect through the CPG's own dynamics (phases re-lock,
amplitudes and offsets follow eq. 9c / 9d), so the gait changes smoothly. Streaming joint
targets (``cmd``) stays available as a low-level mode. One ZeroMQ ROUTER socket bound to one
configured interface (never a wildcard unless asked), CURVE encryption and authentication with
a ZAP allowlist of client public keys (``bcfrepl rig keys``); messages follow
:mod:`hardware.robot.protocol`.

Each tick (period 1 / loop_hz, default 100 Hz):

1. the pending messages are handled: a ``gait`` becomes the CPG's set points, a ``cmd`` the
   target, after their checks (schema, sequence, finite, within the joint limits plus
   ``reject_margin_rad``: else an error reply);
2. the **watchdogs**: a running gait with no ``hb`` (or ``gait``) for ``heartbeat_s`` (0.5 s)
   ramps its amplitude to zero over ``gait_ramp_s`` and then holds the joints straight, with an
   ``event`` to the client; in the streaming mode, no valid ``cmd`` for ``watchdog_s`` (200 ms)
   while the joints are commanded away from straight sends them to the safe pose (straight
   body, 0 rad). A later valid ``gait`` or ``cmd`` resumes;
3. the target is the CPG's output alpha (times the ramp's envelope) or the streamed one; the
   goal moves toward it (or the safe pose), clamped to each joint's limits and slew limited to
   ``max_slew_rad_s``; it is written to the servos (one Sync Write) and their state read back
   (one Sync Read);
4. a ``fb`` message goes to the client: the robot's time, the CPG's command and state, the
   goal, what the servos report.

The daemon's state is explicit (:class:`Phase`, rclpy lifecycle-style, with the allowed moves in
:data:`TRANSITIONS`); each message kind has its own small handler (:attr:`Daemon.handlers`), the
state machine and the handlers in :mod:`hardware.robot.messages`, the servo loop here.
``estop`` is obeyed whatever its sequence number: safe pose, latched until ``release``. A
servo or sensor fault puts the daemon in ``fault`` (safe pose attempted, reported in every
``fb``) until ``release``. SIGTERM ramps the joints to straight before the daemon exits.
Malformed, oversized, unknown or stale messages are dropped and counted (``status`` returns
the counters); none stops the daemon.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import protocol as P
from .config import ConfigError, Section, check_bind, read_toml
from .messages import TRANSITIONS as TRANSITIONS  # the lifecycle table, importable from here
from .messages import MessageHandlers, Phase
from .sensors import SensorFault
from .servos import ServoFault, default_calibration, load_calibration


@dataclass
class DaemonConfig:
    bind: str = "tcp://127.0.0.1:5555"
    loop_hz: float = 100.0  #: servo-loop rate (Hz)
    watchdog_s: float = 0.2  #: no valid command for this long -> safe pose
    max_slew_rad_s: float = 10.0  #: goal speed limit per joint (rad/s)
    reject_margin_rad: float = 0.2  #: targets beyond limit + margin are refused (within it: clamped)
    server_secret_key: str = ""  #: zmq.auth secret-key file of the daemon
    authorized_keys: str = ""  #: directory of allowed client public-key files
    allow_ips: list = field(default_factory=list)  #: optional ZAP address allowlist as well
    fault_after_bus_errors: int = 3  #: consecutive failed bus transactions that make a fault
    #: a running gait with no heartbeat for this long ramps to straight (declared: 2.5 x the laptop's
    #: 0.2 s heartbeat period and far above a busy laptop's scheduling stalls)
    heartbeat_s: float = 0.5
    gait_ramp_s: float = 0.5  #: the amplitude's linear ramp to zero after a lost heartbeat or a ``stop``
    cpg_c1_per_s: float = 10.0  #: the CPG's amplitude gain (bcfrepl.cpg.CPGConfig's default)
    cpg_coupling_per_s: float = 20.0  #: the CPG's phase coupling (bcfrepl.cpg.CPGConfig's default)
    cpg_step_s: float = 0.002  #: the CPG's RK4 step (the suite's physics step): loop period / whole steps
    gaits_dir: str = str(Path(__file__).resolve().parents[2] / "data" / "gaits")  #: named gaits (JSON)
    path: str = ""
    doc: dict = field(default_factory=dict)


def load_daemon_config(path) -> DaemonConfig:
    doc = read_toml(path)
    d = Section(doc, "daemon")
    cfg = DaemonConfig(path=doc["_path"], doc=doc)
    cfg.bind = check_bind(d.str("bind", cfg.bind), d.bool("allow_any_interface", False), f"{path}: [daemon] bind")
    cfg.loop_hz = d.num("loop_hz", 100.0, 10.0, 1000.0)
    cfg.watchdog_s = d.num("watchdog_s", 0.2, 0.02, 5.0)
    cfg.max_slew_rad_s = d.num("max_slew_rad_s", 10.0, 0.1, 100.0)
    cfg.reject_margin_rad = d.num("reject_margin_rad", 0.2, 0.0, math.pi)
    cfg.server_secret_key = str(d.path("server_secret_key"))
    cfg.authorized_keys = str(d.path("authorized_keys"))
    cfg.allow_ips = d.list("allow_ips", [])
    cfg.fault_after_bus_errors = int(d.num("fault_after_bus_errors", 3, 1, 1000, integer=True))
    cfg.heartbeat_s = d.num("heartbeat_s", 0.5, 0.05, 10.0)
    cfg.gait_ramp_s = d.num("gait_ramp_s", 0.5, 0.0, 10.0)
    c = Section(doc, "cpg")
    cfg.cpg_c1_per_s = c.num("c1_per_s", 10.0, 0.1, 1000.0)
    cfg.cpg_coupling_per_s = c.num("coupling_per_s", 20.0, 0.0, 1000.0)
    cfg.cpg_step_s = c.num("step_s", 0.002, 1e-4, 0.1)
    if c.has("gaits_dir"):
        cfg.gaits_dir = str(c.path("gaits_dir"))
    return cfg


class RobotCPG:
    """The gait on the robot: one CPG chain (:class:`bcfrepl.cpg.CPG`) stepped once per servo tick.

    The C kernel of :mod:`bcfrepl.native` when a C compiler has built it (``make native``), else
    the line-for-line numpy reference (``CPG.rollout_numpy``, equal to it to rounding; a tick of
    5 RK4 steps takes well under a millisecond on a Pi 4).
    """

    def __init__(self, n: int, period_s: float, cfg: DaemonConfig):
        from bcfrepl.cpg import CPG, CPGConfig  # numpy + ctypes only: no MuJoCo, no torch

        self.n, self.cfg = n, cfg
        self.cpg = CPG(1, n, CPGConfig(c1_per_s=cfg.cpg_c1_per_s, coupling_per_s=cfg.cpg_coupling_per_s), amp_rad=0.0)
        self.substeps = max(1, int(round(period_s / cfg.cpg_step_s)))
        self.dt_s = period_s / self.substeps
        self.name = ""
        try:  # the C kernel if it builds or is built; else numpy
            self.cpg.rollout(0, self.dt_s)
            self.kernel = "c"
        except (RuntimeError, OSError):
            self.kernel = "numpy"

    def named(self, name: str) -> dict:
        p = Path(self.cfg.gaits_dir) / f"{name}.json"
        if not p.is_file():
            known = sorted(q.stem for q in Path(self.cfg.gaits_dir).glob("*.json"))
            raise P.ProtocolError(f"no named gait {name!r} on the robot (known: {', '.join(known) or 'none'})")
        g = json.loads(p.read_text())
        return {k: g.get(k) for k in ("freq_hz", "psi_rad", "amp_rad", "offsets_rad")}

    def setpoints(self, sp: dict) -> dict:
        """The new set points: the named gait's (if any), overridden by the explicit ones, else the current."""
        cur = {
            "freq_hz": float(self.cpg.freq_hz[0]),
            "psi_rad": self.cpg.psi_rad[0].tolist(),
            "amp_rad": self.cpg.amp_target_rad[0].tolist(),
            "offset_rad": self.cpg.offset_target_rad[0].tolist(),
        }
        if sp.get("name"):
            g = self.named(sp["name"])
            checked = P.check_setpoints(
                {
                    "freq_hz": g["freq_hz"],
                    "psi_rad": g["psi_rad"],
                    "amp_rad": g["amp_rad"],
                    "offset_rad": g["offsets_rad"],
                },
                self.n,
            )
            cur.update({k: v for k, v in checked.items() if v is not None and k != "name"})
        cur.update({k: v for k, v in sp.items() if v is not None and k != "name"})
        return cur

    def apply(self, sp: dict, name: str, start: bool) -> None:
        c = self.cpg
        c.set(
            freq_hz=sp["freq_hz"],
            psi_rad=np.array(sp["psi_rad"]),
            amp_rad=np.array(sp["amp_rad"]),
            offset_rad=np.array(sp["offset_rad"]),
        )
        if start:  # from rest: phase-locked at the lags, amplitudes and offsets ramp in (eq. 9c, 9d)
            c.reset()
        self.name = name

    def step(self) -> np.ndarray:
        """The command at this tick (alpha from the current state), then one tick of integration."""
        out = self.cpg.output()[0].copy()
        self._at_tick = self.cpg.state[0].copy()  # the state the command came from (reported in fb)
        if self.kernel == "c":
            self.cpg.rollout(self.substeps, self.dt_s)
        else:
            self.cpg.rollout_numpy(self.substeps, self.dt_s)
        return out

    def state(self, envelope: float) -> dict:
        c, n = self.cpg, self.n
        st = getattr(self, "_at_tick", c.state[0])
        f = lambda a: [round(float(x), 6) for x in np.asarray(a).ravel()]  # noqa: E731
        return {
            "gait": self.name,
            "phase_rad": f(np.mod(st[:n], 2 * np.pi)),
            "amp_rad": f(st[n : 2 * n]),
            "offset_rad": f(st[3 * n : 4 * n]),
            "freq_hz": float(c.freq_hz[0]),
            "psi_rad": f(c.psi_rad[0]),
            "amp_target_rad": f(c.amp_target_rad[0]),
            "offset_target_rad": f(c.offset_target_rad[0]),
            "envelope": round(float(envelope), 6),
        }


def make_devices(cfg: DaemonConfig):
    """(servo driver, power sensor or None, HX711 pair or None) from the config's tables."""
    doc = cfg.doc
    s = Section(doc, "servos")
    kind = s.str("kind", "dynamixel", ("dynamixel", "pca9685"))
    cal = (
        load_calibration(s.path("calibration"))
        if s.has("calibration")
        else default_calibration(kind, int(s.num("n_joints", 4, 1, 16, integer=True)))
    )
    if cal.kind != kind:
        raise ConfigError(f"{cfg.path}: [servos] kind {kind!r} but the calibration file is for {cal.kind!r}")
    if kind == "dynamixel":
        from .servos import DynamixelDriver

        driver = DynamixelDriver(
            s.str("port"),
            int(s.num("baud", 1_000_000, 9600, 4_500_000, integer=True)),
            cal,
            int(s.num("error_check_every", 10, 1, 1000, integer=True)),
            s.num("latency_timer_ms", 16.0, 0.5, 1000),
        )
    else:
        from .servos import PCA9685Driver

        bus = _i2c(s.t.get("i2c_bus", 1), None)
        driver = PCA9685Driver(
            bus, int(s.num("address", 0x40, 0, 127, integer=True)), cal, s.num("pwm_hz", 50.0, 24, 1526)
        )
    power = None
    pw = Section(doc, "power")
    pkind = pw.str("kind", "none", ("none", "ina219", "ina226"))
    if pkind != "none":
        from .sensors import INA219, INA226

        bus = _i2c(pw.t.get("i2c_bus", 1), pkind, driver)
        cls = INA219 if pkind == "ina219" else INA226
        power = cls(
            bus,
            int(pw.num("address", 0x40, 0, 127, integer=True)),
            pw.num("shunt_ohm", 0.1 if pkind == "ina219" else 0.01, 1e-5, 100),
        )
    hx = None
    lc = Section(doc, "load_cell")
    if lc.str("kind", "none", ("none", "hx711")) == "hx711":
        from .sensors import GpiodPins, HX711Pair

        sck = int(lc.num("sck", 5, 0, 63, integer=True))
        dout = [int(x) for x in lc.list("dout", [6, 13], n=2)]
        rate = lc.num("rate_hz", 80.0, 1, 100)
        if lc.str("chip", "/dev/gpiochip0") == "emulated":
            from .fakes import FakeHX711Pins

            pins = FakeHX711Pins(sck, dout, rate_hz=rate)
        else:
            pins = GpiodPins(lc.str("chip", "/dev/gpiochip0"), [sck], dout)
        hx = HX711Pair(pins, sck, tuple(dout), int(lc.num("gain", 128, 32, 128, integer=True)), rate)
    return driver, power, hx


def _i2c(bus, kind, driver=None):
    if bus == "emulated":
        from .fakes import FakeSMBus

        return FakeSMBus.for_device(kind, driver)
    from .sensors import open_smbus

    return open_smbus(int(bus))


class Daemon(MessageHandlers):
    """The servo loop and the link; :meth:`serve_forever` until :meth:`stop`."""

    def __init__(self, cfg: DaemonConfig, driver, power=None, hx711=None, log=print):
        import zmq
        import zmq.auth
        from zmq.auth.thread import ThreadAuthenticator

        self.cfg, self.driver, self.power, self.hx = cfg, driver, power, hx711
        self.log = log
        self.n = driver.n_joints
        self.lo, self.hi = driver.cal.min_rad, driver.cal.max_rad
        self.period_s = 1.0 / cfg.loop_hz
        self.ctx = zmq.Context()
        self.auth = ThreadAuthenticator(self.ctx, log=None)
        self.auth.start()
        if cfg.allow_ips:
            self.auth.allow(*cfg.allow_ips)
        self.auth.configure_curve(domain="*", location=cfg.authorized_keys)
        if not self.auth.certs.get("*"):
            self.auth.stop()
            raise ConfigError(f"{cfg.path}: [daemon] authorized_keys: no client public key in {cfg.authorized_keys}")
        pub, sec = zmq.auth.load_certificate(cfg.server_secret_key)
        if sec is None:
            raise ConfigError(f"{cfg.path}: [daemon] server_secret_key: {cfg.server_secret_key} holds no secret key")
        s = self.ctx.socket(zmq.ROUTER)
        s.curve_secretkey, s.curve_publickey, s.curve_server = sec, pub, True
        s.setsockopt(zmq.MAXMSGSIZE, 65536)  # beyond this libzmq drops the connection itself
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, 200)
        s.setsockopt(zmq.ROUTER_MANDATORY, 0)
        try:
            s.bind(cfg.bind)
        except zmq.ZMQError as e:
            self.auth.stop()
            raise ConfigError(f"{cfg.path}: [daemon] bind {cfg.bind}: {e}") from None
        self.sock, self.zmq = s, zmq
        self.endpoint = s.getsockopt(zmq.LAST_ENDPOINT).decode()
        self.counters = {
            k: 0
            for k in (
                "received",
                "accepted",
                "malformed",
                "oversized",
                "replayed",
                "rejected",
                "estops",
                "watchdog_trips",
                "heartbeat_trips",
                "gaits",
                "faults",
                "fb_sent",
            )
        }
        self.last_seq: dict = {}
        self.client = None  # ROUTER identity of the client that gets the feedback
        self.phase = Phase.IDLE  #: the explicit state (:class:`Phase`); state, mode, ramping derive from it
        self.fault = None
        self.target = np.zeros(self.n)
        self.goal = np.zeros(self.n)
        self.last_cmd_s = None
        self.cmd_seq = None
        self.watchdog_latency_s: list = []
        self.heartbeat_latency_s: list = []
        self.rcpg = RobotCPG(self.n, self.period_s, cfg)
        self.envelope = 1.0  #: the gait's output scale: ramps to 0 on a lost heartbeat or a stop
        self.handlers = {  #: message type -> its handler (ident, seq, msg, now); estop is handled first
            "hello": self._on_hello,
            "ping": self._on_ping,
            "status": self._on_status,
            "release": self._on_release,
            "bye": self._on_bye,
            "hb": self._on_hb,
            "stop": self._on_stop,
            "cmd": self._on_cmd,
            "gait": self._on_gait,
            "estop": self._on_estop,
        }
        self.last_hb_s = None
        self.cpg_cmd = np.zeros(self.n)
        self.setpoints = None
        self._stop = threading.Event()
        self._fb_seq = int(time.time() * 1e6)
        self._hx_rows: list = []
        self._hx_lock = threading.Lock()
        self._state = None
        if self.hx is not None:
            threading.Thread(target=self._hx_loop, daemon=True, name="hx711").start()

    # --- helpers --------------------------------------------------------------------
    def _send(self, ident, msg: dict) -> None:
        self._fb_seq += 1
        msg = {"v": P.VERSION, "seq": self._fb_seq, "t_s": time.monotonic(), **msg}
        try:
            self.sock.send_multipart([ident, P.encode(msg)], flags=self.zmq.NOBLOCK)
        except self.zmq.ZMQError:
            pass  # the peer is gone or its queue is full: feedback is best effort

    def _reply(self, ident, ref, ok: bool, error: str | None = None, **extra) -> None:
        self._send(ident, {"type": "reply", "ref": ref, "ok": ok, "error": error, **extra})

    def _event(self, what: str, **extra) -> None:
        self.log(f"robotd: {what} {json.dumps(extra)}")
        if self.client is not None:
            self._send(self.client, {"type": "event", "what": what, **extra})

    def _hx_loop(self):
        while not self._stop.is_set():
            try:
                x, y = self.hx.read_raw()
            except SensorFault as e:
                self._set_fault(f"load cell: {e}")
                time.sleep(0.1)
                continue
            with self._hx_lock:
                self._hx_rows.append([time.monotonic(), x, y])

    def _set_fault(self, text: str) -> None:
        if self.phase is not Phase.FAULT:
            self.counters["faults"] += 1
            self._go(Phase.FAULT)
            self.fault = text
            self._event("fault", error=text)

    # --- the state ------------------------------------------------------------------
    @property
    def state(self) -> str:
        """The state's name on the wire (``fb``, ``status``): idle | running | gait | watchdog | estop | fault."""
        return self.phase.wire

    @property
    def mode(self) -> str | None:
        """What drives the joints: "cpg" (set points + heartbeat), "stream" (``cmd`` targets) or None."""
        return self.phase.mode

    @property
    def ramping(self) -> str | None:
        """Why the gait ramps out: "stop" (a ``stop``, ``bye`` or SIGTERM), "heartbeat", or None."""
        return self.phase.ramping

    # --- the loop -------------------------------------------------------------------
    def tick(self, now: float) -> None:
        """One servo-loop tick: the watchdogs, the target, the goal to the servos, the feedback."""
        if self.phase is Phase.STREAMING and now - self.last_cmd_s > self.cfg.watchdog_s and np.any(self.target != 0):
            self.counters["watchdog_trips"] += 1
            lat = now - self.last_cmd_s
            self.watchdog_latency_s.append(lat)
            self._go(Phase.STREAM_SAFE)
            self.target = np.zeros(self.n)
            self._event("watchdog", silence_s=lat, last_cmd_s=self.last_cmd_s, t_trip_s=now)
        if self.phase is Phase.GAIT and now - self.last_hb_s > self.cfg.heartbeat_s:
            self.counters["heartbeat_trips"] += 1
            lat = now - self.last_hb_s
            self.heartbeat_latency_s.append(lat)
            self._go(Phase.GAIT_LOST)
            self._event("heartbeat", silence_s=lat, last_hb_s=self.last_hb_s, t_trip_s=now)
        if self.mode == "cpg":
            alpha = self.rcpg.step()
            rate = self.period_s / self.cfg.gait_ramp_s if self.cfg.gait_ramp_s > 0 else 1.0
            self.envelope = max(0.0, self.envelope - rate) if self.ramping else min(1.0, self.envelope + rate)
            self.cpg_cmd = self.envelope * alpha
            if self.ramping and self.envelope == 0.0:  # ramped out: hold straight
                self._event("gait ended", reason=self.ramping, t_s=now)
                self._go(Phase.HELD if self.phase is Phase.GAIT_LOST else Phase.IDLE)
                self.cpg_cmd = np.zeros(self.n)
            aim = self.cpg_cmd
        else:
            aim = self.target if self.state == "running" else np.zeros(self.n)
        cmd = np.asarray(aim, float).copy()
        aim = np.clip(aim, self.lo, self.hi)
        step = self.cfg.max_slew_rad_s * self.period_s
        self.goal = self.goal + np.clip(aim - self.goal, -step, step)
        st = None
        try:
            self.driver.write_goal_rad(self.goal)
            st = self.driver.read_state()
            self._state, self._bus_errors = st, 0
        except ServoFault as e:  # a hardware error bit: at once; a lost packet: after a few in a row
            self._bus_errors = getattr(self, "_bus_errors", 0) + 1
            self.counters["bus_errors"] = self.counters.get("bus_errors", 0) + 1
            if "hardware error" in str(e) or self._bus_errors >= self.cfg.fault_after_bus_errors:
                self._set_fault(f"servo: {e}")
        pw = None
        if self.power is not None:
            try:
                v, i = self.power.read()
                pw = {"t_s": time.monotonic(), "voltage_V": v, "current_A": i}
            except SensorFault as e:
                self._set_fault(f"power: {e}")
        rows = []
        if self.hx is not None:
            with self._hx_lock:
                rows, self._hx_rows = self._hx_rows, []
        if self.client is not None:
            st = st or self._state
            f = lambda a: [float(v) if np.isfinite(v) else None for v in a]  # noqa: E731
            self.counters["fb_sent"] += 1
            self._send(
                self.client,
                {
                    "type": "fb",
                    "state": self.state,
                    "fault": self.fault,
                    "cmd_seq": self.cmd_seq,
                    "t_read_s": now,
                    "mode": self.mode,
                    "cmd_rad": f(cmd),
                    "cpg": self.rcpg.state(self.envelope) if self.mode == "cpg" else None,
                    "goal_rad": f(self.goal),
                    "angles_rad": f(st.angles_rad) if st else None,
                    "velocity_rad_s": f(st.velocity_rad_s) if st else None,
                    "current_A": f(st.current_A) if st else None,
                    "servo_voltage_V": f(st.voltage_V) if st else None,
                    "power": pw,
                    "force_raw": rows,
                },
            )

    def serve_forever(self) -> None:
        zmq = self.zmq
        poller = zmq.Poller()
        poller.register(self.sock, zmq.POLLIN)
        try:
            self.driver.torque(True)
        except ServoFault as e:
            self._set_fault(f"servo: {e}")
        self.log(
            f"robotd: serving on {self.endpoint}, servo loop {self.cfg.loop_hz:g} Hz, "
            f"heartbeat watchdog {self.cfg.heartbeat_s * 1000:.0f} ms (gait ramp {self.cfg.gait_ramp_s:g} s), "
            f"stream watchdog {self.cfg.watchdog_s * 1000:.0f} ms, CPG kernel {self.rcpg.kernel}",
        )
        t_next = time.monotonic()
        while not self._stop.is_set():
            t_next += self.period_s
            while True:  # handle what is pending first: a stalled daemon must not trip on queued commands
                for _ in range(64):  # bounded per pass: a flood cannot starve the loop
                    try:
                        frames = self.sock.recv_multipart(flags=zmq.NOBLOCK, copy=False)
                    except zmq.Again:
                        break
                    try:
                        self.handle(frames, time.monotonic())
                    except Exception as e:  # never let one message stop the loop
                        self.counters["malformed"] += 1
                        self.log(f"robotd: message handler error: {type(e).__name__}: {e}")
                wait = t_next - time.monotonic()
                if wait <= 0:
                    break
                poller.poll(timeout=wait * 1000)
            now = time.monotonic()
            if now - t_next > 5 * self.period_s:  # fell far behind (a stall): do not burst to catch up
                t_next = now
            self.tick(now)
        self.shutdown()

    def stop(self, *_):
        self._stop.set()

    def shutdown(self):
        try:
            if self.mode == "cpg":  # the gait ramps out first
                self._ramp_out()
                for _ in range(int((self.cfg.gait_ramp_s + 0.1) / self.period_s) + 1):
                    self.tick(time.monotonic())
                    time.sleep(self.period_s)
                    if self.mode != "cpg":
                        break
            if self.phase is Phase.GAIT_STOPPING or self.phase is Phase.GAIT_LOST:
                self._go(Phase.IDLE)  # not ramped out in time: straight now
            self._ramp_out()  # a stream stops
            for _ in range(int(0.5 / self.period_s)):  # ramp to the safe pose
                self.tick(time.monotonic())
                time.sleep(self.period_s)
                if np.abs(self.goal).max() < 1e-3:
                    break
        except Exception:
            pass
        self.driver.close()
        self.sock.close(0)
        self.auth.stop()
        self.ctx.destroy(linger=0)
        self.log(f"robotd: stopped; counters {json.dumps(self.counters)}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bcfrepl-robotd", description="the BCFbot's servo daemon (runs on the Pi)")
    ap.add_argument("--config", required=True, help="daemon TOML (see hardware/robot/robotd.example.toml)")
    args = ap.parse_args(argv)
    log = lambda s: print(s, flush=True)  # noqa: E731  (journald keeps stdout)
    try:
        cfg = load_daemon_config(args.config)
        driver, power, hx = make_devices(cfg)
        d = Daemon(cfg, driver, power, hx, log=log)
    except (ConfigError, ValueError, ServoFault, SensorFault) as e:
        print(f"bcfrepl-robotd: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, d.stop)
    signal.signal(signal.SIGINT, d.stop)
    print(f"READY {d.endpoint}", flush=True)
    d.serve_forever()
    return 0


if __name__ == "__main__":
    sys.exit(main())

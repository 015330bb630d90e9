"""The physical rig behind the device interfaces of ``bcfrepl.rig.devices`` (paper Sec. 4.1 - 4.2).

``bcfrepl rig run KIND --backend hardware --config RIG.toml`` calls :func:`make_rig`, which
reads the laptop's configuration (``hardware/laptop/rig.example.toml`` documents every key):

- ``[link]``: the robot daemon (``bcfrepl-robotd`` on the Pi) over ZeroMQ with CURVE
  (endpoint, the daemon's public key, the laptop's key pair; the client is
  :class:`hardware.laptop.link.RobotLink`, importable from here). The daemon carries the
  **servos** (:class:`RemoteServoBus`), the **power sensor** on the servo rail
  (:class:`RemotePower`) and, when the HX711s sit on the Pi, the **load cell**;
- ``[load_cell]``: ``serial`` (a data recorder, :class:`hardware.robot.sensors.SerialLogger`),
  ``daqmx`` (NI-DAQmx), ``robotd`` (HX711 on the Pi) or ``none``; with a calibration TOML
  (``bcfrepl rig calibrate load-cell``);
- ``[mocap]``: ``natnet`` (OptiTrack, :mod:`hardware.laptop.natnet`) or ``none``; the rigid body
  of the head markers, Motive's up axis and the pool origin;
- ``[emulate]``: ``site = true`` starts :class:`hardware.laptop.emulators.EmulatedSite` (every
  device emulated, the daemon as a subprocess) and uses its configuration instead
  (``hardware/laptop/EMULATED.toml``).

Times: the rig's clock is the laptop's ``time.monotonic`` minus the trial's origin; every
stream's device times are mapped onto it (:mod:`hardware.robot.clock`: round trip for the
daemon, lower envelope for the load cell and the cameras) and the alignment with its
residual goes into the log's ``rig.clock_alignment``. Faults (a servo error or the
watchdog reported by the daemon, no feedback for ``link_timeout_s``, no mocap frame for
``timeout_s``, a refused command) raise :class:`bcfrepl.rig.devices.DeviceFault`: the
trial then stops, logs the fault and closes its MCAP file.
"""

from __future__ import annotations

import atexit
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from bcfrepl.params import RobotParams
from bcfrepl.rig.devices import (
    Clock,
    DeviceFault,
    LoadCell,
    MotionCapture,
    PowerSensor,
    Rig,
    Samples,
    ServoBus,
)

from ..robot import protocol as P
from ..robot.clock import EnvelopeAligner
from ..robot.config import ConfigError, Section, read_toml
from ..robot.keys import load_key
from .link import RobotLink

DEFAULT_CONFIG = Path(__file__).resolve().parent / "EMULATED.toml"
_SITES: dict = {}  #: emulated sites kept running between the trials of one process (stopped at exit)


def _empty(*keys_shapes) -> Samples:
    return Samples(np.zeros(0), np.zeros(0), {k: np.zeros((0, *s)) for k, s in keys_shapes})


class HardwareClock(Clock):
    """The laptop's monotonic clock, zero at the rig's creation."""

    def __init__(self):
        self.t0 = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self.t0

    def local(self, mono_s):
        return np.asarray(mono_s, float) - self.t0

    def wait_until(self, t_s: float) -> None:
        d = t_s - self.now_s()
        if d > 0:
            time.sleep(d)


def _plain(a, scalar: bool = False):
    """An array or list as a list of plain Python numbers (ints of any size kept as ints, so a
    huge one is refused by name rather than overflowed); with ``scalar``, a scalar stays one."""
    if scalar and np.ndim(a) == 0:
        return a.item() if isinstance(a, np.generic) else a
    return [v.item() if isinstance(v, np.generic) else v for v in np.asarray(a, dtype=object).ravel()]


class RemoteServoBus(ServoBus):
    """The servos through the daemon.

    Two modes. **Gait on the robot** (:attr:`runs_cpg`, the default of a trial): :meth:`start_gait`
    sends the CPG's set points and starts the heartbeat, :meth:`set_gait` changes them (the
    robot's CPG carries the change over smoothly), :meth:`stop_gait` ramps the gait out;
    :meth:`feedback` returns every ``fb`` the robot sent (its time, the CPG's command and state,
    the servos' angles). **Streaming** (the low-level mode): :meth:`set_targets` sends one
    ``cmd`` of joint targets per tick, :meth:`read_angles` reads the newest ``fb``.
    """

    def __init__(self, link: RobotLink, clock: HardwareClock, joint_range_rad: float):
        self.link, self.clock = link, clock
        self.n_joints = int(link.config["n_joints"])
        lim = min(min(-a for a in link.config["min_rad"]), min(link.config["max_rad"]))
        self.joint_range_rad = float(min(joint_range_rad, lim))
        self.runs_cpg = "cpg" in link.config  #: the daemon runs the gait (set points + heartbeat)
        self.feedback_kind = link.config.get("feedback", "measured")  #: "measured" | "commanded" (PWM)
        self._first = True

    def set_targets(self, angles_rad) -> None:
        """One ``cmd``: each target finite and within the robot's limit plus its reject margin (else
        ValueError naming the joint, nothing sent), clamped to :attr:`joint_range_rad`."""
        x = _plain(angles_rad)
        if len(x) != self.n_joints:
            raise ValueError(f"targets_rad: {len(x)} values for {self.n_joints} joints")
        a = np.array([P.finite_number(v, f"targets_rad[{i}]") for i, v in enumerate(x)])
        c, m = self.link.config, float(self.link.config.get("reject_margin_rad", 0.0))
        for i, v in enumerate(a):
            lo, hi = c["min_rad"][i] - m, c["max_rad"][i] + m
            if not lo <= v <= hi:
                raise P.ProtocolError(f"targets_rad[{i}] = {v:+.4g} rad is outside the robot's [{lo:+.3f}, {hi:+.3f}]")
        a = np.clip(a, -self.joint_range_rad, self.joint_range_rad)
        self.link.send("cmd", targets_rad=[float(v) for v in a])

    def _wait_first(self) -> None:
        if self._first:  # wait for the first feedback
            t_end = time.monotonic() + 2.0
            while self.link.last is None and time.monotonic() < t_end:
                self.link.drain(20)
            if self.link.last is None:
                raise DeviceFault("robot sends no feedback")
            self._first = False

    def read_angles(self):
        self._wait_first()
        self.link.check()
        fb = self.link.last
        if fb.get("angles_rad") is None:
            raise DeviceFault(f"robot reports no servo state ({fb.get('fault')})")
        t = float(self.clock.local(self.link.align.to_local(fb["t_read_s"])))
        return t, np.array([np.nan if v is None else v for v in fb["angles_rad"]], float)

    # --- the gait on the robot ------------------------------------------------------
    def check_gait(self, freq_hz, psi_rad, amp_rad, offset_rad, name: str | None = None) -> dict:
        """The set points checked on the laptop as the robot checks them
        (:func:`hardware.robot.protocol.check_setpoints`:
        finite, frequency within the servos' limits, lags in (-pi, pi], amplitudes >= 0) and every
        joint's swing (offset +- amplitude) within the robot's limits plus its reject margin;
        ValueError naming the field (one line), nothing sent."""
        f = np.ravel(freq_hz) if np.ndim(freq_hz) else [freq_hz]
        if len(f) != 1:
            raise P.ProtocolError(f"freq_hz must be one number, got {len(f)}")
        msg = {
            "name": name,
            "freq_hz": _plain(f)[0],
            "psi_rad": _plain(psi_rad, scalar=True),
            "amp_rad": _plain(amp_rad, scalar=True),
            "offset_rad": _plain(offset_rad, scalar=True),
        }
        sp = P.check_setpoints(msg, self.n_joints)
        cpg = self.link.config.get("cpg") or {}
        lo_f, hi_f = cpg.get("min_freq_hz", P.MIN_FREQ_HZ), cpg.get("max_freq_hz", P.MAX_FREQ_HZ)
        if not lo_f <= sp["freq_hz"] <= hi_f:
            raise P.ProtocolError(f"freq_hz = {sp['freq_hz']:.6g} is outside the robot's [{lo_f:g}, {hi_f:g}] Hz")
        c, m = self.link.config, float(self.link.config.get("reject_margin_rad", 0.0))
        for i, (a, o) in enumerate(zip(sp["amp_rad"], sp["offset_rad"])):
            lo, hi = c["min_rad"][i] - m, c["max_rad"][i] + m
            if o - a < lo or o + a > hi:
                raise P.ProtocolError(
                    f"amp_rad[{i}] / offset_rad[{i}]: joint {i + 1} swings over [{o - a:+.3f}, {o + a:+.3f}] rad, "
                    f"outside the robot's [{lo:+.3f}, {hi:+.3f}]"
                )
        return {**sp, "name": name}

    def set_gait(self, freq_hz, psi_rad, amp_rad, offset_rad, name: str | None = None) -> dict:
        """New set points for the robot's CPG, checked first (:meth:`check_gait`: ValueError naming the
        field); waits for the robot's answer (DeviceFault if refused)."""
        sp = self.check_gait(freq_hz, psi_rad, amp_rad, offset_rad, name)
        r = self.link.request("gait", **sp)
        if not r.get("ok"):
            self.link.errors = [e for e in self.link.errors if e is not r]
            raise DeviceFault(f"robot refused the gait: {r.get('error')}")
        return r

    def start_gait(self, freq_hz, psi_rad, amp_rad, offset_rad, name: str | None = None) -> dict:
        """Start the gait on the robot (from rest: its CPG ramps the amplitudes in) and the heartbeat."""
        self._wait_first()
        self.link.subscribe("*")  # every fb from now on, for the log
        self.check_gait(freq_hz, psi_rad, amp_rad, offset_rad, name)  # before anything is subscribed or sent
        r = self.set_gait(freq_hz, psi_rad, amp_rad, offset_rad, name)
        self.link.start_heartbeat()
        return r

    def stop_gait(self) -> None:
        """The gait's amplitude ramps to zero on the robot, then the joints hold straight."""
        self.link.send("stop")

    def end_heartbeat(self) -> None:
        self.link.stop_heartbeat()

    def feedback(self) -> list:
        """Every ``fb`` since the last call: (robot time on the rig clock, the message), oldest first."""
        rows = self.link.take("*")
        al = self.link.align
        return [(float(self.clock.local(al.to_local(m["t_read_s"]))), m) for m, _ in rows]

    def safe_pose(self) -> None:
        if self.runs_cpg and (self.link.last or {}).get("mode") == "cpg":
            self.stop_gait()
        else:
            self.set_targets(np.zeros(self.n_joints))


class RemotePower(PowerSensor):
    """The INA219/INA226 on the servo rail, one sample per daemon tick."""

    def __init__(self, link: RobotLink, clock: HardwareClock, rate_hz: float):
        self.link, self.clock, self.rate_hz = link, clock, rate_hz
        link.subscribe("power")

    def read(self) -> Samples:
        rows = self.link.take("power")
        if not rows:
            return _empty(("voltage_V", ()), ("current_A", ()), ("power_W", ()))
        al = self.link.align
        t = self.clock.local(al.to_local([r[0]["t_s"] for r in rows]))
        arr = self.clock.local([r[1] for r in rows])
        v = np.array([r[0]["voltage_V"] for r in rows])
        i = np.array([r[0]["current_A"] for r in rows])
        return Samples(t, arr, {"voltage_V": v, "current_A": i, "power_W": v * i})


class _LoadCellBase(LoadCell):
    def __init__(self, cal, clock: HardwareClock, rate_hz: float, name: str, timeout_s: float = 0.5):
        self.cal, self.clock, self.rate_hz, self.name = cal, clock, float(rate_hz), name
        self.align = EnvelopeAligner(f"load cell ({name})")
        self.timeout_s = timeout_s
        self._last_arrival = None

    def _raw(self):  # -> (device t, arrival mono, raw (n, 2))
        raise NotImplementedError

    def _block(self):
        dev, arr, raw = self._raw()
        now = time.monotonic()
        if len(arr):
            self._last_arrival = arr[-1]
            self.align.update(dev, arr)
        elif self._last_arrival is not None and now - self._last_arrival > self.timeout_s:
            raise DeviceFault(f"load cell ({self.name}): no sample for {now - self._last_arrival:.2f} s")
        return dev, arr, raw

    def tare(self, seconds: float = 0.5) -> np.ndarray:
        self._block()
        t_end = time.monotonic() + seconds
        raws = []
        while time.monotonic() < t_end:
            time.sleep(0.02)
            raws.append(self._block()[2])
        raw = np.concatenate(raws) if raws else np.zeros((0, 2))
        if not len(raw):
            raise DeviceFault(f"load cell ({self.name}): no sample during the {seconds} s tare")
        before = np.asarray(self.cal.zero_raw, float).copy()
        self.cal.zero_raw = raw.mean(axis=0).tolist()
        off = np.zeros(3)
        off[:2] = (np.asarray(self.cal.zero_raw) - before) * np.asarray(self.cal.n_per_unit)
        return off

    def read(self) -> Samples:
        dev, arr, raw = self._block()
        if not len(arr):
            return _empty(("force_N", (3,)))
        return Samples(
            self.clock.local(self.align.to_local(dev)), self.clock.local(arr), {"force_N": self.cal.force_N(raw)}
        )


class StreamLoadCell(_LoadCellBase):
    """A serial or NI-DAQmx reader on the laptop."""

    def __init__(self, reader, cal, clock, name):
        super().__init__(cal, clock, reader.rate_hz, name)
        self.reader = reader

    def _raw(self):
        b = self.reader.take()
        return b.device_t_s, b.arrival_s, b.raw

    def close(self):
        self.reader.close()


class RemoteLoadCell(_LoadCellBase):
    """HX711s on the Pi: raw samples ride in the daemon's fb (device time = the Pi's clock)."""

    def __init__(self, link: RobotLink, cal, clock, rate_hz):
        super().__init__(cal, clock, rate_hz, "hx711 on the robot")
        self.link = link
        link.subscribe("force_raw")

    def _raw(self):
        rows = [(r, a) for rr, a in self.link.take("force_raw") for r in rr]
        if not rows:
            return np.zeros(0), np.zeros(0), np.zeros((0, 2))
        al = self.link.align
        t = al.to_local([r[0] for r, _ in rows])  # robot clock -> laptop monotonic
        return t, np.array([a for _, a in rows]), np.array([r[1:] for r, _ in rows], float)


class NatNetMocap(MotionCapture):
    """The head's rigid body from Motive (NatNet), in the pool frame (x, y on the water, z up)."""

    def __init__(
        self,
        client,
        clock: HardwareClock,
        rate_hz: float,
        up_axis: str = "y",
        origin_m=(0.0, 0.0, 0.0),
        timeout_s: float = 0.5,
    ):
        self.client, self.clock, self.rate_hz = client, clock, float(rate_hz)
        self.up_axis, self.origin = up_axis, np.asarray(origin_m, float)
        self.timeout_s = timeout_s
        self.align = EnvelopeAligner("mocap (natnet)")
        self._last = None

    def _to_pool(self, p, q):
        if self.up_axis == "y":  # Motive's default: (x, y up, z) -> pool (x, -z, y); q rotated alike
            p = np.stack([p[:, 0], -p[:, 2], p[:, 1]], 1)
            q = np.stack([q[:, 0], -q[:, 2], q[:, 1], q[:, 3]], 1)
        return p - self.origin, q

    def read(self) -> Samples:
        ts, arr, p, q = self.client.take()
        now = time.monotonic()
        if not len(ts):
            if self._last is not None and now - self._last > self.timeout_s:
                raise DeviceFault(f"motion capture lost: no frame of the head for {now - self._last:.2f} s")
            return _empty(("position_m", (3,)), ("quat_xyzw", (4,)), ("yaw_rad", ()))
        self._last = arr[-1]
        self.align.update(ts, arr)
        p, q = self._to_pool(p, q)
        from bcfrepl.rig.devices import quat_xyzw_to_yaw

        return Samples(
            self.clock.local(self.align.to_local(ts)),
            self.clock.local(arr),
            {"position_m": p, "quat_xyzw": q, "yaw_rad": quat_xyzw_to_yaw(q)},
        )

    def close(self):
        self.client.close()


class HardwareRig(Rig):
    """A Rig that also shuts the link and (for an emulated site) the emulators on close."""

    def close(self) -> None:
        try:
            super().close()
        finally:
            for f in getattr(self, "_closers", []):
                try:
                    f()
                except Exception:
                    pass


def _emulated_site(emu: Section, mount: str, seed: int, head: str, closers: list, report: dict) -> dict:
    """The emulated site of ``[emulate] site = true`` (started, or the running one reused) and its
    laptop configuration (the TOML document the rig is then made from)."""
    from .emulators import EmulatedSite

    world = emu.str("world", "physics", ("physics", "toy"))
    hidden = str(emu.path("hidden")) if emu.has("hidden") else None  # a fit study's hidden robot
    key = (mount, seed, emu.num("loop_hz", 100.0, 10, 1000), world, head, hidden)
    site, inner = _SITES.get(key, (None, None))
    if site is None or site.host is None or site.host.poll() is not None:  # none yet, or it died
        for k in [k for k in _SITES if k != key]:  # one emulated site at a time (each steps a physics)
            _SITES.pop(k)[0].stop()
        work = Path(tempfile.mkdtemp(prefix="bcfrepl-emulated-"))
        site = EmulatedSite(
            work,
            mount=mount,
            seed=seed,
            loop_hz=key[2],
            in_process=False,
            world=world,
            head=head,
            remove_dir=True,
            log_path=emu.path("log", must_exist=False) if emu.has("log") else None,  # kept after the site stops
            hidden=hidden,
        )
        inner = site.start()
        atexit.register(site.stop)
        if emu.bool("reuse", True):  # the next trial of this process reuses the running emulators
            _SITES[key] = (site, inner)
    else:
        site.reset_world()  # the operator puts the robot back at the start
    if not emu.bool("reuse", True):
        closers.append(site.stop)
    doc = read_toml(inner)
    work = site.dir
    report["emulated"] = {
        "workdir": str(work),
        "devices": "hardware.laptop.emulators (Dynamixel pty bus, NatNet UDP, serial logger pty, INA219 fake)",
        "world": "a MuJoCo simulation of the robot with parameters hidden in the emulator"
        if world == "physics"
        else "a kinematic toy (no physics)",
    }
    return doc


def make_rig(mount: str, params: RobotParams, seed: int, config: str | os.PathLike | None = None) -> Rig:
    """The physical rig (or the emulated one) from a laptop configuration file; ``params`` is the
    trial's set, resolved by :func:`bcfrepl.rig.trials.run_trial`."""
    path = Path(config) if config else DEFAULT_CONFIG
    doc = read_toml(path)
    closers = []
    report = {"config_file": str(path.resolve())}
    emu = Section(doc, "emulate")
    if emu.bool("site", False):
        doc = _emulated_site(emu, mount, seed, params.head, closers, report)
    clock = HardwareClock()
    try:
        link_s = Section(doc, "link")
        spub, _ = load_key(link_s.path("server_public_key"), False)
        cpub, csec = load_key(link_s.path("client_secret_key"), True)
        link = RobotLink(
            link_s.str("endpoint"),
            spub,
            cpub,
            csec,
            link_s.num("timeout_s", 2.0, 0.1, 60),
            link_s.num("link_timeout_s", 0.3, 0.05, 10),
            link_s.num("heartbeat_period_s", 0.1, 0.01, 1.0),
        )
        closers.insert(0, link.close)
        servos = RemoteServoBus(link, clock, params.joint_range_rad)
        hz = float(link.config["loop_hz"])
        power = RemotePower(link, clock, hz) if link.config.get("power") else None
        load_cell = None
        lc = Section(doc, "load_cell")
        kind = lc.str("kind", "none", ("none", "serial", "daqmx", "robotd"))
        if mount == "thrust" and kind != "none":
            from ..robot.sensors import LoadCellCalibration, load_load_cell_calibration

            cal = load_load_cell_calibration(lc.path("calibration")) if lc.has("calibration") else LoadCellCalibration()
            if kind == "serial":
                from ..robot.sensors import SerialLogger

                load_cell = StreamLoadCell(
                    SerialLogger(
                        lc.str("port"), int(lc.num("baud", 115200, 1200, 4e6)), lc.num("rate_hz", 500.0, 1, 1e5)
                    ),
                    cal,
                    clock,
                    "serial",
                )
                load_cell.timeout_s = lc.num("timeout_s", 0.5, 0.05, 10)
            elif kind == "daqmx":
                from ..robot.sensors import DaqmxReader

                load_cell = StreamLoadCell(
                    DaqmxReader(lc.str("channels", "Dev1/ai0:1"), lc.num("rate_hz", 1000.0, 1, 1e6)),
                    cal,
                    clock,
                    "daqmx",
                )
                load_cell.timeout_s = lc.num("timeout_s", 0.5, 0.05, 10)
            else:
                if link.config.get("load_cell") != "hx711":
                    raise ConfigError(f"{doc['_path']}: [load_cell] kind = 'robotd' but the daemon has no HX711")
                load_cell = RemoteLoadCell(link, cal, clock, lc.num("rate_hz", 80.0, 1, 100))
            report["load_cell"] = {"kind": kind, "calibration": {k: v for k, v in vars(cal).items()}}
        mocap = None
        mc = Section(doc, "mocap")
        if mc.str("kind", "none", ("none", "natnet")) == "natnet":
            from .natnet import NatNetClient

            try:
                client = NatNetClient(
                    mc.str("server", "127.0.0.1"),
                    int(mc.num("command_port", 1510, 1, 65535)),
                    int(mc.num("data_port", 1511, 1, 65535)),
                    int(mc.num("rigid_body_id", 1, 0, 1e6)),
                    mc.str("multicast", ""),
                    mc.str("local_ip", "0.0.0.0"),
                )
            except (ConnectionError, OSError) as e:
                raise DeviceFault(f"motion capture: {e}") from None
            mocap = NatNetMocap(
                client,
                clock,
                mc.num("rate_hz", 100.0, 1, 1000),
                mc.str("up_axis", "y", ("y", "z")),
                mc.list("origin_m", [0.0, 0.0, 0.0], n=3),
                mc.num("timeout_s", 0.5, 0.05, 10),
            )
            report["mocap"] = {"kind": "natnet", "server_app": client.app, "natnet_version": list(client.version)}
    except BaseException:
        for f in closers:
            f()
        raise
    report.update(
        {
            "backend": "hardware",
            "mount": mount,
            "seed": seed,
            "robot": link.config,
            "endpoint": link.endpoint,
            "rates_hz": {
                "servo_loop": hz,
                "power": power.rate_hz if power else None,
                "load_cell": load_cell.rate_hz if load_cell else None,
                "mocap": mocap.rate_hz if mocap else None,
            },
        }
    )
    rig = HardwareRig(
        backend="hardware", clock=clock, servos=servos, load_cell=load_cell, mocap=mocap, power=power, config=report
    )
    rig._closers = closers  # type: ignore[attr-defined]
    rig.link = link  # type: ignore[attr-defined]

    def alignment() -> dict:
        out = {"robot": link.align.report()}
        if load_cell is not None:
            out["load_cell"] = load_cell.align.report()
        if mocap is not None:
            out["mocap"] = mocap.align.report()
        return out

    rig.clock_alignment = alignment  # type: ignore[attr-defined]
    return rig

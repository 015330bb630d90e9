"""bcfrepl-robotd's safety and security, the daemon in a thread against the emulated bus:
CURVE + ZAP allowlist, sequence numbers, malformed / oversized / NaN / out-of-range messages,
clamp and slew limit, the 200 ms watchdog, the e-stop, a fuzz run that leaves it serving."""

from __future__ import annotations

import json
import math
import re
import socket
import threading
import time

import numpy as np
import pytest
import zmq
import zmq.auth
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hardware.laptop.emulators import DynamixelBusEmulator
from hardware.robot import protocol as P
from hardware.robot.config import ConfigError
from hardware.robot.fakes import FakeSMBus
from hardware.robot.keys import generate_keys
from hardware.robot.robotd import Daemon, DaemonConfig, load_daemon_config
from hardware.robot.sensors import INA219
from hardware.robot.servos import DynamixelDriver, default_calibration


def _port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Client:
    """A test client: a CURVE DEALER with the given key pair (or none)."""

    def __init__(self, endpoint, server_pub, keyfile=None, curve=True):
        self.ctx = zmq.Context()
        self.s = self.ctx.socket(zmq.DEALER)
        self.s.setsockopt(zmq.LINGER, 0)
        self.s.setsockopt(zmq.SNDTIMEO, 500)  # a refused handshake leaves no peer: send would block
        if curve:
            pub, sec = zmq.auth.load_certificate(str(keyfile)) if keyfile else zmq.curve_keypair()
            self.s.curve_serverkey, self.s.curve_publickey, self.s.curve_secretkey = server_pub, pub, sec
        self.s.connect(endpoint)
        self.seq = int(time.time() * 1e6)

    def send(self, kind, seq=None, raw=None, **f):
        """Send one message; None when it could not even be queued (no authenticated connection)."""
        if seq is None and raw is None:
            self.seq += 1
            seq = self.seq
        data = (
            raw
            if raw is not None
            else json.dumps({"v": 1, "type": kind, "seq": seq, "t_s": time.monotonic(), **f}).encode()
        )
        try:
            self.s.send(data)
        except zmq.Again:
            return None
        return seq if raw is None else None

    def recv(self, timeout_s=1.0, types=("reply",)):
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if self.s.poll(max(1, int((t_end - time.monotonic()) * 1000))):
                m = json.loads(self.s.recv())
                if m["type"] in types:
                    return m
        return None

    def ask(self, kind, **f):
        seq = self.send(kind, **f)
        while True:
            m = self.recv(2.0)
            if m is None or m.get("ref") == seq:
                return m

    def close(self):
        self.s.close(0)
        self.ctx.destroy(linger=0)


def _emulated_robot(keys):
    """An emulated Dynamixel bus, a free endpoint, the daemon's config with these keys, its driver."""
    emu = DynamixelBusEmulator(tau_s=0.02)
    endpoint = f"tcp://127.0.0.1:{_port()}"
    cfg = DaemonConfig(
        bind=endpoint,
        server_secret_key=str(keys["server_secret"]),
        authorized_keys=str(keys["authorized"]),
        path="test",
        fault_after_bus_errors=5,
    )
    drv = DynamixelDriver(emu.port, 1_000_000, default_calibration(limit_rad=0.6), latency_timer_ms=40)
    return emu, endpoint, cfg, drv


@pytest.fixture
def robot(tmp_path):
    keys = generate_keys(tmp_path / "keys", quiet=True)
    emu, endpoint, cfg, drv = _emulated_robot(keys)
    logs = []
    d = Daemon(cfg, drv, INA219(FakeSMBus.for_device("ina219", drv)), log=logs.append)
    th = threading.Thread(target=d.serve_forever, daemon=True)
    th.start()
    spub, _ = zmq.auth.load_certificate(str(keys["server_public"]))
    c = Client(endpoint, spub, keys["client_secret"])
    yield d, emu, c, keys, spub, logs
    c.close()
    d.stop()
    th.join(timeout=5)
    emu.close()


def test_hello_feedback_and_power(robot):
    d, emu, c, *_ = robot
    r = c.ask("hello")
    assert r["ok"] and r["config"]["n_joints"] == 4 and r["config"]["loop_hz"] == 100.0
    fbs = []
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        m = c.recv(0.5, ("fb",))
        if m:
            fbs.append(m)
    assert 35 <= len(fbs) <= 55  # 100 Hz over 0.5 s (a loaded machine may stall a few ticks)
    assert fbs[-1]["power"]["current_A"] == pytest.approx(0.6 + 4 * 0.05, abs=0.01)  # Pi + 4 holding servos
    assert all(fbs[i + 1]["seq"] > fbs[i]["seq"] for i in range(len(fbs) - 1))


def test_unauthenticated_clients_are_refused(robot, tmp_path):
    d, emu, c, keys, spub, _ = robot
    stranger = Client(d.endpoint, spub, None)  # a valid CURVE key pair that is not on the allowlist
    plain = Client(d.endpoint, spub, curve=False)  # no encryption at all
    for cl in (stranger, plain):
        cl.send("hello")
        cl.send("cmd", targets_rad=[0.3, 0.3, 0.3, 0.3])
        assert cl.recv(0.6, ("reply", "fb", "event")) is None
        cl.close()
    assert d.counters["received"] == 0 and d.state == "idle"
    assert c.ask("hello")["ok"]  # the allowed key still works


def test_replayed_and_out_of_order_messages_are_dropped(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    seq = c.send("cmd", targets_rad=[0.2, 0.0, 0.0, 0.0])
    time.sleep(0.1)
    assert d.counters["accepted"] == 1
    c.send("cmd", seq=seq, targets_rad=[0.5, 0.5, 0.5, 0.5])  # replay
    c.send("cmd", seq=seq - 5, targets_rad=[0.5, 0.5, 0.5, 0.5])  # out of order
    time.sleep(0.1)
    assert d.counters["replayed"] == 2 and d.counters["accepted"] == 1
    # the target is still the first command's (unless a loaded machine let the 200 ms stream
    # watchdog send it straight meanwhile: then it is zero, never the replays' 0.5)
    assert d.cmd_seq == seq
    assert np.allclose(d.target, [0.2, 0, 0, 0]) or (d.state == "watchdog" and np.allclose(d.target, 0))


@pytest.mark.parametrize(
    "targets,why",
    [
        ("[NaN, 0, 0, 0]", "non-finite"),
        ("[Infinity, 0, 0, 0]", "non-finite"),
        ("[1e999, 0, 0, 0]", "non-finite"),
        ("[0.1, 0.2, 0.3]", "list of 4"),
        ('["a", 0, 0, 0]', "non-numeric"),
        ("[0, 0, 0, 0.9]", "joint 4 target +0.900"),
    ],
)
def test_bad_commands_get_an_error_reply(robot, targets, why):
    d, emu, c, *_ = robot
    c.ask("hello")
    c.seq += 1
    raw = f'{{"v": 1, "type": "cmd", "seq": {c.seq}, "t_s": 1.0, "targets_rad": {targets}}}'.encode()
    c.send(None, raw=raw)
    r = c.recv(1.0)
    assert r is not None and r["ok"] is False and why in r["error"]
    assert d.counters["accepted"] == 0 and np.allclose(d.target, 0)


def test_clamp_and_slew_limit_on_the_robot(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    goals = []
    for _ in range(40):
        c.send("cmd", targets_rad=[0.75, -0.75, 0.3, 0.0])  # 0.75 is beyond the 0.6 limit, within the margin
        time.sleep(0.01)
        goals.append(d.goal.copy())
    g = np.array(goals)
    assert np.abs(g).max() <= 0.6 + 1e-12 and g[-1][0] == pytest.approx(0.6) and g[-1][1] == pytest.approx(-0.6)
    step = d.cfg.max_slew_rad_s / d.cfg.loop_hz
    hist = np.array([h[2] for h in emu.history])  # every goal the servos received
    assert np.abs(np.diff(hist, axis=0)).max() <= step + 2 * 2 * np.pi / 4096
    assert np.abs(emu.positions_rad()).max() <= 0.6 + 2e-3


def test_watchdog_sends_the_joints_to_the_safe_pose(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        c.send("cmd", targets_rad=[0.4, -0.4, 0.4, -0.4])
        time.sleep(0.01)
    t_last = time.monotonic()  # the laptop goes silent
    ev = None
    while ev is None and time.monotonic() - t_last < 1.0:
        ev = c.recv(1.0, ("event",))
    assert ev is not None and ev["what"] == "watchdog"
    lat = ev["silence_s"]
    tick = 1.0 / d.cfg.loop_hz
    assert 0.2 < lat <= 0.2 + 3 * tick  # 200 ms, plus at most the tick it was noticed in (and scheduling)
    time.sleep(0.25)
    assert np.abs(emu.positions_rad()).max() < 0.01 and d.state == "watchdog"
    st_ = c.ask("status")
    assert st_["counters"]["watchdog_trips"] == 1
    c.send("cmd", targets_rad=[0.1, 0.0, 0.0, 0.0])  # a valid command resumes
    time.sleep(0.05)
    assert d.state == "running"
    print(f"\nwatchdog latency (daemon thread): {lat * 1000:.1f} ms")


def test_estop_always_works_and_latches(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    for _ in range(20):
        c.send("cmd", targets_rad=[0.4, 0.4, 0.4, 0.4])
        time.sleep(0.01)
    r = None
    c.send("estop", seq=1)  # a stale sequence number: still obeyed
    while r is None or r["type"] != "reply":
        r = c.recv(1.0)
    assert r["ok"] and d.state == "estop"
    c.send("cmd", targets_rad=[0.4, 0.4, 0.4, 0.4])
    r = c.recv(1.0)
    assert not r["ok"] and "estop latched" in r["error"]
    time.sleep(0.3)
    assert np.abs(emu.positions_rad()).max() < 0.01
    assert c.ask("release")["ok"] and d.state == "idle"
    c.send("cmd", targets_rad=[0.1, 0.0, 0.0, 0.0])
    time.sleep(0.05)
    assert d.state == "running"


def test_servo_fault_is_reported_and_latched(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    emu.inject_error(2)
    ev = c.recv(2.0, ("event",))
    assert ev["what"] == "fault" and "ID 2: hardware error overload" in ev["error"]
    fb = c.recv(1.0, ("fb",))
    assert fb["state"] == "fault" and "overload" in fb["fault"]


def test_malformed_and_oversized_are_dropped_and_counted(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    bad = [
        b"",
        b"\xff\xfe",
        b"[1, 2]",
        b'{"v": 2, "type": "cmd", "seq": 1, "t_s": 0}',
        b'{"v": 1, "type": "reboot"}',
        b'{"v": 1, "type": "cmd", "seq": -1, "t_s": 0}',
        b'{"v": 1, "type": "ping", "seq": 5, "t_s": NaN}',
        b"x" * (P.MAX_MESSAGE_BYTES + 1),
    ]
    for b in bad:
        c.send(None, raw=b)
    c.s.send_multipart([b"two", b"frames"])
    replies = [c.recv(1.0) for _ in range(len(bad) + 1)]
    assert all(r is not None and r["ok"] is False for r in replies)
    assert d.counters["malformed"] == len(bad) and d.counters["oversized"] == 1
    assert c.ask("ping")["ok"]


def test_fuzz_leaves_the_daemon_serving(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    sent = {"n": 0}
    before = dict(d.counters)
    state_before, fault_before = d.state, d.fault
    junk = st.one_of(
        st.binary(max_size=300),
        st.binary(min_size=P.MAX_MESSAGE_BYTES + 1, max_size=4000),
        st.text(max_size=300).map(str.encode),
        st.dictionaries(
            st.sampled_from(["v", "type", "seq", "t_s", "targets_rad", "x"]),
            st.one_of(
                st.none(),
                st.booleans(),
                st.integers(),
                st.floats(),
                st.text(max_size=8),
                st.lists(st.floats(), max_size=6),
            ),
            max_size=6,
        ).map(lambda m: json.dumps(m).encode()),
    )

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
    @given(junk)
    def fuzz(data):
        c.send(None, raw=data)
        sent["n"] += 1

    fuzz()
    t_end = time.monotonic() + 5.0
    while time.monotonic() < t_end and d.counters["received"] - before["received"] < sent["n"]:
        time.sleep(0.05)
    got = d.counters["received"] - before["received"]
    dropped = sum(d.counters[k] - before[k] for k in ("malformed", "oversized", "replayed", "rejected"))
    assert got == sent["n"]
    assert dropped == sent["n"] and d.counters["oversized"] > before["oversized"]  # none of the junk is valid
    assert c.ask("ping")["ok"]
    assert (d.state, d.fault) == (state_before, fault_before)  # junk moves the daemon nowhere
    from hardware.laptop.measurements import record

    record(
        "fuzz",
        {
            "sent": sent["n"],
            "dropped": dropped,
            "malformed": d.counters["malformed"] - before["malformed"],
            "oversized": d.counters["oversized"] - before["oversized"],
            "serving": True,
        },
    )
    print(
        f"\nfuzz: {sent['n']} messages, {dropped} dropped ({d.counters['malformed'] - before['malformed']} malformed, "
        f"{d.counters['oversized'] - before['oversized']} oversized); the daemon still answers"
    )


def test_daemon_config_refuses_a_wildcard_and_missing_keys(tmp_path):
    keys = generate_keys(tmp_path / "k", quiet=True)
    p = tmp_path / "d.toml"
    p.write_text(
        f'[daemon]\nbind = "tcp://*:5555"\nserver_secret_key = "{keys["server_secret"]}"\n'
        f'authorized_keys = "{keys["authorized"]}"\n'
    )
    with pytest.raises(ConfigError, match="listens on every interface"):
        load_daemon_config(p)
    p.write_text(
        '[daemon]\nbind = "tcp://127.0.0.1:5555"\nserver_secret_key = "nope.key_secret"\n'
        f'authorized_keys = "{keys["authorized"]}"\n'
    )
    with pytest.raises(ConfigError, match="server_secret_key: .*nope.key_secret does not exist"):
        load_daemon_config(p)


def test_listens_only_on_the_configured_interface(robot):
    d, *_ = robot
    port = int(d.endpoint.rsplit(":", 1)[1])
    assert d.endpoint == f"tcp://127.0.0.1:{port}"
    with socket.create_connection(("127.0.0.1", port), timeout=1):
        pass
    with pytest.raises(OSError):  # 127.0.0.2 is loopback too, but not the configured address
        socket.create_connection(("127.0.0.2", port), timeout=1).close()


def test_refused_command_stops_the_laptop_side_and_stop_ramps_to_straight(robot):
    d, emu, c, keys, spub, _ = robot
    from bcfrepl.rig.devices import DeviceFault
    from hardware.laptop.backends import RobotLink

    pub, sec = zmq.auth.load_certificate(str(keys["client_secret"]))
    link = RobotLink(d.endpoint, spub, pub, sec)
    assert link.align.report()["residual_s"] < 0.01 and link.config["n_joints"] == 4
    for _ in range(30):
        link.send("cmd", targets_rad=[0.4, 0.4, 0.4, 0.4])
        time.sleep(0.01)
    link.send("cmd", targets_rad=[2.0, 0.0, 0.0, 0.0])
    time.sleep(0.1)
    with pytest.raises(DeviceFault, match="robot refused a message: rejected: joint 1 target"):
        link.check()
    for _ in range(5):
        link.send("cmd", targets_rad=[0.4, 0.4, 0.4, 0.4])
        time.sleep(0.01)
    assert np.abs(emu.positions_rad()).min() > 0.3 and d.state == "running"
    d.stop()  # SIGTERM's path: the daemon ramps the joints to straight before it exits
    time.sleep(0.8)
    assert np.abs(emu.positions_rad()).max() < 0.01
    link.close()


def test_hx711_on_the_robot_streams_to_the_laptop(tmp_path):
    from hardware.laptop.backends import HardwareClock, RemoteLoadCell, RobotLink
    from hardware.robot.fakes import FakeHX711Pins
    from hardware.robot.sensors import HX711Pair, LoadCellCalibration

    keys = generate_keys(tmp_path / "keys", quiet=True)
    emu = DynamixelBusEmulator()
    endpoint = f"tcp://127.0.0.1:{_port()}"
    cfg = DaemonConfig(
        bind=endpoint,
        server_secret_key=str(keys["server_secret"]),
        authorized_keys=str(keys["authorized"]),
        path="test",
    )
    drv = DynamixelDriver(emu.port, 1_000_000, default_calibration(), latency_timer_ms=40)
    pins = FakeHX711Pins(5, (6, 13), rate_hz=80.0, value_fn=lambda t: (100_000 + 5_000, -20_000))
    d = Daemon(cfg, drv, None, HX711Pair(pins, 5, (6, 13), rate_hz=80.0), log=lambda s: None)
    th = threading.Thread(target=d.serve_forever, daemon=True)
    th.start()
    try:
        spub, _ = zmq.auth.load_certificate(str(keys["server_public"]))
        pub, sec = zmq.auth.load_certificate(str(keys["client_secret"]))
        link = RobotLink(endpoint, spub, pub, sec)
        assert link.config["load_cell"] == "hx711"
        cell = RemoteLoadCell(link, LoadCellCalibration([1e-4, 2e-4], [100_000, 0]), HardwareClock(), 80.0)
        cell.read()
        time.sleep(0.5)
        s = cell.read()
        link.close()
    finally:
        d.stop()
        th.join(timeout=5)
        emu.close()
    assert 25 <= len(s) <= 42  # 80 Hz over 0.5 s
    assert np.allclose(s.values["force_N"][:, :2], [0.5, -4.0])  # (raw - zero) x N per unit
    assert np.all(np.diff(s.t_s) > 0) and np.all(s.arrival_s >= s.t_s - 1e-3)


# --- the gait on the robot -------------------------------------------------------------
def _fbs(c, seconds, hb_every_s=None):
    """Feedback for ``seconds`` (heartbeats every ``hb_every_s`` meanwhile, if given)."""
    out, t_end, t_hb = [], time.monotonic() + seconds, 0.0
    while time.monotonic() < t_end:
        if hb_every_s is not None and time.monotonic() >= t_hb:
            c.send("hb")
            t_hb = time.monotonic() + hb_every_s
        m = c.recv(0.05, ("fb", "event"))
        if m is not None:
            out.append(m)
    return out


def test_the_robot_runs_the_suites_cpg_and_a_set_point_change_is_smooth(robot):
    from bcfrepl.cpg import CPG, CPGConfig

    d, emu, c, *_ = robot
    cfg = c.ask("hello")["config"]
    assert cfg["heartbeat_s"] == 0.5 and "anguilliform" in cfg["cpg"]["gaits"]
    r = c.ask("gait", name="anguilliform", freq_hz=1.2)
    assert r["ok"] and r["started"] and r["setpoints"]["psi_rad"] == [0.96, 0.96, 0.96]
    first = [m for m in _fbs(c, 1.5, 0.1) if m["type"] == "fb" and m["mode"] == "cpg"]
    # the same CPG offline, from the same start: the robot's commands tick for tick
    ref = CPG(1, 4, CPGConfig(), freq_hz=1.2, psi_rad=[0.96] * 3, amp_rad=0.3, offset_rad=0.0)
    ref.reset()
    want = []
    for _ in range(61):  # the daemon's tick: the command from the state, then 5 RK4 steps of 2 ms
        want.append(ref.output()[0].copy())
        ref.rollout(5, 0.002)
    want = np.array(want)
    got = np.array([m["cmd_rad"] for m in first[:61]])
    k = len(got)
    assert k > 50 and first[0]["cpg"]["amp_rad"] == [0.0] * 4  # from rest: the amplitude ramps in (eq. 9c)
    np.testing.assert_allclose(got, want[:k], atol=1e-9)
    # a new lag and frequency: the CPG's own transition, no jump in the commands
    r = c.ask("gait", psi_rad=0.26, freq_hz=1.0)
    assert r["ok"] and not r["started"] and r["setpoints"]["amp_rad"] == [0.3] * 4
    fbs = [m for m in _fbs(c, 2.5, 0.1) if m["type"] == "fb" and m["mode"] == "cpg"]
    cmd = np.array([m["cmd_rad"] for m in fbs])
    gaps = np.diff([m["t_read_s"] for m in fbs])
    step = np.abs(np.diff(cmd, axis=0)).max(axis=1)[gaps < 0.015]  # consecutive ticks only
    assert step.max() < 2 * np.pi * 1.2 * 0.3 * 0.01 * 1.5  # never more than the beat's own speed allows
    lags = [m["cpg"]["phase_rad"] for m in fbs[-5:]]
    locked = np.angle(np.exp(1j * (np.array(lags)[:, :-1] - np.array(lags)[:, 1:])))
    assert np.allclose(locked, 0.26, atol=0.03)  # re-locked at the new lag
    hist = np.array([h[1] for h in emu.history[-50:]])
    assert np.abs(hist).max() > 0.2  # the servos swing


@pytest.mark.parametrize(
    "fields,why",
    [
        ({"name": "nosuchgait"}, "no named gait"),
        ({"freq_hz": 0}, "freq_hz"),
        ({"freq_hz": 9.0}, "freq_hz"),
        ({"psi_rad": [0.5, 0.5]}, "psi_rad must be"),
        ({"amp_rad": -0.1}, "amp_rad[0] = -0.1 is outside [0, "),
        ({"amp_rad": 0.5, "offset_rad": 0.4}, "joint 1 swings"),
    ],
)
def test_bad_set_points_get_an_error_reply(robot, fields, why):
    d, emu, c, *_ = robot
    c.ask("hello")
    r = c.ask("gait", **fields)
    assert r is not None and r["ok"] is False and why in r["error"]
    assert d.mode is None and d.counters["gaits"] == 0


def test_heartbeat_watchdog_ramps_the_gait_out_then_holds_straight(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    assert c.ask("gait", name="sub-carangiform")["ok"]
    _fbs(c, 1.5, 0.1)  # the gait runs while heartbeats come
    assert d.state == "gait" and d.counters["heartbeat_trips"] == 0
    t_last = time.monotonic()
    msgs = _fbs(c, 1.5)  # the laptop goes silent
    ev = [m for m in msgs if m["type"] == "event" and m["what"] == "heartbeat"]
    assert len(ev) == 1 and 0.5 < ev[0]["silence_s"] <= 0.53 and ev[0]["t_trip_s"] - t_last < 0.55
    fb = [m for m in msgs if m["type"] == "fb" and m["t_read_s"] >= ev[0]["t_trip_s"]]
    env = [m["cpg"]["envelope"] for m in fb if m["cpg"]]
    assert np.all(np.diff(env) < 0) and env[0] > 0.9 and env[-1] < 0.05  # a linear ramp to zero ...
    assert len(env) == pytest.approx(d.cfg.gait_ramp_s * d.cfg.loop_hz, abs=2)  # ... over gait_ramp_s
    assert fb[-1]["mode"] is None and np.abs(fb[-1]["goal_rad"]).max() < 1e-9  # then straight, held
    assert np.abs(emu.positions_rad()).max() < 0.01 and d.state == "watchdog"
    assert c.ask("gait", name="sub-carangiform")["ok"] and d.state == "gait"  # a new gait resumes


def test_stop_and_estop_end_the_gait(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    assert c.ask("gait", name="carangiform")["ok"]
    _fbs(c, 1.0, 0.1)
    assert c.ask("stop")["ok"]
    _fbs(c, d.cfg.gait_ramp_s + 0.2, 0.1)
    assert d.mode is None and d.state == "idle" and np.abs(emu.positions_rad()).max() < 0.01
    assert c.ask("gait", name="carangiform")["ok"]
    _fbs(c, 0.8, 0.1)
    c.send("estop")
    _fbs(c, 0.3, 0.1)
    assert d.state == "estop" and d.mode is None and np.abs(d.goal).max() < 1e-9
    r = c.ask("gait", name="carangiform")
    assert r["ok"] is False and "estop latched" in r["error"]


def test_sigterm_ramps_a_running_gait_out_then_straight(robot):
    d, emu, c, *_ = robot
    c.ask("hello")
    assert c.ask("gait", name="carangiform")["ok"]
    _fbs(c, 1.2, 0.1)
    assert np.abs(emu.positions_rad()).max() > 0.1
    n0 = len(emu.history)
    d.stop()  # SIGTERM's path (the signal handler calls stop)
    time.sleep(d.cfg.gait_ramp_s + 0.8)
    goals = np.array([g for _, _, g in emu.history[n0:]])
    assert np.abs(emu.positions_rad()).max() < 0.01
    # ramped, not stepped: the goal never moves by more than the swing allows in one tick
    assert np.abs(np.diff(goals, axis=0)).max() < d.cfg.max_slew_rad_s / d.cfg.loop_hz
    assert any("gait ended" in ln and '"stop"' in ln for ln in robot[5])  # the daemon's log lines


# --- bad numbers at both ends of the link -------------------------------------------------
HUGE = str(10**400)  #: an integer no float holds (float(10**400) overflows)
BAD_RAW = [  # (message type, JSON text of its fields, what the error names)
    ("gait", '"freq_hz": NaN', "non-finite"),
    ("gait", '"freq_hz": Infinity', "non-finite"),
    ("gait", '"freq_hz": 1e309', "freq_hz is non-finite"),
    ("gait", f'"freq_hz": {HUGE}', "freq_hz is out of range"),
    ("gait", '"freq_hz": 1e-300', "freq_hz = 1e-300 is outside"),
    ("gait", '"freq_hz": [1.0]', "freq_hz must be a number"),
    ("gait", '"psi_rad": 1e9', "psi_rad[0] = 1e+09 is outside (-3.14159, 3.14159]"),
    ("gait", '"psi_rad": 1e300', "psi_rad[0] = 1e+300 is outside"),
    ("gait", '"psi_rad": -3.141592653589793', "psi_rad[0] = -3.14159 is outside"),
    ("gait", f'"psi_rad": [0.5, {HUGE}, 0.5]', "psi_rad[1] is out of range"),
    ("gait", '"psi_rad": [0.5, 0.5, NaN]', "non-finite"),
    ("gait", f'"amp_rad": {HUGE}', "amp_rad[0] is out of range"),
    ("gait", '"amp_rad": [0.1, 0.1, 0.1, 1e309]', "amp_rad[3] is non-finite"),
    ("gait", '"offset_rad": -1e308', "offset_rad[0] = -1e+308 is outside"),
    ("gait", '"name": 7', "name must be"),
    ("cmd", f'"targets_rad": [{HUGE}, 0, 0, 0]', "targets_rad[0] is out of range"),
    ("cmd", '"targets_rad": [0, 0, 1e309, 0]', "targets_rad[2] is non-finite"),
    ("cmd", '"targets_rad": [0, 0, 0, true]', "targets_rad[3] is non-numeric"),
]


@pytest.mark.parametrize("kind,fields,why", BAD_RAW)
def test_every_bad_number_gets_an_error_reply_naming_its_field(robot, kind, fields, why):
    """Raw frames with NaN, inf, 1e309, 10**400, 1e-300 Hz and out-of-range lags: each gets an
    error reply that names the field, nothing moves, and the daemon still serves."""
    d, emu, c, *_ = robot
    c.ask("hello")
    c.seq += 1
    c.send(None, raw=f'{{"v": 1, "type": "{kind}", "seq": {c.seq}, "t_s": 1.0, {fields}}}'.encode())
    r = c.recv(2.0)
    assert r is not None and r["ok"] is False and why in r["error"], r
    assert d.mode is None and d.counters["accepted"] == 0 and d.counters["gaits"] == 0
    assert c.ask("ping")["ok"]


@pytest.mark.parametrize(
    "frame,why",
    [
        (f'{{"v": 1, "type": "ping", "seq": 1, "t_s": {HUGE}}}', "t_s is out of range"),
        (f'{{"v": 1, "type": "ping", "seq": {HUGE}, "t_s": 1.0}}', "seq must be"),
        ('{"v": 1, "type": "ping", "seq": 1, "t_s": 1e309}', "t_s is non-finite"),
        ('{"v": 1, "type": "ping", "seq": 1, "t_s": ' + "9" * 1900 + "}", "t_s is out of range"),
    ],
)
def test_a_malformed_header_gets_a_reply_too(robot, frame, why):
    d, emu, c, *_ = robot
    c.send(None, raw=frame.encode())
    r = c.recv(2.0)
    assert r is not None and r["ok"] is False and r["error"].startswith("malformed") and why in r["error"], r
    assert c.ask("ping")["ok"]


def test_the_lag_range_is_half_open():
    """(-pi, pi]: pi itself is a lag, -pi is refused (the same lag, named once)."""
    ok = P.check_setpoints({"psi_rad": math.pi}, 4)
    assert ok["psi_rad"] == [math.pi] * 3
    with pytest.raises(P.ProtocolError, match=r"psi_rad\[0\]"):
        P.check_setpoints({"psi_rad": -math.pi}, 4)


@pytest.fixture
def laptop(robot):
    """The laptop's own client (RobotLink + RemoteServoBus, its I/O thread running) on the robot fixture."""
    from hardware.laptop.backends import HardwareClock, RemoteServoBus, RobotLink

    d, emu, c, keys, spub, logs = robot
    cpub, csec = zmq.auth.load_certificate(str(keys["client_secret"]))
    link = RobotLink(d.endpoint, spub, cpub, csec)
    bus = RemoteServoBus(link, HardwareClock(), 0.6)
    yield d, link, bus
    link.close()


BAD_CLIENT = [  # set_gait's arguments (freq_hz, psi_rad, amp_rad, offset_rad) -> the field named
    ((float("nan"), 0.6, 0.3, 0.0), "freq_hz is non-finite"),
    ((float("inf"), 0.6, 0.3, 0.0), "freq_hz is non-finite"),
    ((1e309, 0.6, 0.3, 0.0), "freq_hz is non-finite"),
    ((10**400, 0.6, 0.3, 0.0), "freq_hz is out of range"),
    ((1e-300, 0.6, 0.3, 0.0), "freq_hz = 1e-300 is outside"),
    ((7.0, 0.6, 0.3, 0.0), "freq_hz = 7 is outside"),
    ((1.0, 1e9, 0.3, 0.0), "psi_rad[0] = 1e+09 is outside"),
    ((1.0, [0.6, 1e300, 0.6], 0.3, 0.0), "psi_rad[1] = 1e+300 is outside"),
    ((1.0, [0.6, 0.6, 10**400], 0.3, 0.0), "psi_rad[2] is out of range"),
    ((1.0, [0.6, 0.6, float("nan")], 0.3, 0.0), "psi_rad[2] is non-finite"),
    ((1.0, -4.0, 0.3, 0.0), "psi_rad[0] = -4 is outside"),
    ((1.0, 0.6, [0.3, 0.3, 0.3, float("inf")], 0.0), "amp_rad[3] is non-finite"),
    ((1.0, 0.6, -0.1, 0.0), "amp_rad[0] = -0.1 is outside"),
    ((1.0, 0.6, 0.5, 0.4), "joint 1 swings over"),
    ((1.0, 0.6, 0.3, 10**400), "offset_rad[0] is out of range"),
]


@pytest.mark.parametrize("args,why", BAD_CLIENT)
def test_the_laptop_refuses_bad_set_points_naming_the_field(laptop, args, why):
    """Checked before anything is sent: a ValueError in one line naming the field; the robot saw
    nothing, and the link (its I/O thread, its heartbeat) carries on: a good gait then runs."""
    d, link, bus = laptop
    with pytest.raises(ValueError) as e:
        bus.start_gait(*args)
    assert why in str(e.value) and "\n" not in str(e.value)
    assert d.counters["rejected"] == 0 and d.counters["gaits"] == 0
    assert link._io_thread.is_alive() and not link.io_errors
    assert bus.start_gait(1.3, 0.64, 0.3, 0.0)["ok"] and d.mode == "cpg"
    bus.stop_gait()


def test_the_laptop_refuses_bad_joint_targets_and_its_link_thread_survives(laptop):
    d, link, bus = laptop
    for targets, why in [
        ([float("nan"), 0, 0, 0], "targets_rad[0] is non-finite"),
        ([0, 10**400, 0, 0], "targets_rad[1] is out of range"),
        ([0, 0, 1e309, 0], "targets_rad[2] is non-finite"),
        ([0, 0, 0, 5.0], "targets_rad[3] = +5 rad is outside"),
        ([0, 0, 0], "3 values for 4 joints"),
    ]:
        with pytest.raises(ValueError, match=re.escape(why)):
            bus.set_targets(targets)
    with pytest.raises(ValueError, match="cannot encode"):  # the raw send refuses what JSON cannot hold
        link.send("gait", freq_hz=float("nan"))
    # a message that reaches the I/O thread unchecked is dropped there; the thread carries on
    link._push.send_pyobj((-99, "gait", {"freq_hz": float("nan")}))
    assert link.request("ping")["ok"] and link._io_thread.is_alive()
    assert link.io_errors and "gait" in link.io_errors[0]
    assert d.counters["rejected"] == 0 and d.counters["accepted"] == 0


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**420), max_value=10**420),
    st.sampled_from([1e-300, 1e309, -1e309, 10**400, math.pi, -math.pi, 5.0, 0.05, 0.0]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(freq=NUMBERS, psi=NUMBERS, amp=NUMBERS)
def test_fuzz_the_laptop_and_the_robot_agree_on_every_set_point(laptop_once, freq, psi, amp):
    """Any number through the client: the laptop refuses it (ValueError) or the robot accepts it,
    never a third outcome; whatever the laptop passes, the robot accepts; the same frame sent raw
    past the laptop's check gets an error reply or an acceptance, never silence."""
    d, link, bus, c = laptop_once
    try:
        sp = bus.check_gait(freq, psi, amp, 0.0)
    except ValueError:
        sp = None
    if sp is not None:
        r = bus.set_gait(freq, psi, amp, 0.0)
        assert r["ok"], r
        bus.stop_gait()
    assert link._io_thread.is_alive() and not link.io_errors
    c.seq += 1
    text = ", ".join(f'"{k}": {_json_number(v)}' for k, v in (("freq_hz", freq), ("psi_rad", psi), ("amp_rad", amp)))
    c.send(None, raw=f'{{"v": 1, "type": "gait", "seq": {c.seq}, "t_s": 1.0, {text}}}'.encode())
    r = c.recv(2.0)
    assert r is not None and r["ok"] is (sp is not None), (r, sp)


def _json_number(v) -> str:
    if isinstance(v, float) and not math.isfinite(v):
        return "NaN" if v != v else ("Infinity" if v > 0 else "-Infinity")
    return repr(v) if isinstance(v, float) else str(v)


@pytest.fixture(scope="module")
def laptop_once(tmp_path_factory):
    """One robot and one laptop for the whole fuzz run (hypothesis calls the test many times)."""
    from hardware.laptop.backends import HardwareClock, RemoteServoBus, RobotLink

    tmp = tmp_path_factory.mktemp("fuzz")
    keys = generate_keys(tmp / "keys", quiet=True)
    raw_keys = generate_keys(tmp / "keys", quiet=True, client_name="raw")  # its own sequence numbers
    emu, endpoint, cfg, drv = _emulated_robot(keys)
    d = Daemon(cfg, drv, log=lambda s: None)
    th = threading.Thread(target=d.serve_forever, daemon=True)
    th.start()
    spub, _ = zmq.auth.load_certificate(str(keys["server_public"]))
    cpub, csec = zmq.auth.load_certificate(str(keys["client_secret"]))
    link = RobotLink(endpoint, spub, cpub, csec)
    bus = RemoteServoBus(link, HardwareClock(), 0.6)
    c = Client(endpoint, spub, raw_keys["client_secret"])
    yield d, link, bus, c
    c.close()
    link.close()
    d.stop()
    th.join(timeout=5)
    emu.close()


def test_the_daemons_state_machine_is_a_declared_table(robot):
    """Every state has its allowed moves; an e-stop and a fault are reachable from each; the
    latched states leave only through release (to idle); a move off the table is refused."""
    from hardware.robot.robotd import TRANSITIONS, Phase

    assert set(TRANSITIONS) == set(Phase)
    for ph, moves in TRANSITIONS.items():
        assert {Phase.ESTOP, Phase.FAULT} <= moves | {ph}
    assert TRANSITIONS[Phase.ESTOP] - {Phase.FAULT, Phase.ESTOP} == {Phase.IDLE}
    assert TRANSITIONS[Phase.FAULT] - {Phase.FAULT, Phase.ESTOP} == {Phase.IDLE}
    d, *_ = robot
    assert set(d.handlers) == set(P.CLIENT_TYPES)
    d.phase = Phase.ESTOP
    with pytest.raises(RuntimeError, match="ESTOP -> GAIT"):
        d._go(Phase.GAIT)
    d.phase = Phase.IDLE

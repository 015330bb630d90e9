"""The rig's trials through bcfrepl-robotd against the emulators: each trial kind end to end
from the command line, the MCAP content, the link-loss watchdog measured from the servos, device faults
closing the log, the guided calibrations, keys and the e-stop command."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bcfrepl import paths
from bcfrepl.cli import main
from bcfrepl.logs import read_log
from hardware.emulators import (
    DynamixelBusEmulator,
    EmulatedSite,
    SerialLoggerEmulator,
    ToyWorld,
)
from hardware.measurements import record as _record

EMULATED = paths.ROOT / "hardware" / "EMULATED.toml"
ENV = {**os.environ, "MUJOCO_GL": "egl"}


def _run(args, timeout=120, env=None):
    return subprocess.run(
        [sys.executable, "-m", "bcfrepl.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**ENV, **(env or {})},
        cwd=paths.ROOT,
    )


def test_thrust_trial_through_the_daemon(tmp_path):
    out = tmp_path / "thrust.mcap"
    tmp = tmp_path / "tmp"  # the emulated site's temporary directory (keys, configs) is removed at the end
    tmp.mkdir()
    r = _run(
        [
            "rig",
            "run",
            "thrust",
            "--backend",
            "hardware",
            "--config",
            str(EMULATED),
            "--seconds",
            "4",
            "--gait",
            "anguilliform",
            "--out",
            str(out),
            "--quiet",
        ],
        env={"TMPDIR": str(tmp)},
    )
    assert r.returncode == 0, r.stderr
    assert not list(tmp.glob("bcfrepl-emulated-*"))
    log = read_log(out)
    info = log.info()
    assert log.metadata["end"]["stop_reason"] == "completed" and log.metadata["trial"]["backend"] == "hardware"
    rates = {t: log.count(t) for t in ("/servo/joints", "/cpg/state", "/mount/force", "/mocap/head", "/power")}
    # the gait runs on the robot: its CPG's state at the daemon's 100 Hz over 4 s, and over the ramp out
    assert log.metadata["control"]["cpg_on"] == "robot" and log.metadata["control"]["servo_feedback"] == "measured"
    ramp_s = log.metadata["control"]["robot"]["gait_ramp_s"]
    assert 0.9 * 400 <= rates["/cpg/state"] <= (4 + ramp_s) * 100 + 5
    cs = log.arrays("/cpg/state")
    assert 0.0095 < np.median(np.diff(cs["time_s"])) < 0.0105
    assert np.all(np.diff(cs["t_robot_s"]) > 0)  # the robot's own tick times, in order
    j = log.arrays("/servo/joints")
    assert np.abs(j["goal_rad"][-1]).max() < 1e-3  # the trial ends with the gait ramped out, straight
    dt = np.diff(j["time_s"])
    assert 0.0095 < np.median(dt) < 0.0105  # servo feedback at the daemon's 100 Hz loop
    f = log.arrays("/mount/force")
    assert 450 < 1 / np.median(np.diff(f["time_s"])) < 550  # the recorder's 500 Hz
    m = log.arrays("/mocap/head")
    assert 90 < 1 / np.median(np.diff(m["time_s"])) < 110
    p = log.arrays("/power")
    assert np.all(p["power_W"] > 4.0) and np.all(p["voltage_V"] > 7.0)  # Pi + servos on a 7.4 V rail
    # the commanded gait is visible in the servo feedback: measured follows command with a small lag
    sel = (j["time_s"] > 1.0) & (j["time_s"] < 4.0)
    c, q = j["command_rad"][sel], j["measured_rad"][sel]
    lags = range(0, 8)
    corr = [np.corrcoef(c[: len(c) - k, 3], q[k:, 3])[0, 1] for k in lags]
    assert max(corr) > 0.97 and np.argmax(corr) <= 5
    assert np.abs(q[:, 3]).max() == pytest.approx(np.abs(c[:, 3]).max(), rel=0.1)
    zc = np.nonzero(np.diff(np.sign(q[:, 0] - q[:, 0].mean())))[0]
    assert len(zc) in (5, 6, 7)  # 1 Hz tail beat: two crossings per cycle over ~3 s
    al = log.metadata["clock_alignment"]
    assert al["robot"]["residual_s"] < 0.01 and al["load_cell"]["samples"] > 1000 and "residual_p95_s" in al["mocap"]
    assert log.metadata["trial"]["rig"]["robot"]["servo_kind"] == "dynamixel"
    assert log.metadata["trial"]["rig"]["rates_hz"] == {
        "servo_loop": 100.0,
        "power": 100.0,
        "load_cell": 500.0,
        "mocap": 100.0,
    }
    _record(
        "thrust_trial",
        {
            "command": "bcfrepl rig run thrust --backend hardware --config hardware/EMULATED.toml",
            "servo_rate_hz": float(1 / np.median(dt)),
            "force_rate_hz": float(1 / np.median(np.diff(f["time_s"]))),
            "mocap_rate_hz": float(1 / np.median(np.diff(m["time_s"]))),
            "command_feedback_correlation": float(max(corr)),
            "feedback_lag_ticks": int(np.argmax(corr)),
            "clock_alignment": al,
            "counts": info.get("counts", rates),
        },
    )


# swim in make test; turn and backward are the same path with other set points (make test-all)
@pytest.mark.parametrize(
    "kind", ["swim", pytest.param("turn", marks=pytest.mark.slow), pytest.param("backward", marks=pytest.mark.slow)]
)
def test_free_trials_through_the_daemon(tmp_path, kind):
    """The emulated pool is physical: a forward gait swims forward, the backward gait (small head)
    backward, the turning offsets turn the robot the way the twin turns (toward -yaw for D > 0)."""
    out = tmp_path / f"{kind}.mcap"
    r = _run(["rig", "run", kind, "--backend", "hardware", "--seconds", "3", "--out", str(out), "--quiet"])
    assert r.returncode == 0, r.stderr
    log = read_log(out)
    assert log.metadata["end"]["stop_reason"] == "completed" and log.count("/mount/force") == 0
    m = log.arrays("/mocap/head")
    x = m["pose.position.x"]
    from bcfrepl.rig.devices import quat_xyzw_to_yaw

    yaw = np.unwrap(quat_xyzw_to_yaw(np.stack([m[f"pose.orientation.{k}"] for k in "xyzw"], -1)))
    dx = x[-1] - x[0]
    if kind == "backward":
        assert dx < -0.02  # a head-ward wave and the small head: tail first
    else:
        assert dx > 0.1
    if kind == "turn":
        assert yaw[-1] - yaw[0] < -0.3  # offsets D = [0, .3, .3, .3]
    else:
        assert abs(yaw[-1] - yaw[0]) < 0.15
    assert "hidden" in log.metadata["trial"]["rig"]["emulated"]["world"]


def _site(tmp_path, mount="swim"):
    site = EmulatedSite(tmp_path / "site", mount=mount, in_process=True)
    cfg = site.start()
    return site, cfg


@pytest.mark.parametrize("control", ["laptop", "robot"])
def test_link_loss_watchdog_latency(tmp_path, control):
    """The laptop dies mid-trial. Streaming (``--control laptop``): the 200 ms command watchdog sends
    the joints straight. Gait on the robot: the 0.5 s heartbeat watchdog ramps the amplitude out over
    the daemon's gait ramp, then holds straight."""
    site, cfg = _site(tmp_path)
    try:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "bcfrepl.cli",
                "rig",
                "run",
                "swim",
                "--backend",
                "hardware",
                "--config",
                str(cfg),
                "--seconds",
                "20",
                "--control",
                control,
                "--out",
                str(tmp_path / "killed.mcap"),
                "--quiet",
            ],
            env=ENV,
            cwd=paths.ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end:  # wait until the tail beats at full amplitude
            h = site.bus.history[-50:]
            if h and np.abs(np.array([g for _, _, g in h])).max() > 0.25:
                break
            time.sleep(0.05)
        time.sleep(0.3)
        os.kill(p.pid, signal.SIGKILL)  # the laptop side dies mid-trial
        t_kill = time.monotonic()
        p.wait()
        time.sleep(0.8 if control == "laptop" else 1.6)
        what = "watchdog" if control == "laptop" else "heartbeat"
        ev = [
            json.loads(re.sub(rf"^robotd: {what} ", "", ln))
            for ln in site.daemon_log
            if ln.startswith(f"robotd: {what} ")
        ]
        assert len(ev) == 1, site.daemon_log[-5:]
        ev = ev[0]
        hist = [(t, np.array(q)) for t, q, _ in site.bus.history if t >= ev["t_trip_s"]]
        reach = next(t for t, q in hist if np.abs(q).max() < 0.02)
    finally:
        site.stop()
    trip_s = ev["silence_s"]
    reach_s = reach - ev["t_trip_s"]
    last = ev["last_cmd_s"] if control == "laptop" else ev["last_hb_s"]
    if control == "laptop":
        assert 0.2 < trip_s <= 0.2 + 0.03  # no valid command for 200 ms -> safe pose (noticed within ~1 tick)
        # last_cmd_s is the daemon's receive time: a command sent just before the kill may still be in
        # the socket when t_kill is read, and is received within one servo-loop tick (1 / 100 Hz)
        assert last <= t_kill + 0.01 and ev["t_trip_s"] - t_kill < 0.23
        assert reach_s < 0.2  # the emulated servos are straight within 200 ms of the trip
    else:
        hb_s, ramp_s = site.heartbeat_s, site.gait_ramp_s
        assert hb_s < trip_s <= hb_s + 0.03  # no heartbeat for 0.5 s -> the gait ramps out
        assert last <= t_kill + 0.01 and ev["t_trip_s"] - t_kill < hb_s + 0.03
        assert reach_s < ramp_s + 0.2  # ramped out over the gait ramp, then straight
    name = "watchdog" if control == "laptop" else "heartbeat_watchdog"
    _record(
        name,
        {
            "test": f"tests/test_hardware_trials.py::test_link_loss_watchdog_latency[{control}]",
            "silence_to_trip_ms": round(trip_s * 1000, 1),
            "trip_to_safe_pose_ms": round(reach_s * 1000, 1),
            "last_command_to_safe_pose_ms": round((reach - last) * 1000, 1),
        },
    )
    print(
        f"\n{what}: {trip_s * 1000:.1f} ms of silence -> safe pose; servos within 0.02 rad "
        f"{reach_s * 1000:.1f} ms later ({(reach - last) * 1000:.1f} ms after the last message)"
    )


@pytest.mark.parametrize("fault", ["servo", "mocap", "link"])
def test_device_fault_closes_the_log_with_the_fault(tmp_path, fault):
    site, cfg = _site(tmp_path, "swim")
    out = tmp_path / "fault.mcap"
    try:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "bcfrepl.cli",
                "rig",
                "run",
                "swim",
                "--backend",
                "hardware",
                "--config",
                str(cfg),
                "--seconds",
                "20",
                "--out",
                str(out),
                "--quiet",
            ],
            env=ENV,
            cwd=paths.ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end and not (site.bus.history and np.abs(site.bus.history[-1][2]).max() > 0.1):
            time.sleep(0.05)
        time.sleep(0.5)
        if fault == "servo":
            site.bus.inject_error(3, bit=5)
        elif fault == "mocap":
            site.natnet.paused.set()
        else:
            site.proc.kill()  # the robot's daemon dies
        _, err = p.communicate(timeout=30)
    finally:
        site.stop()
    assert p.returncode == 1
    log = read_log(out)  # complete and readable
    stop = log.metadata["end"]["stop_reason"]
    want = {
        "servo": "dynamixel ID 3: hardware error overload",
        "mocap": "motion capture lost",
        "link": "link lost: no feedback from the robot",
    }[fault]
    assert stop.startswith("fault: ") and want in stop and want in err
    assert any(level == "ERROR" and want in msg for _, level, msg in log.events())
    assert log.count("/servo/joints") > 50


def test_calibrate_servos_guided(tmp_path, monkeypatch):
    from hardware.keys import generate_keys
    from hardware.servos import load_calibration

    keys = generate_keys(tmp_path / "k", quiet=True)
    bus = DynamixelBusEmulator()
    d = tmp_path / "robotd.toml"
    d.write_text(
        f'[daemon]\nbind = "tcp://127.0.0.1:5999"\nserver_secret_key = "{keys["server_secret"]}"\n'
        f'authorized_keys = "{keys["authorized"]}"\n[servos]\nkind = "dynamixel"\nport = "{bus.port}"\n'
        f"latency_timer_ms = 40\n"
    )
    zeros = {1: 0.10, 2: -0.05, 3: 0.0, 4: 0.2}
    dirs = {1: 1, 2: -1, 3: 1, 4: -1}

    def answer(prompt):  # the "user" moves the joint the prompt names
        i = int(re.search(r"ID (\d+)", prompt).group(1))
        bus.set_position_rad(i, zeros[i] + (0.0 if "straight" in prompt else 0.5 * dirs[i]))
        return ""

    import hardware.rig_calibration as hc

    monkeypatch.setattr(hc, "input", answer, raising=False)
    monkeypatch.setattr("builtins.input", answer)
    try:
        assert main(["rig", "calibrate", "servos", "--config", str(d), "--out", str(tmp_path / "cal.toml")]) == 0
    finally:
        bus.close()
    cal = load_calibration(tmp_path / "cal.toml")
    assert [j.id for j in cal.joints] == [1, 2, 3, 4]
    for j in cal.joints:
        assert j.zero_offset_rad == pytest.approx(zeros[j.id], abs=2e-3) and j.direction == dirs[j.id]


def test_calibrate_load_cell_from_known_weights(tmp_path, monkeypatch):
    bus = DynamixelBusEmulator()
    emu = SerialLoggerEmulator(ToyWorld(bus), n_per_unit=(2e-4, 1.5e-4), zero_raw=(1234, -4321))
    cfg = tmp_path / "rig.toml"
    cfg.write_text(f'[load_cell]\nkind = "serial"\nport = "{emu.port}"\n')

    def answer(prompt):
        w = float(re.search(r"hang ([\d.]+) kg", prompt).group(1))
        emu.extra_N = np.array([w * 9.80665, 0.0]) if "+x" in prompt else np.array([0.0, w * 9.80665])
        return ""

    monkeypatch.setattr("builtins.input", answer)
    try:
        rc = main(
            [
                "rig",
                "calibrate",
                "load-cell",
                "--config",
                str(cfg),
                "--out",
                str(tmp_path / "lc.toml"),
                "--weights",
                "0,0.1,0.2,0.5",
                "--seconds",
                "0.3",
            ]
        )
    finally:
        emu.close()
        bus.close()
    assert rc == 0
    from hardware.sensors import load_load_cell_calibration

    cal = load_load_cell_calibration(tmp_path / "lc.toml")
    assert cal.n_per_unit == pytest.approx([2e-4, 1.5e-4], rel=0.01)
    assert cal.zero_raw == pytest.approx([1234, -4321], abs=20) and max(cal.residual_N) < 0.01
    assert (
        main(
            [
                "rig",
                "calibrate",
                "load-cell",
                "--config",
                str(cfg),
                "--out",
                str(tmp_path / "x.toml"),
                "--weights",
                "0,0",
            ]
        )
        == 2
    )


def test_keys_and_estop_commands(tmp_path, capsys):
    assert main(["rig", "keys", "--dir", str(tmp_path / "keys")]) == 0
    for f in ("server.key", "server.key_secret", "client.key", "client.key_secret", "authorized/client.key"):
        assert (tmp_path / "keys" / f).is_file()
    assert oct((tmp_path / "keys" / "client.key_secret").stat().st_mode & 0o777) == "0o600"
    site, cfg = _site(tmp_path, "thrust")
    try:
        assert main(["rig", "estop", "--config", str(cfg)]) == 0
        time.sleep(0.2)
        assert any("robotd: estop" in ln for ln in site.daemon_log)
        assert main(["rig", "estop", "--config", str(cfg), "--release"]) == 0
    finally:
        site.stop()
    assert "e-stop sent: ok" in capsys.readouterr().out


def test_bad_config_is_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[link]\nendpoint = "tcp://127.0.0.1:1"\nserver_public_key = "missing.key"\n')
    r = _run(["rig", "run", "thrust", "--backend", "hardware", "--config", str(bad), "--seconds", "1", "--quiet"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "server_public_key" in r.stderr and "does not exist" in r.stderr
    r = _run(["rig", "run", "thrust", "--config", str(bad)])
    assert r.returncode == 2 and "only for --backend hardware" in r.stderr


def test_a_laptop_not_on_the_allowlist_fails_in_one_line(tmp_path):
    from hardware.keys import generate_keys

    site, cfg = _site(tmp_path, "thrust")
    try:
        other = generate_keys(tmp_path / "other", quiet=True, client_name="stranger")
        text = cfg.read_text()
        text = re.sub(r'client_secret_key = ".*"', f'client_secret_key = "{other["client_secret"]}"', text)
        (tmp_path / "stranger.toml").write_text(text)
        t0 = time.monotonic()
        r = _run(
            [
                "rig",
                "run",
                "thrust",
                "--backend",
                "hardware",
                "--config",
                str(tmp_path / "stranger.toml"),
                "--seconds",
                "1",
                "--quiet",
                "--out",
                str(tmp_path / "x.mcap"),
            ]
        )
        took = time.monotonic() - t0
    finally:
        site.stop()
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "not on the allowlist" in r.stderr and took < 30
    assert not (tmp_path / "x.mcap").exists()


def test_emulate_command_runs_a_site_and_stops_it(tmp_path, capsys):
    assert main(["rig", "emulate", "--dir", str(tmp_path / "site"), "--seconds", "0.5"]) == 0
    out = capsys.readouterr().out
    assert f"--config {tmp_path / 'site' / 'rig.toml'}" in out and (tmp_path / "site" / "robotd.toml").is_file()


def test_a_trial_with_both_cores_busy_completes(tmp_path):
    """Two CPU hogs (one per core of a CI runner) beside a full thrust trial through the emulated
    site: the gait runs on the robot, the heartbeat comes from the link's own thread, so the
    trial completes with no watchdog trip."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(max(2, os.cpu_count() or 2))]
    out = tmp_path / "loaded.mcap"
    try:
        time.sleep(0.3)
        r = _run(
            [
                "rig",
                "run",
                "thrust",
                "--backend",
                "hardware",
                "--seconds",
                "4",
                "--gait",
                "anguilliform",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        busy = [h.poll() is None for h in hogs]
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert all(busy)  # the hogs ran through the whole trial
    assert r.returncode == 0, r.stderr
    log = read_log(out)
    assert log.metadata["end"]["stop_reason"] == "completed" and log.metadata["control"]["cpg_on"] == "robot"
    msgs = [m for _, _, m in log.events()]
    assert not [m for m in msgs if "watchdog" in m or "heartbeat" in m], msgs
    cs = log.arrays("/cpg/state")
    gaps = np.diff(cs["t_robot_s"])
    _record(
        "loaded_trial",
        {
            "test": "tests/test_hardware_trials.py::test_a_trial_with_both_cores_busy_completes",
            "cpu_hogs": len(hogs),
            "max_tick_late_ms": round(log.metadata["end"]["max_tick_late_s"] * 1000, 1),
            "robot_tick_gap_max_ms": round(float(gaps.max()) * 1000, 1),
            "robot_tick_gap_p99_ms": round(float(np.percentile(gaps, 99)) * 1000, 1),
        },
    )


def test_the_physical_world_keeps_up_and_its_parameters_stay_hidden(tmp_path):
    """The emulated load cell and cameras follow a MuJoCo simulation of a robot whose parameters
    (hardware.emulators.HIDDEN_PARAMS) differ from the suite's default; the simulation keeps up with
    the wall clock on one core; no log and no file of the site holds those parameters."""
    from bcfrepl.params import load_params
    from hardware.emulators import HIDDEN_PARAMS, hidden_params

    site = EmulatedSite(tmp_path / "site", mount="thrust", in_process=True)
    cfg = site.start()
    out = tmp_path / "thrust.mcap"
    try:
        from bcfrepl.rig.trials import TrialSpec, run_trial

        r = run_trial(TrialSpec(kind="thrust", seconds=3, hardware_config=str(cfg)), out, "hardware", progress=False)
        cost = np.array(site.world.wall_per_sim)
        world_params = site.world.params
    finally:
        site.stop()
    assert r.ok, f"the trial stopped: {r.stop_reason}"
    assert world_params.digest() == hidden_params().digest() and site.world.unstable == 0
    default = load_params("default")
    assert world_params.fin_span_m != default.fin_span_m and world_params.big_head_mass_kg != default.big_head_mass_kg
    assert np.median(cost) < 0.5  # wall s per simulated s: real time on one core with room to spare
    # the log holds the laptop's parameter set, not the hidden one; neither do the site's files
    log = read_log(out)
    logged = log.metadata["trial"]["params"]
    assert logged["fin_span_m"] == default.fin_span_m != HIDDEN_PARAMS["fin_span_m"]
    secret = [hidden_params().digest(), hidden_params("small").digest(), "emulated-robot"]
    for f in [out, *(p for p in (tmp_path / "site").rglob("*") if p.is_file())]:
        text = f.read_bytes()
        assert not [s for s in secret if s.encode() in text], f
        assert b"fluidcoef" not in text or f == out  # the log's own parameter set names them
    # physics: the force follows the tail beat (2f in the thrust, f in the lateral force)
    a = log.arrays("/mount/force")
    sel = a["time_s"] > a["time_s"][-1] - 2.0
    fy = a["force_N.y"][sel] - a["force_N.y"][sel].mean()
    spec = np.abs(np.fft.rfft(fy))
    f_hz = np.fft.rfftfreq(len(fy), np.median(np.diff(a["time_s"])))
    assert abs(f_hz[np.argmax(spec[1:]) + 1] - 1.0) < 0.3
    _record(
        "physical_world",
        {
            "test": "tests/test_hardware_trials.py::test_the_physical_world_keeps_up_and_its_parameters_stay_hidden",
            "wall_per_sim_s_median": round(float(np.median(cost)), 3),
            "wall_per_sim_s_p95": round(float(np.percentile(cost, 95)), 3),
        },
    )


@pytest.mark.parametrize("control", ["robot", "laptop"])
def test_pwm_servos_are_logged_as_commanded_and_analyze_says_so(tmp_path, monkeypatch, control):
    """PCA9685 servos report nothing back: the trial logs the goal sent, never a measured angle,
    whether the CPG runs on the robot or the laptop streams the targets, and ``rig analyze`` names
    what its kinematics are built from."""
    import threading

    import zmq.auth

    from bcfrepl.rig import trials
    from bcfrepl.rig.analyze import summarize
    from hardware.backends import HardwareClock, HardwareRig, RemoteServoBus, RobotLink
    from hardware.fakes import FakeSMBus
    from hardware.keys import generate_keys
    from hardware.robotd import Daemon, DaemonConfig
    from hardware.servos import PCA9685Driver, default_calibration

    keys = generate_keys(tmp_path / "keys", quiet=True)
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    cfg = DaemonConfig(
        bind=endpoint, server_secret_key=str(keys["server_secret"]), authorized_keys=str(keys["authorized"]), path="t"
    )
    bus = FakeSMBus("pca9685")
    d = Daemon(cfg, PCA9685Driver(bus, 0x40, default_calibration("pca9685")), log=lambda s: None)
    th = threading.Thread(target=d.serve_forever, daemon=True)
    th.start()

    def make_rig(backend, mount, params, seed, hardware_config=""):
        spub, _ = zmq.auth.load_certificate(str(keys["server_public"]))
        pub, sec = zmq.auth.load_certificate(str(keys["client_secret"]))
        link = RobotLink(endpoint, spub, pub, sec, link_timeout_s=1.0)
        clock = HardwareClock()
        rig = HardwareRig("hardware", clock, RemoteServoBus(link, clock, params.joint_range_rad), None, None, None, {})
        rig._closers, rig.link = [link.close], link
        return rig

    monkeypatch.setattr(trials, "make_rig", make_rig)
    out = tmp_path / "pwm.mcap"
    try:
        spec = trials.TrialSpec(kind="swim", seconds=2.0, control=control)
        r = trials.run_trial(spec, out, backend="hardware", progress=False)
    finally:
        d.stop()
        th.join(timeout=5)
    assert r.ok
    log = read_log(out)
    assert log.metadata["control"]["servo_feedback"] == "commanded" and log.metadata["control"]["cpg_on"] == control
    j = log.arrays("/servo/joints")
    assert "measured_rad" not in j and set(np.unique(log.arrays("/servo/joints")["feedback"])) == {"commanded"}
    assert np.abs(j["goal_rad"]).max() > 0.2  # the gait ran on the PWM servos
    assert bus.pca9685_pulse_us(0) == pytest.approx(1500, abs=6)  # and ended straight
    s = summarize(out)
    assert s["servo_angles"].startswith("commanded only") and "nothing back" in s["servo_angles"]
    assert "read back" not in s["servo_angles"]
    from bcfrepl.rig.analyze import joint_angles  # a log that filed the PWM goal as measured_rad

    assert joint_angles({"measured_rad": j["goal_rad"]}, "commanded")[1].startswith("commanded only")


def test_a_killed_laptop_leaves_the_robot_to_its_heartbeat_watchdog(tmp_path):
    """The laptop is killed (SIGKILL) mid-trial with both cores busy; the emulated site, hosted
    apart as a robot is, runs on: the daemon's log shows the heartbeat watchdog trip one
    heartbeat timeout after the laptop's last heartbeat, the gait's ramp out over gait_ramp_s,
    then the site stops by itself."""
    site_log = tmp_path / "site.log"
    cfg = tmp_path / "emulated.toml"
    cfg.write_text(EMULATED.read_text() + f'log = "{site_log}"\n')
    hogs = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(max(2, os.cpu_count() or 2))]
    laptop = None
    try:
        args = ["rig", "run", "thrust", "--backend", "hardware", "--config", str(cfg), "--seconds", "30"]
        laptop = subprocess.Popen(
            [sys.executable, "-m", "bcfrepl.cli", *args, "--out", str(tmp_path / "t.mcap"), "--quiet"],
            env=ENV,
            cwd=paths.ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        t_end = time.monotonic() + 90
        while "robotd: gait started" not in (site_log.read_text() if site_log.exists() else ""):
            assert time.monotonic() < t_end and laptop.poll() is None, "the gait never started"
            time.sleep(0.05)
        time.sleep(1.0)  # mid-trial
        t_kill = time.monotonic()  # CLOCK_MONOTONIC: the daemon's clock on this machine
        laptop.kill()
        laptop.wait()
        t_end = time.monotonic() + 30
        while "site: stopped" not in site_log.read_text():
            assert time.monotonic() < t_end, site_log.read_text()[-2000:]
            time.sleep(0.1)
        busy = [h.poll() is None for h in hogs]
    finally:
        for p in hogs + ([laptop] if laptop else []):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert all(busy)
    text = site_log.read_text()

    def event(what):
        rows = [ln.split(f"robotd: {what} ", 1)[1] for ln in text.splitlines() if f"robotd: {what} " in ln]
        return [json.loads(r) for r in rows]

    trips, ended = event("heartbeat"), event("gait ended")
    assert len(trips) == 1 and len(ended) == 1, text[-2000:]
    hb, ramp = 0.5, 0.5  # the emulated site's heartbeat_s and gait_ramp_s (EmulatedSite's defaults)
    trip = trips[0]
    assert trip["last_hb_s"] <= t_kill + 0.01  # no heartbeat after the kill
    assert t_kill - trip["last_hb_s"] < 0.35  # the laptop's heartbeat ran until it died (every 0.1 s)
    assert hb <= trip["silence_s"] < hb + 0.3
    ramp_s = ended[0]["t_s"] - trip["t_trip_s"]
    assert ended[0]["reason"] == "heartbeat" and ramp - 0.02 <= ramp_s < ramp + 0.3
    counters = json.loads(text.split("robotd: stopped; counters ", 1)[1].splitlines()[0])
    assert counters["heartbeat_trips"] == 1 and counters["faults"] == 0
    assert "laptop process" in text and "gone" in text
    _record(
        "killed_laptop",
        {
            "test": "tests/test_hardware_trials.py::test_a_killed_laptop_leaves_the_robot_to_its_heartbeat_watchdog",
            "cpu_hogs": len(hogs),
            "kill_to_trip_ms": round((trip["t_trip_s"] - t_kill) * 1000, 1),
            "silence_ms": round(trip["silence_s"] * 1000, 1),
            "ramp_out_ms": round(ramp_s * 1000, 1),
        },
    )


def test_a_set_point_the_laptop_refuses_is_one_line_and_the_log_says_so(tmp_path):
    """1e-300 Hz (a frozen gait) through the hardware backend: refused on the laptop before anything
    is sent, one line naming the field, exit 2; the log is closed with the reason, not 'completed'."""
    out = tmp_path / "bad.mcap"
    r = _run(["rig", "run", "thrust", "--backend", "hardware", "--freq", "1e-300", "--seconds", "2", "--out", str(out)])
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and "freq_hz = 1e-300 is outside" in err[0], r.stderr
    assert read_log(out).metadata["end"]["stop_reason"].startswith("refused: freq_hz")

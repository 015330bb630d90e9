"""The rig: the twin's devices, trials writing MCAP, analysis from logs, named gaits, CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bcfrepl.cli import main
from bcfrepl.logs import read_log
from bcfrepl.params import load_params
from bcfrepl.rig import analyze
from bcfrepl.rig.devices import HardwareNotImplemented
from bcfrepl.rig.named_gaits import NAMES, TARGETS_N, load_gait, regenerate
from bcfrepl.rig.sim_twin import SimTwin, TwinConfig, make_sim_rig
from bcfrepl.rig.trials import TrialSpec, make_rig, run_trial

QUIET = TwinConfig(
    servo_noise_rad=0.0,
    servo_resolution_rad=1e-12,
    load_cell_noise_N=0.0,
    load_cell_bias_N=0.0,
    mocap_noise_m=0.0,
    mocap_yaw_noise_rad=0.0,
    mocap_dropout=0.0,
    power_noise_A=0.0,
    power_noise_V=0.0,
)


def _wave(rig, seconds, t0=0.0, period=0.01, psi=0.7):
    for k in range(int(round(seconds / period))):
        t = t0 + k * period
        rig.servos.set_targets(0.3 * np.sin(2 * np.pi * t - psi * np.arange(4)))
        rig.clock.wait_until(t + period)


def test_forward_kinematics_matches_the_simulated_midline():
    tw = SimTwin(load_params("default"), "swim", 0, QUIET)
    from bcfrepl.rig.sim_twin import SimClock, SimServoBus

    bus, clock = SimServoBus(tw), SimClock(tw)
    for k in range(100):
        bus.set_targets(0.3 * np.sin(2 * np.pi * k * 0.01 - 0.7 * np.arange(4)))
        clock.wait_until((k + 1) * 0.01)
    tr = tw._last
    pts = analyze.body_points_xy_m(tr.head_xy_m[0], tr.heading_rad[0], tr.joint_pos_rad[0], tw.params)
    assert np.abs(pts - tr.midline_xyz_m[0, :, :, :2]).max() < 1e-9


def test_device_rates_latency_and_noise():
    rig = make_sim_rig("thrust", load_params("default"), seed=3)
    off = rig.load_cell.tare(0.5)
    assert np.abs(off[:2]).max() > 0.005  # a bias was drawn and is now removed
    rig.clock.wait_until(1.5)  # at rest
    cell, mocap, power = rig.load_cell.read(), rig.mocap.read(), rig.power.read()
    assert len(cell) == 500  # 500 Hz
    F = cell.values["force_N"]
    assert np.abs(F.mean(axis=0)).max() < 0.01 and 0.015 < F[:, 0].std() < 0.025  # tared, noise 0.02 N
    assert 0.9 * 150 < len(mocap) <= 150  # 100 Hz over 1.5 s, a few frames dropped
    assert np.allclose(mocap.arrival_s - mocap.t_s, 0.015)
    assert mocap.arrival_s.max() <= rig.clock.now_s() + 1e-12  # nothing from the future
    assert np.allclose(np.diff(power.t_s), 0.01) and np.all(power.values["power_W"] > 4.0)  # >= electronics
    t, q = rig.servos.read_angles()
    assert t == pytest.approx(1.5) and np.allclose(q / 0.00511, np.round(q / 0.00511))


def test_servo_latency_and_response():
    rig = make_sim_rig("thrust", load_params("default"), seed=0, config=QUIET)
    rig.servos.set_targets([0.3, 0, 0, 0])
    rig.clock.wait_until(0.004)
    assert abs(rig.servos.read_angles()[1][0]) < 1e-3  # not yet: 4 ms latency
    rig.clock.wait_until(0.2)
    assert rig.servos.read_angles()[1][0] == pytest.approx(0.3, abs=0.03)


def test_twin_is_seeded():
    def run(seed):
        rig = make_sim_rig("thrust", load_params("default"), seed=seed)
        _wave(rig, 0.5)
        return rig.load_cell.read().values["force_N"], rig.mocap.read().values["position_m"]

    a, b, c = run(1), run(1), run(2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_thrust_trial_log_and_agreement_with_the_gait_evaluator(tmp_path):
    from bcfrepl.gaits import Gait, evaluate_one

    out = tmp_path / "t.mcap"
    res = run_trial(TrialSpec(kind="thrust", gait="anguilliform", seconds=4.0), out, progress=False)
    assert res.ok and out.exists()
    log = read_log(out)
    assert log.complete
    assert set(log.topics) == {"/mount/force", "/servo/joints", "/cpg/state", "/mocap/head", "/power", "/events"}
    md = log.metadata["trial"]
    assert md["kind"] == "thrust" and md["gait"]["name"] == "anguilliform" and md["params_digest"]
    assert md["rig"]["twin"]["mocap_rate_hz"] == 100.0 and "commit" in md
    assert "load_cell_tare_N" in log.metadata["calibration"]
    info = {r["topic"]: r for r in log.info()["topics"]}
    assert info["/mount/force"]["rate_hz"] == pytest.approx(500, rel=0.01)
    assert info["/cpg/state"]["rate_hz"] == pytest.approx(100, rel=0.01)
    s = analyze.summarize(log)
    g = load_gait("anguilliform").gait
    ref = evaluate_one(Gait.make(g.psi_rad, 1.0, 0.3, 0.0, "big"), load_params("default"))
    # the same physics through the devices: F_a within 3 % (servo lag, noise, 100 Hz hold)
    assert s["mean_force_N"] == pytest.approx(ref["mean_force_N"], rel=0.03)
    assert s["tail_beat_hz"] == pytest.approx(1.0, abs=0.02)
    ev = [e[2] for e in log.events()]
    assert any(e.startswith("trial start") for e in ev) and any("trial stop: completed" in e for e in ev)
    j = log.arrays("/servo/joints")
    assert np.abs(j["command_rad"][-1]).max() == 0.0  # ends in the safe pose


def test_swim_turn_backward_trials(tmp_path):
    from bcfrepl.gaits import Gait, evaluate_one

    res = {}
    for kind, gait in (("swim", "sub-carangiform"), ("turn", "sub-carangiform"), ("backward", "backward")):
        r = run_trial(TrialSpec(kind=kind, gait=gait, seconds=8.0), tmp_path / f"{kind}.mcap", progress=False)
        assert r.ok, r.stop_reason
        res[kind] = analyze.summarize(r.path)
    # the swim trial and the evaluator agree on speed (same physics, through mocap + FK)
    g = load_gait("sub-carangiform").gait
    ref = evaluate_one(Gait.make(g.psi_rad, 1.0, 0.3, 0.0, "big"), load_params("default"))
    assert np.sign(res["swim"]["speed_cm_s"]) == np.sign(ref["speed_cm_s"])
    assert abs(res["swim"]["yaw_rate_deg_s"]) < 3.0
    assert abs(res["turn"]["yaw_rate_deg_s"]) > 3 * abs(res["swim"]["yaw_rate_deg_s"])  # offsets D turn it
    assert res["backward"]["speed_cm_s"] < 0  # tail first
    bw = read_log(tmp_path / "backward.mcap")
    assert bw.metadata["trial"]["gait"]["head"] == "small" and bw.metadata["trial"]["params"]["head"] == "small"
    c = bw.arrays("/cpg/state")
    assert (c["psi_rad"] < 0).all()
    tu = read_log(tmp_path / "turn.mcap").arrays("/cpg/state")
    assert np.allclose(tu["offset_target_rad"][0], [0, 0.3, 0.3, 0.3])


def test_gait_switch_is_logged_and_followed(tmp_path):
    out = tmp_path / "s.mcap"
    r = run_trial(
        TrialSpec(kind="thrust", gait="anguilliform", seconds=4.0, switch_to="sub-carangiform", switch_at_s=2.0),
        out,
        progress=False,
    )
    log = read_log(out)
    ev = [e for e in log.events() if "gait switch" in e[2]]
    assert len(ev) == 1 and ev[0][0] - analyze.start_s(log) == pytest.approx(2.0)
    c = log.arrays("/cpg/state")
    t = c["time_s"] - analyze.start_s(log)
    assert np.allclose(c["psi_rad"][t < 1.99], load_gait("anguilliform").gait.psi_rad) and np.allclose(
        c["psi_rad"][t > 2.01], load_gait("sub-carangiform").gait.psi_rad
    )
    assert set(c["gait"]) == {"anguilliform", "sub-carangiform"} and r.ok


def test_ctrl_c_stops_cleanly(tmp_path):
    out = tmp_path / "int.mcap"
    env = dict(os.environ, MUJOCO_GL="egl")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "bcfrepl.cli",
            "rig",
            "run",
            "swim",
            "--seconds",
            "30",
            "--realtime",
            "--quiet",
            "--out",
            str(out),
        ],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        # a shell's background job (CI runners, nohup) starts with SIGINT ignored, and a Python
        # started that way never raises KeyboardInterrupt: give the child the default, as a terminal would
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 60
    while time.time() < deadline and (not out.exists() or out.stat().st_size < 20000):
        time.sleep(0.2)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    log = read_log(out)
    assert log.complete  # finished file: summary and footer written
    assert log.metadata["end"]["stop_reason"] == "interrupted"
    assert any("trial stop: interrupted" in e[2] and e[1] == "WARNING" for e in log.events())
    j = log.arrays("/servo/joints")
    assert np.abs(j["command_rad"][-1]).max() == 0.0  # safe pose
    assert 0.5 < log.metadata["end"]["duration_s"] < 29


def test_named_gaits_shipped_with_provenance():
    for name in NAMES:
        ng = load_gait(name)
        pv = ng.provenance
        assert {"params", "params_digest", "criterion", "grid_psi_rad", "date", "commit", "reached_force_N"} <= set(pv)
        assert ng.gait.freq_hz == 1.0 and ng.gait.amp_rad == (0.3,) * 4
        if name in TARGETS_N:
            assert ng.gait.psi_rad[0] >= 0 and ng.gait.head == "big"
        else:
            assert ng.gait.psi_rad[0] < 0 and ng.gait.head == "small"
    # the three forward gaits order as the paper's: larger force, smaller lag
    psi = [load_gait(n).gait.psi_rad[0] for n in TARGETS_N]
    assert psi[0] >= psi[1] >= psi[2]


def test_regenerate_writes_what_the_evaluator_finds(tmp_path):
    out = regenerate(load_params("default"), grid_step_rad=0.25, out_dir=tmp_path, progress=False)
    doc = json.loads((tmp_path / "anguilliform.json").read_text())
    assert doc["provenance"]["grid_psi_rad"][2] == 0.25 and doc["psi_rad"][0] == out["anguilliform"].gait.psi_rad[0]
    assert (
        abs(doc["provenance"]["reached_force_N"] - 1.8)
        <= min(
            abs(doc["provenance"]["grid_force_range_N"][0] - 1.8), abs(doc["provenance"]["grid_force_range_N"][1] - 1.8)
        )
        + 1e-9
    )
    assert load_gait(str(tmp_path / "backward.json")).gait.head == "small"


def test_gait_file_and_bad_inputs(tmp_path, capsys):
    f = tmp_path / "g.json"
    f.write_text(json.dumps({"psi_rad": [0.5, 0.5, 0.5], "provenance": {"policy": "test"}}))
    assert (
        main(
            ["rig", "run", "thrust", "--gait", str(f), "--seconds", "1.5", "--quiet", "--out", str(tmp_path / "f.mcap")]
        )
        == 0
    )
    assert read_log(tmp_path / "f.mcap").metadata["trial"]["gait"]["provenance"] == {"policy": "test"}
    for argv, what in (
        (["swim", "--gait", "nope"], "--gait"),
        (["swim", "--freq", "0"], "--freq"),
        (["swim", "--control-hz", "2"], "--control-hz"),
        (["swim", "--backend", "cloud"], "--backend"),
        (["swim", "--switch-to", "carangiform"], "--switch-at"),
        (["swim", "--out", str(tmp_path / "no" / "x.mcap")], "--out"),
    ):
        capsys.readouterr()
        assert main(["rig", "run", *argv, "--quiet"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0], (argv, err)
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["rig", "run", "swim", "--gait", str(bad), "--quiet"]) == 2


def test_hardware_backend_bad_config_is_one_line(capsys, tmp_path):
    from bcfrepl.errors import UsageError

    with pytest.raises(UsageError, match="no such file"):
        make_rig("hardware", "swim", load_params("default"), 0, str(tmp_path / "missing.toml"))
    assert (
        main(["rig", "run", "swim", "--backend", "hardware", "--config", str(tmp_path / "missing.toml"), "--quiet"])
        == 2
    )
    err = capsys.readouterr().err
    assert "missing.toml: no such file" in err and len(err.strip().splitlines()) == 1
    assert issubclass(HardwareNotImplemented, NotImplementedError)  # still raised if hardware/ does not import


def test_fault_stops_the_trial_and_is_logged(tmp_path, monkeypatch):
    from bcfrepl.rig import sim_twin
    from bcfrepl.rig.devices import DeviceFault

    orig = sim_twin.SimTwin.advance_to

    def flaky(self, t):
        if t > 1.0:
            raise DeviceFault("servo 3 overload (injected)")
        orig(self, t)

    monkeypatch.setattr(sim_twin.SimTwin, "advance_to", flaky)
    r = run_trial(TrialSpec(kind="swim", seconds=3.0), tmp_path / "f.mcap", progress=False)
    assert r.stop_reason.startswith("fault") and "overload" in r.stop_reason
    log = read_log(tmp_path / "f.mcap")
    assert log.complete and any(e[1] == "ERROR" and "overload" in e[2] for e in log.events())


def test_rig_analyze_cli(capsys):
    from bcfrepl import paths

    sample = sorted((paths.DATA / "logs").glob("swim_*.mcap"))[0]
    assert main(["rig", "analyze", str(sample), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["kind"] == "swim" and np.isfinite(s["speed_cm_s"]) and np.isfinite(s["cot_J_per_m"])


def test_rig_analyze_uses_the_logged_set_and_refuses_another(tmp_path, capsys):
    """The analysis runs on the set the log records; --params naming another robot is one line with
    both digests (exit 2), the same robot under another name is accepted; a log recording no set
    needs --params."""
    import types

    from bcfrepl import paths
    from bcfrepl.params import save_params
    from bcfrepl.rig.analyze import log_params

    sample = sorted((paths.DATA / "logs").glob("swim_*.mcap"))[0]
    assert main(["rig", "analyze", str(sample), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    logged = log_params(read_log(sample))
    same = save_params(logged.replace(name="same-robot"), tmp_path / "same.json")
    assert main(["rig", "analyze", str(sample), "--json", "--params", str(same)]) == 0
    assert json.loads(capsys.readouterr().out) == plain
    other = logged.replace(name="other", fin_span_m=1.2 * logged.fin_span_m)
    assert main(["rig", "analyze", str(sample), "--params", str(save_params(other, tmp_path / "o.json"))]) == 2
    err = capsys.readouterr().err.strip()
    digest = read_log(sample).metadata["trial"]["params_digest"]
    assert len(err.splitlines()) == 1 and digest in err and other.digest() in err, err
    bare = types.SimpleNamespace(metadata={"trial": {}}, path=sample)
    with pytest.raises(ValueError, match="records no parameter set"):
        log_params(bare)
    assert log_params(bare, other) is other


# --- bcfrepl rig fit ----------------------------------------------------------------------
def test_rig_fit_cli_and_its_bad_input(tmp_path, capsys):
    log = tmp_path / "x.mcap"
    assert main(["rig", "fit", str(log)]) == 2
    run_trial(TrialSpec(kind="thrust", seconds=3.0), log, progress=False)
    out, rep = tmp_path / "fitted.json", tmp_path / "report.json"
    args = ["rig", "fit", str(log), "--only", "fin_fluidcoef[0]", "--screen", "2", "--max-iter", "1"]
    args += ["--held-out", "none"]
    assert main([*args, "--out", str(out), "--report", str(rep)]) == 0
    text = capsys.readouterr().out
    assert "fin_fluidcoef[0]" in text and f"preset written: {out}" in text
    doc = json.loads(rep.read_text())
    assert doc["preset"] == str(out) and [p["key"] for p in doc["parameters"] if p["fitted"]] == ["fin_fluidcoef[0]"]
    from bcfrepl.params import load_params

    assert load_params(out).name == "fitted"
    for args, why in (
        (["--family", "nope"], "--family"),
        (["--held-out", "every:1"], "--held-out"),
        (["--only", "bogus"], "--only"),
        (["--out", "bad name!"], "--out"),
        (["--starts", "0"], "--starts"),
        (["--max-iter", "0"], "--max-iter"),
        (["--screen", "-1"], "--screen"),
        (["--hops", "-1"], "--hops"),
    ):
        capsys.readouterr()
        assert main(["rig", "fit", str(log), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert why in err and len(err.splitlines()) == 1, err


def test_rig_fit_recovers_a_coefficient_from_twin_logs_and_writes_a_preset(tmp_path):
    """Twin logs of a robot whose fin drag differs from the default: the fit moves toward it from
    the default's value, holds out the free-swimming log and predicts it, flags what the mount
    cannot see, and writes a preset that --params NAME loads. The fit never imports hardware/."""
    from bcfrepl import paths
    from bcfrepl.params import FITTED_DIR, load_params, save_params
    from bcfrepl.rig import fit as F

    true = 1.6
    truth = load_params("default")
    from bcfrepl.selection.fluid_fit import set_value

    truth = set_value(truth, "fin_fluidcoef[0]", true).replace(name="truth")
    pfile = save_params(truth, tmp_path / "truth.json")
    logs = []
    for g in ("anguilliform", "carangiform"):
        p = tmp_path / f"thrust_{g}.mcap"
        run_trial(TrialSpec(kind="thrust", gait=g, seconds=4.0, params=load_params(pfile)), p, progress=False)
        logs.append(p)
    p = tmp_path / "swim.mcap"
    run_trial(TrialSpec(kind="swim", seconds=5.0, params=load_params(pfile)), p, progress=False)
    logs.append(p)
    rep = F.fit(logs, F.FitConfig(only=("fin_fluidcoef[0]", "head_yaw_inertia_rel"), screen=4, starts=1, max_iter=3))
    row = {r["key"]: r for r in rep["parameters"]}
    start = row["fin_fluidcoef[0]"]["start"]
    assert abs(row["fin_fluidcoef[0]"]["stage1_value"] - true) < 0.5 * abs(start - true)
    assert row["head_yaw_inertia_rel"]["identifiable"] is False  # the head sits on the mount
    assert row["head_yaw_inertia_rel"]["value"] == row["head_yaw_inertia_rel"]["start"]
    assert not row["big_head_mass_kg"]["fitted"]
    held = [r for r in rep["logs"] if r["held_out"]]
    assert [r["file"] for r in held] == ["swim.mcap"] and abs(held[0]["speed_rel_error"]) < 0.5
    name = f"test-fit-{os.getpid()}"
    out = F.write_preset(rep, name)
    try:
        assert out == FITTED_DIR / f"{name}.json"
        r = subprocess.run(
            [sys.executable, "-m", "bcfrepl.cli", "params", "--params", name, "--json"],
            capture_output=True,
            text=True,
            cwd=paths.ROOT,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        doc = json.loads(out.read_text())
        assert doc["provenance"]["by"] == "bcfrepl.rig.fit" and doc["provenance"]["held_out_logs"] == ["swim.mcap"]
        assert load_params(name).fin_fluidcoef[0] == pytest.approx(row["fin_fluidcoef[0]"]["value"])
    finally:
        out.unlink()
    code = "import sys, bcfrepl.rig.fit; sys.exit([m for m in sys.modules if m.startswith('hardware')] or 0)"
    assert subprocess.run([sys.executable, "-c", code], cwd=paths.ROOT, timeout=60).returncode == 0

"""The gait evaluator and `bcfrepl gait`: batch = single run to the last digit; CLI contract."""

import json
import subprocess
import sys

import pytest

from bcfrepl.gaits import EvalConfig, Gait, evaluate, evaluate_one
from bcfrepl.params import load_params

KEYS = {
    "mean_force_N",
    "mean_thrust_N",
    "speed_cm_s",
    "yaw_rate_deg_s",
    "body_wavelength_cm",
    "track_wavelength_cm",
    "power_W",
    "cot_J_per_m",
}


def test_batch_equals_single_runs_bit_for_bit():
    gaits = [Gait.make(p) for p in (0.2, 0.9, 1.4)] + [Gait.make(0.8, freq_hz=1.3), Gait.make(0.5, head="small")]
    batch = evaluate(gaits, load_params("uncalibrated"), EvalConfig(swim_cycles=6, nthread=2))
    for g, b in zip(gaits, batch):
        s = evaluate_one(g, load_params("uncalibrated"), EvalConfig(swim_cycles=6, nthread=1))
        assert json.dumps(s) == json.dumps(b)


def test_gait_trends_uncalibrated():
    """Higher lag, lower mount force (FACTS: 3.24 -> 1.09 -> 0.29 N in another model)."""
    r = evaluate([Gait.make(p) for p in (0.0, 1.0, 1.67)], load_params("uncalibrated"), EvalConfig(swim_cycles=4))
    f = [x["mean_force_N"] for x in r]
    assert f[0] > f[1] > f[2]
    assert 2.5 < f[0] < 4.0 and 0.6 < f[1] < 1.6


def test_turning_offsets_turn():
    r = evaluate_one(Gait.make(0.8, offsets=[0, 0.3, 0.3, 0.3]), load_params("uncalibrated"))
    assert abs(r["yaw_rate_deg_s"]) > 2.0


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "bcfrepl.cli", *args], capture_output=True, text=True, timeout=300)


def test_cli_gait_json():
    p = _cli("gait", "--psi", "1.0", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert KEYS <= set(out)
    assert out["speed_cm_s"] > 0
    p3 = _cli(
        "gait", "--psi", "0.9,1.0,1.1", "--freq", "1.3", "--head", "small", "--offsets", "0,0.1,0.1,0.1", "--json"
    )
    assert p3.returncode == 0 and json.loads(p3.stdout)["psi_rad"] == [0.9, 1.0, 1.1]


@pytest.mark.parametrize(
    "args,word",
    [
        (["--psi", "abc"], "--psi"),
        (["--psi", "1,2"], "--psi"),
        (["--psi", "1", "--freq", "0"], "--freq"),
        (["--psi", "1", "--freq", "-1"], "--freq"),
        (["--psi", "1", "--amp", "1.5"], "--amp"),
        (["--psi", "1", "--head", "huge"], "--head"),
        (["--psi", "1", "--params", "/no/such.json"], "--params"),
        (["--psi", "nan"], "--psi"),
        (["--psi", "1", "--offsets", "1,1"], "--offsets"),
    ],
)
def test_cli_bad_input_one_line_before_simulating(args, word, monkeypatch, capsys):
    """Exit 2 with one line naming the argument, and no model built, no physics step taken."""
    from bcfrepl import cli, gaits, sim

    def no_simulation(*a, **k):
        raise AssertionError("the command simulated before checking its arguments")

    monkeypatch.setattr(sim.BatchSim, "__init__", no_simulation)
    monkeypatch.setattr(gaits, "evaluate_one", no_simulation)
    assert cli.main(["gait", *args]) == 2
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and word in lines[0], err
    assert out == ""


def test_cli_bad_input_in_a_process_is_one_line_without_traceback():
    p = _cli("gait", "--psi", "1", "--head", "huge")
    assert p.returncode == 2 and p.stdout == "" and "Traceback" not in p.stderr
    assert [ln for ln in p.stderr.splitlines() if ln.strip()] == [
        "bcfrepl gait: error: --head: must be 'big' or 'small', got 'huge'"
    ]


@pytest.mark.slow  # seven CLI runs with simulation (gait under three fluid models, the rig's twin)
def test_fluid_and_set_reach_every_simulating_command(tmp_path):
    """--fluid ebt and --set change the physics of `gait` and of the rig's twin, and the trial
    log records the resolved parameters."""
    runs = {
        fm: json.loads(_cli("gait", "--psi", "0.9", "--fluid", fm, "--json").stdout)
        for fm in ("quasisteady", "ebt", "inertia")
    }
    assert len({r["mean_force_N"] for r in runs.values()}) == 3  # three different fluid models
    base = json.loads(_cli("gait", "--psi", "0.9", "--json").stdout)
    heavy = json.loads(_cli("gait", "--psi", "0.9", "--set", "big_head_mass_kg=0.3", "--json").stdout)
    assert heavy["speed_cm_s"] != base["speed_cm_s"]
    from bcfrepl.logs import read_log

    for fm in ("quasisteady", "inertia"):
        out = tmp_path / f"t_{fm}.mcap"
        p = _cli(
            "rig",
            "run",
            "thrust",
            "--gait",
            "anguilliform",
            "--seconds",
            "2",
            "--fluid",
            fm,
            "--quiet",
            "--out",
            str(out),
        )
        assert p.returncode == 0, p.stderr
        assert f'"fluid_model": "{fm}"' in json.dumps(read_log(out).metadata)
    bad = _cli("rig", "run", "thrust", "--gait", "anguilliform", "--seconds", "1", "--set", "nope=1", "--out", str(out))
    assert bad.returncode == 2 and "--set" in bad.stderr

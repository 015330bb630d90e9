"""hardware/README.md and the shipped configurations: commands that parse, examples that load,
the measured block within the bounds the tests assert, the daemon importing nothing of bcfrepl."""

import re
import shlex
import subprocess
import sys

import pytest

from bcfrepl import blocks, paths
from bcfrepl.cli import build_parser

README = (paths.ROOT / "hardware" / "README.md").read_text()


def test_the_file_table_names_every_file_of_hardware_and_only_those():
    """The README's table of files (| `a.py`, `b.py` | what it is |) against the directory."""
    table = re.findall(r"^\| (`[^|]+`) \| [^|]+ \|$", README, re.M)
    named = {n for cell in table for n in re.findall(r"`([^`]+)`", cell)}
    assert table and named
    here = paths.ROOT / "hardware"
    present = {
        f.relative_to(here).as_posix()
        for f in here.rglob("*")
        if f.is_file() and "__pycache__" not in f.parts and f.name not in ("__init__.py", "README.md")
    }
    assert present - named == set(), f"files of hardware/ the README's table does not name: {sorted(present - named)}"
    assert named - present == set(), f"the README's table names files that do not exist: {sorted(named - present)}"


def test_every_bcfrepl_command_in_the_readme_parses():
    cmds = [c for c in re.findall(r"`(bcfrepl rig [^`]+)`", README) if "|" not in c and "..." not in c]
    assert len(cmds) >= 8
    ap = build_parser()
    for c in cmds:
        argv = shlex.split(c)[1:]
        try:
            ap.parse_args(argv)
        except SystemExit as e:
            pytest.fail(f"README command does not parse: {c} ({e})")


def _block():
    b = blocks.read(README, "measured")
    assert b is not None, "the measured block is missing"
    return b


def _measured_values(b: str) -> dict:
    """The numbers the measured block shows, read back from its text."""
    sent, dropped = map(int, re.search(r"\| (\d+) / (\d+) \(\d+, \d+\); yes \|", b).groups())
    return {
        "trip_ms": float(re.search(r"silence before the watchdog trips .*?\| ([\d.]+) ms", b).group(1)),
        "reach_ms": float(re.search(r"trip to all emulated servos .*?\| ([\d.]+) ms", b).group(1)),
        "hb_ms": float(re.search(r"silence before the heartbeat watchdog trips .*?\| ([\d.]+) ms", b).group(1)),
        "ramp_ms": float(re.search(r"heartbeat trip to all emulated servos .*?\| ([\d.]+) ms", b).group(1)),
        "hogs": int(re.search(r"with (\d+) CPU hogs .*?\| completed, no watchdog trip", b).group(1)),
        "sent": sent,
        "dropped": dropped,
        "corr": float(re.search(r"correlation, lag \| ([\d.]+),", b).group(1)),
    }


def test_measured_block_is_generated_and_within_the_bounds():
    b = _block()
    v = _measured_values(b)
    assert 200.0 < v["trip_ms"] <= 230.0 and v["reach_ms"] < 200.0
    assert 500.0 < v["hb_ms"] <= 530.0 and v["ramp_ms"] < 700.0
    assert v["hogs"] >= 1 and v["sent"] >= 100 and v["dropped"] == v["sent"] and v["corr"] > 0.97
    assert "regenerate with `pytest tests/test_hardware_*.py && python -m hardware.laptop.measurements`" in b


def test_the_measured_block_shows_what_was_recorded():
    """hardware.laptop.measurements.block renders a record; the numbers read back are the ones recorded
    (so the README check above reads what the tests measured, not a stale or mislabelled row)."""
    from hardware.laptop.measurements import block

    al = {"robot": {"residual_s": 1.2e-4}, "load_cell": {"residual_p95_s": 3e-3}, "mocap": {"residual_p95_s": 4e-3}}
    doc = {
        "watchdog": {"silence_to_trip_ms": 211.3, "trip_to_safe_pose_ms": 55.5, "last_command_to_safe_pose_ms": 266.8},
        "heartbeat_watchdog": {"silence_to_trip_ms": 512.6, "trip_to_safe_pose_ms": 480.1},
        "loaded_trial": {"cpu_hogs": 3, "max_tick_late_ms": 20.0, "robot_tick_gap_max_ms": 30.0},
        "fuzz": {"sent": 321, "dropped": 321, "malformed": 300, "oversized": 21, "serving": True},
        "thrust_trial": {
            "servo_rate_hz": 100.0,
            "force_rate_hz": 1000.0,
            "mocap_rate_hz": 120.0,
            "command_feedback_correlation": 0.987,
            "feedback_lag_ticks": 2,
            "clock_alignment": al,
        },
    }
    v = _measured_values(block({k: {**x, "date": "2026-01-02T03:04:05"} for k, x in doc.items()}))
    assert v == {
        "trip_ms": 211.3,
        "reach_ms": 55.5,
        "hb_ms": 512.6,
        "ramp_ms": 480.1,
        "hogs": 3,
        "sent": 321,
        "dropped": 321,
        "corr": 0.987,
    }


def test_example_configurations_load(tmp_path):
    from hardware.robot.config import Section, read_toml
    from hardware.robot.keys import generate_keys
    from hardware.robot.robotd import load_daemon_config

    generate_keys(tmp_path / "keys", quiet=True)
    text = (paths.ROOT / "hardware" / "robot" / "robotd.example.toml").read_text()
    (tmp_path / "robotd.toml").write_text(text.replace('"keys/', f'"{tmp_path}/keys/'))
    cfg = load_daemon_config(tmp_path / "robotd.toml")
    assert cfg.bind == "tcp://192.168.50.2:5555" and cfg.loop_hz == 100 and cfg.watchdog_s == 0.2
    assert Section(cfg.doc, "servos").str("kind") == "dynamixel"
    rig = read_toml(paths.ROOT / "hardware" / "laptop" / "rig.example.toml")
    assert Section(rig, "link").num("link_timeout_s") == 0.3
    assert Section(rig, "mocap").str("up_axis", choices=("y", "z")) == "y"
    emu = read_toml(paths.ROOT / "hardware" / "laptop" / "EMULATED.toml")
    assert Section(emu, "emulate").bool("site") is True
    unit = (paths.ROOT / "hardware" / "robot" / "bcfrepl-robotd.service").read_text()
    assert "ExecStart=/opt/bcfrepl/.venv/bin/bcfrepl-robotd --config /etc/bcfrepl/robotd.toml" in unit


def test_the_daemon_imports_only_the_suites_cpg():
    code = (
        "import sys, hardware.robot.robotd as r, hardware.robot.rig_calibration; "
        "r.RobotCPG(4, 0.01, r.DaemonConfig()).step(); "
        "bad = [m for m in sys.modules if m.startswith(('mujoco', 'torch', 'scipy')) or "
        "(m.startswith('bcfrepl') and m not in ('bcfrepl', 'bcfrepl.cpg', 'bcfrepl.native'))]; "
        "sys.exit(f'imported {bad}' if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=paths.ROOT, timeout=60)
    assert r.returncode == 0, r.stderr + r.stdout
    r = subprocess.run(
        [sys.executable, "-m", "hardware.robot.robotd", "--config", "/nonexistent.toml"],
        capture_output=True,
        text=True,
        cwd=paths.ROOT,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.strip() == "bcfrepl-robotd: /nonexistent.toml: no such file"


def _fit_values(b: str) -> tuple:
    """(rows (parameter, identifiable, error %), held-out speed errors %, stated max errors %) of the
    fit-check block, read back from its text."""
    rows = [
        (k, y == "yes", float(e)) for k, y, e in re.findall(r"\| `([^`]+)` \| (yes|no[^|]*) \| ([+-][\d.]+)% \|", b)
    ]
    speeds = [float(e) for e in re.findall(r"\| `[^`]+\.mcap` \|[^|]*\| [^|(]*\(([+-][\d.]+)%\) \|", b)]
    stated = re.search(r"recovered within ([\d.]+)%.*?predicted within ([\d.]+)%", b, re.S)
    if stated:
        return rows, speeds, tuple(map(float, stated.groups()))
    none = re.search(r"No parameter identifiable.*?predicted within ([\d.]+)%", b, re.S)
    return rows, speeds, (None, float(none.group(1))) if none else None


def test_fit_check_block_is_generated_and_consistent():
    b = blocks.read(README, "fit-check")
    assert b is not None, "the fit-check block is missing"
    assert not b.startswith("(not measured yet"), "fit-check block not filled (run notebook hw_05_fit_twin, quick)"
    rows, speeds, (mi, ms) = _fit_values(b)
    assert {k for k, _, _ in rows} >= {"fin_span_m", "fin_fluidcoef[0]", "big_head_mass_kg"}
    ident = [abs(e) for _, y, e in rows if y]
    assert speeds and ms == pytest.approx(max(map(abs, speeds)), abs=0.051)
    # the largest error stated is the identifiable rows' largest; none identifiable is said so
    assert (mi is None) == (not ident) and (mi is None or mi == pytest.approx(max(ident), abs=0.051))


def test_the_fit_check_block_shows_what_the_fit_recorded():
    from hardware.laptop.measurements import fit_block

    f = {
        "identifiable": ["fin_span_m"],
        "rel_error": {"fin_span_m": 0.084, "big_head_mass_kg": -0.38},
        "speed_rel_error": {"swim_a.mcap": 0.063, "thrust_b.mcap": float("nan")},
        "speed_cm_s": {"swim_a.mcap": (17.0, 18.1, (17.9, 18.3))},
        "max_rel_error_identifiable": 0.084,
        "max_speed_rel_error": 0.063,
        "profile": "quick",
        "trials": [1, 2, 3],
        "evaluations": 42,
        "date": "2026-01-02T03:04:05",
    }
    b = fit_block({"fit_check": f})
    rows, speeds, stated = _fit_values(b)
    assert rows == [("fin_span_m", True, 8.4), ("big_head_mass_kg", False, -38.0)]
    assert speeds == [6.3] and stated == (8.4, 6.3)  # the held-out thrust log (no speed) shows no row
    assert fit_block({}).startswith("(not measured yet")
    none = fit_block({"fit_check": {**f, "identifiable": [], "max_rel_error_identifiable": None}})
    assert _fit_values(none)[2] == (None, 6.3) and "No parameter identifiable" in none

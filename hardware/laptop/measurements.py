"""The rig's measurements and the two generated blocks of hardware/README.md they fill.

``measured``: the rig's timing and safety numbers (paper Sec. 4.1 - 4.2) from what the tests
measured (no number typed by hand); ``fit-check``: notebook hw_05_fit_twin's fit against the
emulated robot's hidden parameters. The tests and the notebook call :func:`record` (watchdog
latency, trial rates, fuzz counts, clock-alignment residuals, the fit's errors) into
``build/hardware_measurements.json``; ``python -m hardware.laptop.measurements`` renders that file into
the README's blocks through :mod:`bcfrepl.blocks`, and ``tests/test_hardware_readme.py`` checks
the numbers against the bounds the tests assert.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from bcfrepl import blocks

ROOT = Path(__file__).resolve().parents[2]
MEASUREMENTS = ROOT / "build" / "hardware_measurements.json"
README = Path(__file__).resolve().parents[1] / "README.md"


def record(name: str, values: dict) -> None:
    MEASUREMENTS.parent.mkdir(parents=True, exist_ok=True)
    doc = json.loads(MEASUREMENTS.read_text()) if MEASUREMENTS.exists() else {}
    doc[name] = {**values, "date": time.strftime("%Y-%m-%dT%H:%M:%S")}
    MEASUREMENTS.write_text(json.dumps(doc, indent=1))


def block(doc: dict) -> str:
    rows = ["| measured by | quantity | value |", "|---|---|---|"]
    w = doc.get("watchdog")
    if w:
        t = (
            "`test_hardware_trials.py::test_link_loss_watchdog_latency[laptop]` "
            "(joint targets streamed, laptop killed with SIGKILL)"
        )
        rows += [
            f"| {t} | silence before the watchdog trips (bound: 200 - 230 ms) | {w['silence_to_trip_ms']:.1f} ms |",
            f"| {t} | trip to all emulated servos within 0.02 rad of straight (bound: < 200 ms) | "
            f"{w['trip_to_safe_pose_ms']:.1f} ms |",
            f"| {t} | last command to the safe pose | {w['last_command_to_safe_pose_ms']:.1f} ms |",
        ]
    h = doc.get("heartbeat_watchdog")
    if h:
        t = "`test_hardware_trials.py::test_link_loss_watchdog_latency[robot]` (gait on the robot, laptop killed)"
        rows += [
            f"| {t} | silence before the heartbeat watchdog trips (bound: 500 - 530 ms) | "
            f"{h['silence_to_trip_ms']:.1f} ms |",
            f"| {t} | heartbeat trip to all emulated servos within 0.02 rad of straight (gait ramp 500 ms; "
            f"bound: < 700 ms) | {h['trip_to_safe_pose_ms']:.1f} ms |",
        ]
    k = doc.get("killed_laptop")
    if k:
        t = "`test_hardware_trials.py::test_a_killed_laptop_leaves_the_robot_to_its_heartbeat_watchdog`"
        rows.append(
            f"| {t} | laptop killed mid-trial beside {k['cpu_hogs']} CPU hogs, the site hosted apart: kill to the "
            f"heartbeat trip / silence at the trip / the ramp out, from the daemon's log | "
            f"{k['kill_to_trip_ms']:.0f} / {k['silence_ms']:.0f} / {k['ramp_out_ms']:.0f} ms |"
        )
    ld = doc.get("loaded_trial")
    if ld:
        t = "`test_hardware_trials.py::test_a_trial_with_both_cores_busy_completes`"
        rows += [
            f"| {t} | a 4 s thrust trial with {ld['cpu_hogs']} CPU hogs beside it | completed, no watchdog trip |",
            f"| {t} | under that load: the laptop loop's worst lateness / the emulated robot's longest tick gap | "
            f"{ld['max_tick_late_ms']:.0f} / {ld['robot_tick_gap_max_ms']:.0f} ms |",
        ]
    pw = doc.get("physical_world")
    if pw:
        rows.append(
            "| `test_hardware_trials.py::test_the_physical_world_keeps_up_and_its_parameters_stay_hidden` | "
            "the emulated world's MuJoCo simulation: wall time per simulated second, median / p95 (one core) | "
            f"{pw['wall_per_sim_s_median']:.3f} / {pw['wall_per_sim_s_p95']:.3f} s |"
        )
    f = doc.get("fuzz")
    if f:
        rows.append(
            f"| `test_hardware_daemon.py::test_fuzz_leaves_the_daemon_serving` | fuzz messages sent / dropped "
            f"(malformed, oversized); daemon still answering | {f['sent']} / {f['dropped']} "
            f"({f['malformed']}, {f['oversized']}); {'yes' if f['serving'] else 'NO'} |"
        )
    tr = doc.get("thrust_trial")
    if tr:
        t = "`test_hardware_trials.py::test_thrust_trial_through_the_daemon`"
        al = tr["clock_alignment"]
        rows += [
            f"| {t} | servo feedback / load cell / mocap rate | {tr['servo_rate_hz']:.1f} / "
            f"{tr['force_rate_hz']:.0f} / {tr['mocap_rate_hz']:.1f} Hz |",
            f"| {t} | command vs servo feedback: correlation, lag | {tr['command_feedback_correlation']:.3f}, "
            f"{tr['feedback_lag_ticks']} ticks |",
            f"| {t} | clock alignment residual: robot (half min round trip) / load cell p95 / mocap p95 | "
            f"{al['robot']['residual_s'] * 1e3:.3f} / {al['load_cell']['residual_p95_s'] * 1e3:.1f} / "
            f"{al['mocap']['residual_p95_s'] * 1e3:.1f} ms |",
        ]
    dates = sorted(v["date"] for v in doc.values() if isinstance(v, dict) and "date" in v)
    note = (
        f"Measured on the emulators of `hardware/laptop/emulators.py` ({dates[-1][:10] if dates else 'never'}); "
        "regenerate with `pytest tests/test_hardware_*.py && python -m hardware.laptop.measurements`."
    )
    return "\n".join(rows + ["", note])


def fit_block(doc: dict) -> str:
    """The fit's check on the emulated rig (notebook hw_05_fit_twin): each parameter against the
    emulator's hidden value, and the held-out swimming speeds."""
    f = doc.get("fit_check")
    if not f:
        return (
            "(not measured yet: run notebook hw_05_fit_twin with the quick profile, "
            "then python -m hardware.laptop.measurements)"
        )
    ident = set(f["identifiable"])
    cov, ci = f.get("covered", {}), f.get("ci95", {})
    rows = [
        "| parameter | identifiable from the thrust logs | fitted vs hidden (relative error) "
        "| 95 % interval | covers the hidden value |",
        "|---|---|---|---|---|",
    ]
    for k, e in f["rel_error"].items():
        iv = f"{ci[k][0]:.4g} - {ci[k][1]:.4g}" if k in ci else "-"
        c = ("yes" if cov[k] else "no") if k in cov else "-"
        rows.append(f"| `{k}` | {'yes' if k in ident else 'no (not pinned down)'} | {e:+.1%} | {iv} | {c} |")
    rows += [
        "",
        "| held-out free-swimming log | measured speed | predicted (relative error) |",
        "|---|---|---|",
    ]
    sp = f.get("speed_cm_s", {})
    for k, e in f["speed_rel_error"].items():
        if e == e:  # held-out thrust logs carry no speed (NaN)
            m, p = sp.get(k, (None, None, None))[:2]
            rows.append(
                f"| `{k}` | {m:.1f} cm/s | {p:.1f} cm/s ({e:+.1%}) |"
                if m is not None
                else f"| `{k}` | - | ({e:+.1%}) |"
            )
    mi, ms = f.get("max_rel_error_identifiable"), f.get("max_speed_rel_error")
    if f.get("verdict"):
        rows += ["", f"Held out against the unfitted default set: {f['verdict']}."]
    run = (
        f"Profile {f['profile']}, {len(f.get('trials', []))} trials, {f['evaluations']} model evaluations, "
        f"{f['date'][:10]}."
    )
    ident_text = (
        f"Identifiable parameters recovered within {mi:.1%} (the largest error)"
        if mi is not None
        else "No parameter identifiable from these trials (every 95 % interval too wide to pin its parameter down)"
    )
    speed_text = f"; held-out swimming speeds predicted within {ms:.1%}" if ms is not None else ""
    rows += ["", f"{ident_text}{speed_text}. {run}"]
    return "\n".join(rows)


def update(readme: Path = README, measurements: Path = MEASUREMENTS) -> bool:
    """Fill the README's ``measured`` and ``fit-check`` blocks from ``measurements``; True when it changed."""
    doc = json.loads(measurements.read_text())
    return blocks.fill_file(readme, {"measured": block(doc), "fit-check": fit_block(doc)})


if __name__ == "__main__":
    if not MEASUREMENTS.exists():
        sys.exit(
            f"{MEASUREMENTS} is missing: run pytest tests/test_hardware_trials.py tests/test_hardware_daemon.py first"
        )
    print("updated" if update() else "unchanged", README)

"""Footage the way labs record it: larvae in small noisy frames, high-speed rates, bouts, C-starts.

The larva generator (``bcfrepl.video.footage.larva``) is independent of the analysis; its
held-out scene set (``LARVA_TEST_SEED``; the analysis was developed on ``LARVA_TUNE_SEED``) is
held to the stated targets (``TARGETS``). Two scenes (a larva's bout at 500 fps and an adult's
C-start at 1057 fps stored at 30 fps) run on every test run; the whole set under ``-m slow``.
A fixed list names the held-out misses: a new miss fails, a known one now met is reported.
"""

from __future__ import annotations

import ast
import csv
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from bcfrepl.cli import main
from bcfrepl.params import load_params
from bcfrepl.video import larva_accuracy
from bcfrepl.video.footage import larva
from bcfrepl.video.footage.larva import LARVA_TEST_SEED, LARVA_TUNE_SEED, Bend, Bout, LarvaScene, LarvaSet, render

#: the held-out set's known misses (clip, event, quantity): none; a new miss fails the test, a
#: listed one that is met is reported
EXPECTED_MISSES: set = set()
FAST = ("larva_bout_500fps", "adult_cstart_1057fps")


def test_generator_shares_no_code_with_the_analysis():
    tree = ast.parse(Path(larva.__file__).read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "the generator must not import from the package"
            mods.add(node.module.split(".")[0])
    assert mods <= {"__future__", "json", "math", "dataclasses", "pathlib", "numpy", "cv2"}, mods
    assert LARVA_TEST_SEED != LARVA_TUNE_SEED


def test_truth_follows_from_the_equations():
    """Straight at rest, the heading turned by the bend, the bout's frequency and span as given."""
    b = Bout(t0_s=0.05, beats=4.0, freq_hz=25.0)
    c = Bend(t0_s=0.3, duration_s=0.02, heading_change_deg=-50.0)
    sc = LarvaScene(events=(b, c), duration_s=0.4)
    t = larva.truth(sc)
    assert t["bouts"][0]["end_s"] == pytest.approx(0.05 + 4.0 / 25.0)
    assert t["bouts"][0]["tail_beat_hz"] == 25.0
    assert t["bends"][0]["heading_change_deg"] == -50.0
    assert 0.3 < t["bends"][0]["time_of_max_s"] < 0.32
    angles = np.asarray(t["tail_angle_deg"])
    assert np.all(angles[: int(0.05 * sc.fps)] == 0.0)  # a straight body at rest
    path = larva._Path(sc)
    pts = larva.centreline_mm(sc, path, 0.17)
    L = np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
    assert L == pytest.approx(sc.body_length_mm, rel=1e-3)  # s is the arclength


def test_high_speed_rates_and_their_refusals(tmp_path, capsys):
    """Any rate to 10,000 fps; each refusal names its reason."""
    sc = LarvaSet(LARVA_TUNE_SEED).scene("cstart_2000fps")
    f = tmp_path / "c.avi"
    render(sc, f)  # stored at 25 fps, filmed at 2000
    assert main(["video", "analyze", str(f), "--fps", "10001"]) == 2
    assert "--fps: must be a frame rate in fps, > 0 and <= 10000" in capsys.readouterr().err
    assert main(["video", "analyze", str(f), "--fps", "10000", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["fps"] == 10000.0


@pytest.fixture(scope="module")
def fast_rows(tmp_path_factory):
    return larva_accuracy.rows_larva(
        LARVA_TEST_SEED, tmp_path_factory.mktemp("larva"), load_params("default"), names=FAST
    )


def _check(rows):
    missed = {(r["clip"], r["event"], r["quantity"]) for r in rows if not r["within"]}
    clips = {r["clip"] for r in rows}
    expected = {m for m in EXPECTED_MISSES if m[0] in clips}
    new = missed - expected
    assert not new, "\n".join(
        larva_accuracy.failures([r for r in rows if (r["clip"], r["event"], r["quantity"]) in new])
    )
    if expected - missed:
        warnings.warn(f"now met on the held-out set: {sorted(expected - missed)}: update EXPECTED_MISSES", stacklevel=1)


def test_held_out_bout_and_cstart_meet_their_targets(fast_rows):
    _check(fast_rows)
    kinds = {(r["clip"], r["event"]) for r in fast_rows}
    assert ("larva_bout_500fps", "bout 1") in kinds and ("adult_cstart_1057fps", "bend 1") in kinds


@pytest.mark.slow
def test_the_whole_held_out_set_meets_its_targets(tmp_path):
    rows = larva_accuracy.rows_larva(LARVA_TEST_SEED, tmp_path, load_params("default"))
    _check(rows)
    assert {r["clip"] for r in rows} == set(larva.LARVA_RECIPES)


def test_cli_reports_bouts_and_bends_and_writes_the_tail_angle_csv(tmp_path, capsys):
    sc = LarvaSet(LARVA_TUNE_SEED).scene("larva_bout_500fps")
    f = tmp_path / "larva.avi"
    doc = render(sc, f)
    out_csv = tmp_path / "tail.csv"
    assert main(["video", "analyze", str(f), "--fps", "500", "--json", "--tail-angle-csv", str(out_csv)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["bouts"]) == 1 and not r["bends"] and not r["swims_throughout"]
    assert r["tail_beat_hz"] is None and "does not swim throughout" in r["null_reasons"]["tail_beat_hz"]
    size = r["segmentation"]["swimmer_size_learned_px"]
    assert 3 <= size["width_px"] <= 8 and 0.5 * sc.body_length_px < size["length_px"] < 1.5 * sc.body_length_px
    with open(out_csv) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == doc["n_frames"] and set(rows[0]) == {"frame", "time_s", "tail_angle_deg"}
    assert float(rows[-1]["time_s"]) == pytest.approx((doc["n_frames"] - 1) / 500.0)
    assert main(["video", "analyze", str(f), "--fps", "500"]) == 0
    text = capsys.readouterr().out
    assert "bouts" in text and "1 swimming, 0 bends" in text


def test_bout_edges_fall_between_frames_at_the_threshold_crossing():
    """A closed form: a 25 Hz sinusoid under a linear ramp up and down, sampled at 500 fps; the first and
    last times its distance from the rest crosses the threshold lie between frames, and the bout's start
    and end are those crossings (linearly interpolated), not the frames beyond them."""
    from bcfrepl.video import bouts

    fps, f_hz = 500.0, 25.0
    t = np.arange(0.0, 0.6, 1 / fps)
    env = np.clip(np.minimum(t - 0.2, 0.4 - t) / 0.05, 0, 1) * np.radians(30)
    theta = env * np.sin(2 * np.pi * f_hz * (t - 0.2) + 0.3)
    found, (w, thr), info = bouts.find_bouts(t, theta)
    assert len(found) == 1
    (s, e), (t0, t1) = found[0], info["edges_s"][0]
    assert t[s - 1] < t0 <= t[s] and t[e] <= t1 < t[e + 1]
    # the interpolated crossing: the line between the frames meets the threshold there
    for i_in, i_out, tc in ((s - 1, s, t0), (e + 1, e, t1)):
        a, b = abs(theta[i_in]), abs(theta[i_out])
        assert a <= thr < b
        assert tc == pytest.approx(t[i_in] + (thr - a) / (b - a) * (t[i_out] - t[i_in]), abs=1e-12)
    swims, bends = bouts.describe_bouts(t, theta, np.zeros_like(t), np.zeros((len(t), 2)), np.zeros((len(t), 2)),
                                        found, thr, info["edges_s"])  # fmt: skip
    row = (swims + bends)[0]
    assert (row["start_s"], row["end_s"]) == (t0, t1) and row["duration_s"] == pytest.approx(t1 - t0)

"""Accuracy of the tail angle, the bouts and the bends on the larva generator's scenes (held-out seed).

:func:`compare` lays an analysis result beside the truth of a clip of
:mod:`bcfrepl.video.footage.larva`: each true bout (bend) matched to the analysed one it
overlaps most in time, each quantity with its error and the target of
:data:`bcfrepl.video.footage.larva.TARGETS`; a true bout or bend without a match, or a found
one without a true one, is a row that misses. :func:`rows_larva` draws and analyses a
:class:`~bcfrepl.video.footage.larva.LarvaSet` (the analysis given only what a user knows:
the capture rate, and the scale in the clip's sidecar).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..params import RobotParams

#: truth key -> the analysis's key, per kind
BOUT_KEYS = {
    "start_s": "bout_start_s",
    "end_s": "bout_end_s",
    "tail_beat_hz": "tail_beat_hz",
    "tail_angle_amplitude_deg": "tail_angle_amplitude_deg",
    "amplitude_cm": "amplitude_cm",
    "distance_cm": "distance_cm",
    "speed_cm_s": "speed_cm_s",
}
BEND_KEYS = {
    "start_s": "bout_start_s",
    "end_s": "bout_end_s",
    "max_tail_angle_deg": "max_tail_angle_deg",
    "time_of_max_s": "time_of_max_s",
    "duration_s": "bend_duration_s",
    "heading_change_deg": "heading_change_deg",
}


def _within(target: dict, truth: float, ours: float, fps: float) -> tuple[float, bool]:
    """(error, within the target): relative for ``rel``, else absolute (s or the unit)."""
    if ours is None or not math.isfinite(ours):
        return float("nan"), False
    if "rel" in target:
        err = (ours - truth) / abs(truth)
        return err, abs(err) <= target["rel"]
    err = ours - truth
    tol = target.get("abs", 0.0)
    if "abs_s" in target:
        tol = max(target["abs_s"], target.get("frames", 0) / fps)
    return err, abs(err) <= tol


def _overlap(a: dict, b: dict) -> float:
    return max(0.0, min(a["end_s"], b["end_s"]) - max(a["start_s"], b["start_s"]))


def compare(doc: dict, result: dict, clip: str = "") -> list[dict]:
    """Rows (clip, event, quantity, truth, ours, error, target, within) of one clip."""
    from .footage.larva import TARGETS

    fps = float(doc["fps"])
    truth = doc["truth"]
    rows = []

    def row(event, q, t, o, target_key):
        err, ok = _within(TARGETS[target_key], t, o, fps)
        rows.append({"clip": clip, "event": event, "quantity": target_key, "truth": t, "ours": o, "error": err,
                     "target": TARGETS[target_key], "within": bool(ok)})  # fmt: skip

    row("body", "body_length_cm", truth["body_length_cm"], result.get("body_length_cm"), "body_length_cm")
    frames = result.get("tail_angle_frame") or list(range(len(result["tail_angle_deg"])))
    t_true = np.asarray(truth["tail_angle_deg"])[frames]
    d = np.degrees(np.angle(np.exp(1j * np.radians(np.asarray(result["tail_angle_deg"]) - t_true))))
    row("tail angle", "tail_angle_deg_rms", 0.0, float(np.sqrt(np.mean(d**2))), "tail_angle_deg_rms")
    for kind, keys in (("bouts", BOUT_KEYS), ("bends", BEND_KEYS)):
        found = list(result.get(kind) or [])
        used = set()
        for k, tb in enumerate(truth[kind]):
            ov = [_overlap(tb, f) if j not in used else 0.0 for j, f in enumerate(found)]
            name = f"{kind[:-1]} {k + 1}"
            if not ov or max(ov) <= 0:
                rows.append({"clip": clip, "event": name, "quantity": "found", "truth": 1, "ours": 0,
                             "error": float("nan"), "target": {}, "within": False})  # fmt: skip
                continue
            j = int(np.argmax(ov))
            used.add(j)
            for tk, target_key in keys.items():
                ok = "duration_s" if tk == "duration_s" else tk
                row(name, tk, float(tb[tk]), found[j].get(ok), target_key)
        for j in sorted(set(range(len(found))) - used):
            rows.append({"clip": clip, "event": f"extra {kind[:-1]} at {found[j]['start_s']:.3f} s",
                         "quantity": "found", "truth": 0, "ours": 1, "error": float("nan"), "target": {},
                         "within": False})  # fmt: skip
    return rows


def rows_larva(seed: int, workdir, params: RobotParams, names=None) -> list[dict]:
    """Draw the scenes of ``LarvaSet(seed)`` (all, or ``names``) into ``workdir`` and compare
    each analysis with its truth."""
    from .analyze import analyze_video, public
    from .footage.larva import LarvaSet, render

    ls = LarvaSet(seed)
    out = []
    for name in names or ls.names:
        sc = ls.scene(name)
        p = Path(workdir) / f"larva_s{seed}_{name}.avi"
        doc = render(sc, p)
        r = public(analyze_video(p, params=params, fps=sc.fps, progress=False))
        out.extend(compare(doc, r, name))
    return out


def failures(rows: list[dict]) -> list[str]:
    """One line per row that misses its target."""
    return [
        f"{r['clip']}: {r['event']} {r['quantity']}: ours {r['ours']}, truth {r['truth']} (target {r['target']})"
        for r in rows
        if not r["within"]
    ]

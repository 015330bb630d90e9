"""The analysis result's keys beside the metrics: nulls with their reasons, frames, segmentation,
geometry and their sources, pixel-unit keys, the JSON view, and the overlay's drawing.
"""

from __future__ import annotations

import math

import numpy as np

from .body import CONTINUOUS_HEAD_FRACTION, _Body, _Geometry

#: a swimmer whose head moves slower than this (body lengths per second) holds station
#: (a flow tank or a mount): its speed and fin track are null without --flow-speed-cm-s
STATION_SPEED_L_S = 0.1


def _null_quantities(out: dict, q: dict, bd: _Body, min_confidence, flow_speed_cm_s, length_unit: str):
    """Null (NaN) the quantities that cannot be measured, each with its reason: a motion not
    periodic enough, a swimmer holding station without a flow speed, the mount, no whole
    cycle; then add the values in body lengths. Returns (reasons, holds station)."""
    null_reasons: dict = {}
    if q["cycles"] < 1 or q["confidence"] < min_confidence:
        why = (
            f"the fin tip's lateral motion is not periodic enough (cycle confidence {q['confidence']:.2f} < "
            f"{min_confidence}; {q['cycles']} cycles, sinusoid share {q['r2']:.2f}, period spread "
            f"{q['period_cv']:.2f})"
        )
        for k in ("tail_beat_hz", "track_wavelength_cm", "body_wavelength_cm", "amplitude_cm"):
            null_reasons[k] = why
    L_cm = float(bd.body_length_cm)
    holds_station = abs(out["speed_cm_s"]) < STATION_SPEED_L_S * L_cm and not flow_speed_cm_s
    if holds_station and bd.mode == "continuous":
        why = (
            f"the swimmer holds station ({out['speed_cm_s']:.2g} {length_unit}/s < {STATION_SPEED_L_S:g} L/s: "
            "a flow tank or a mount): give --flow-speed-cm-s for its speed through the water and its fin track"
        )
        null_reasons.setdefault("speed_cm_s", why)
        null_reasons.setdefault("track_wavelength_cm", why)
    if out["on_mount"]:
        null_reasons.setdefault("track_wavelength_cm", "on the mount: a fin track exists only while swimming")
    elif out["track_cycles"] < 1:
        null_reasons.setdefault(
            "track_wavelength_cm", f"no whole tail-beat cycle of the fin track in view ({out['track_cycles']})"
        )
    if not np.isfinite(out["body_wavelength_cm"]):
        null_reasons.setdefault("body_wavelength_cm", "fewer than two body points move enough to have a phase")
    for k in null_reasons:
        out[k] = float("nan")
        if k + "_std" in out:
            out[k + "_std"] = float("nan")
    # in body lengths, as biologists report them
    for k, kl in (
        ("body_wavelength_cm", "body_wavelength_L"),
        ("track_wavelength_cm", "track_wavelength_L"),
        ("amplitude_cm", "amplitude_L"),
        ("speed_cm_s", "speed_L_s"),
    ):
        out[kl] = out[k] / L_cm if L_cm > 0 else float("nan")
    return null_reasons, holds_station


def _report(
    path, clip, tracker, tr, bd: _Body, geo: _Geometry, mk: dict, q: dict, pick, warn, *,
    frames_used, time_source, resampled, holds_station, flow_speed_cm_s, flow_note, null_reasons,
) -> dict:  # fmt: skip
    """The result's keys beside the metrics: frames, times, segmentation, body mode and
    geometry with their sources, markers, cycle confidence, nulls, calibration, truncation."""
    src, mode = clip.src, bd.mode
    return {
        "frames_used": frames_used,
        "frames_read": int(tr.n_frames),
        "frames_declared": src.declared_frames,
        "fps": src.fps,
        "time_source": time_source,
        "time_resampled": resampled,
        "length_unit": clip.length_unit,
        "holds_station": bool(holds_station),
        "flow_speed_cm_s": flow_speed_cm_s,
        "flow": flow_note,
        "frames_tracked": int(sum(tr.tracked)),
        "tracked_per_frame": [int(v) for v in tr.tracked],
        "lost_frames": _runs([not v for v in tr.tracked]),
        "segmentation": {
            **tracker.bg.describe(),
            "pick": "the largest component"
            if pick == "largest"
            else f"the component nearest pixel ({pick[0]:g}, {pick[1]:g}), then nearest its last position",
            "objects_in_view": int(tracker.candidates_max),
        },
        "width_px": src.width,
        "height_px": src.height,
        "body_mode": mode,
        "body_mode_reason": bd.mode_reason,
        "outline_step_ratio": bd.step_ratio,
        "outline_peak_ratio": bd.peak_ratio,
        "body_length_cm": bd.body_length_cm,
        "body_length_source": bd.length_source,
        "measured_length_cm": bd.measured_len_cm,
        "frames_filled": int(bd.n_filled),
        "head_length_cm": bd.head_length_cm,
        "head_length_source": "given"
        if geo.head_given
        else (
            "the parameter set's head"
            if mode == "stations"
            else f"assumed: {CONTINUOUS_HEAD_FRACTION:g} x the body length (a fish's proportions)"
        ),
        "fin_length_cm": geo.fin_length_cm if mode == "stations" else None,
        "fin_length_source": ("given" if geo.fin_given else "the parameter set's fin")
        if mode == "stations"
        else "not used (the silhouette's far end is the fin tip)",
        "head_end": bd.head_end if mode == "continuous" else "the head marker or the wider end (stations)",
        "markers": mk["description"],
        "head_marker_frames": int(tr.n_head_m),
        "fin_marker_frames": int(tr.n_fin_m),
        "markers_per_frame": tr.per_frame,
        "cycle_confidence": q["confidence"],
        "cycle_sinusoid_share": q["r2"],
        "cycle_period_cv": q["period_cv"],
        "null_reasons": null_reasons,
        "tail_point": bd.tail_point,
        "calibration": clip.source,
        "truncated": warn is not None,
        "warning": warn,
        "video": str(path),
    }


def _runs(flags) -> list:
    """[[first, last], ...] frame ranges where ``flags`` is true."""
    out, start = [], None
    for i, f in enumerate(list(flags) + [False]):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append([start, i - 1])
            start = None
    return out


def _px_name(k: str) -> str:
    return k.replace("_cm_s", "_px_s").replace("_cm", "_px") if ("_cm" in k and k != "flow_speed_cm_s") else k


def _to_px_keys(out):
    """A result computed at 1 cm per pixel with its length keys renamed to pixels (in the
    bouts' and bends' rows and the summary too)."""
    if isinstance(out, list):
        return [_to_px_keys(v) for v in out]
    if not isinstance(out, dict):
        return out
    res = {}
    for k, v in out.items():
        if k in ("null_reasons", "bouts", "bends", "bout_summary"):
            v = {_px_name(a): b for a, b in v.items()} if k == "null_reasons" else _to_px_keys(v)
        res[_px_name(k)] = v
    return res


def _draw_overlay(frame, res, fin_track_px, t_s, length_unit="cm"):
    import cv2

    img = frame.copy()
    if len(fin_track_px) >= 2:
        cv2.polylines(
            img, [np.round(np.array(fin_track_px) * 4).astype(np.int32)], False, (0, 230, 255), 1, cv2.LINE_AA, shift=2
        )
    if res is not None:
        cv2.polylines(img, [np.round(res.midline_px * 4).astype(np.int32)], False, (0, 255, 0), 2, cv2.LINE_AA, shift=2)
        for p in res.midline_px:
            cv2.circle(img, tuple(int(v) for v in np.round(p)), 2, (255, 255, 255), -1)
        hp = res.head_px if res.head_marker else res.midline_px[0]
        cv2.circle(img, tuple(int(v) for v in np.round(hp)), 7, (0, 0, 255), 2)
        cv2.circle(img, tuple(int(v) for v in np.round(res.midline_px[-1])), 6, (0, 230, 255), 2)
        head = "marker" if res.head_marker else "silhouette"
        fin = "marker" if res.fin_marker else "silhouette"
        label = f"t = {t_s:6.2f} s   head {head}   fin {fin}"
    else:
        label = f"t = {t_s:6.2f} s   robot not found"
    cv2.putText(img, label, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
    cv2.putText(
        img,
        "green: midline  red: head  yellow: fin track",
        (12, 56),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return img


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_json_safe(x) for x in v]
    return v


def public(result: dict) -> dict:
    """The JSON-serialisable part of an analysis result (no Midline), NaN -> None (nested too)."""
    return {k: _json_safe(v) for k, v in result.items() if k != "midline"}


#: the whole-clip quantities one frequency over the clip stands for
_WHOLE_CLIP = ("tail_beat_hz", "amplitude_cm", "body_wavelength_cm", "track_wavelength_cm", "speed_cm_s")


def null_for_bouts(out: dict, null_reasons: dict, ta: dict) -> None:
    """Where the swimmer does not swim throughout (it rests, or bends once), the whole-clip
    numbers are null with the reason: its bouts and bends carry them."""
    if ta["swims_throughout"]:
        return
    s = ta["bout_summary"]
    why = (
        f"the swimmer does not swim throughout (in bouts {100 * s['active_share']:.0f} % of the clip; "
        f"{s['bouts']} bouts, {s['bends']} bends): see bouts and bends"
    )
    for k in _WHOLE_CLIP:
        null_reasons[k] = f"{null_reasons[k]}; and {why}" if k in null_reasons else why
        out[k] = float("nan")
        if k + "_std" in out:
            out[k + "_std"] = float("nan")
    for kl in ("body_wavelength_L", "track_wavelength_L", "amplitude_L", "speed_L_s"):
        out[kl] = float("nan")

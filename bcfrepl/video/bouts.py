"""The tail angle per frame, and from it bouts (rest vs swimming) and single bends (C-starts, turns).

**Tail angle** (the signal ZebraZoom and stytra report, so a result can be laid beside
theirs): per frame, the angle of the tail's last segment against the head's axis. The head's
axis runs from the head's rear (one head length behind the nose) to the nose; the tail's
last segment is the chord of the body's last tenth (from 0.9 of the body length to the tail's
tip). Both are turned to point backward, and the tail angle is the signed angle from the
head's axis to the last segment, wrapped to (-180, 180] deg, counterclockwise positive in the
pool frame (x right, y up, seen from above): positive when the tail is bent to the swimmer's
right. A straight body has 0.

**Bouts.** The tail's vigour is the standard deviation of the tail angle over a sliding
window (:func:`vigour_window`: half the dominant tail-angle period, 20 ms - 0.5 s); the swimmer
is swimming where the vigour exceeds the
threshold (:data:`ACTIVE_MIN_DEG`, or :data:`NOISE_Z` times the tail angle's frame-to-frame
noise if that is higher) and resting elsewhere; pauses shorter than a window stay inside a
bout, and a
bout's start and end are where the tail angle first and last leaves the rest's angle by more
than the threshold (between frames: the crossing linearly interpolated between the last frame
inside the threshold and the first beyond it). Per bout: start, end, duration, the tail angle's extrema
(half-beats, of prominence above the threshold), and

* a **swimming bout** (three or more half-beats): tail-beat frequency (of the sinusoid that
  fits the bout's tail angle best, :func:`bcfrepl.analysis.kinematics.dominant_frequency`),
  tail-angle amplitude and the fin tip's lateral
  amplitude against the head's axis (half the median swing between consecutive extrema),
  the head's displacement over the bout, its speed, and the glide after it (the head's
  displacement from the bout's end to the next bout or the clip's end);
* a **bend** (one or two half-beats: a C-start, a turn): the maximal tail angle, its time,
  the bend's duration, the heading change (the head's axis over a window after the bend
  against one before it); no oscillation fields.

The whole-clip numbers (one frequency over the clip) stand only where the swimmer swims
throughout: no rest of :data:`REST_WINDOWS` windows and :data:`REST_MIN_S`, and no bend unless it
is in bouts :data:`SWIMS_THROUGHOUT_SHARE` of the clip; elsewhere the bouts carry them.
"""

from __future__ import annotations

import numpy as np

from ..analysis import kinematics as kin

#: the last segment: the body's last tenth
LAST_SEGMENT_FRAC = 0.1
#: the vigour's window: this share of the clip's dominant tail-angle period ...
WINDOW_PERIODS = 0.5
#: ... within these bounds (s; half a beat at 25 Hz, two at 4 Hz), at least MIN_WINDOW_FRAMES frames
VIGOUR_WINDOW_S = 0.02
MAX_WINDOW_S = 0.5
MIN_WINDOW_FRAMES = 5
#: the swimmer swims where the vigour exceeds this tail angle (deg) ...
ACTIVE_MIN_DEG = 3.0
#: ... or this many times the tail angle's frame-to-frame noise, if higher, but at most
#: ACTIVE_MAX_DEG (a coarse frame rate's steps are not noise)
NOISE_Z = 4.0
ACTIVE_MAX_DEG = 10.0
#: the swimmer does not swim throughout when it rests (no bout) for at least REST_WINDOWS
#: vigour windows and REST_MIN_S, or when it bends and is in bouts less than
#: SWIMS_THROUGHOUT_SHARE of the clip; the whole-clip numbers stand only where it does
REST_WINDOWS = 2
REST_MIN_S = 0.05
SWIMS_THROUGHOUT_SHARE = 0.9
#: a bout with at most this many half-beats is a bend (a C-start, a turn)
BEND_MAX_HALF_BEATS = 2

DEFINITION = (
    "the tail's last segment (the chord of the body's last tenth, 0.9 L to the tip) against the head's axis "
    "(head rear to nose), both pointing backward; deg, counterclockwise positive in the pool frame "
    "(x right, y up): positive when the tail bends to the swimmer's right"
)


def _along(pts: np.ndarray, s_m: np.ndarray, at_m: float) -> np.ndarray:
    """Points at arclength ``at_m`` of every frame's line (T, P, 2) sampled at ``s_m`` (P,)."""
    k = int(np.clip(np.searchsorted(s_m, at_m, side="right") - 1, 0, len(s_m) - 2))
    w = (at_m - s_m[k]) / max(s_m[k + 1] - s_m[k], 1e-12)
    return pts[:, k] * (1 - w) + pts[:, k + 1] * w


def tail_angle_rad(points: np.ndarray, s_m: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """The tail angle (rad, see the module doc) of each frame's line (T, P, 2), nose -> tip, at
    arclengths ``s_m``; ``heading_rad`` (T,) the head's axis (rear -> nose)."""
    L = float(s_m[-1])
    p0 = _along(points, s_m, (1 - LAST_SEGMENT_FRAC) * L)
    seg = points[:, -1] - p0
    back = np.angle(-np.exp(1j * np.asarray(heading_rad)))
    return np.angle(np.exp(1j * (np.arctan2(seg[:, 1], seg[:, 0]) - back)))


def _rolling_std(x: np.ndarray, w: int) -> np.ndarray:
    """Centred standard deviation over ``w`` samples (shorter at the ends)."""
    n = len(x)
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    lo = np.clip(np.arange(n) - w // 2, 0, n)
    hi = np.clip(np.arange(n) - w // 2 + w, 0, n)
    m = hi - lo
    mean = (c1[hi] - c1[lo]) / m
    return np.sqrt(np.maximum((c2[hi] - c2[lo]) / m - mean**2, 0.0))


def vigour_window(theta: np.ndarray, time_s: np.ndarray) -> int:
    """Samples in the vigour's window: :data:`WINDOW_PERIODS` of the tail angle's dominant
    period (a slow swimmer's tail rests a moment at each extreme, inside the window), within
    :data:`VIGOUR_WINDOW_S` .. :data:`MAX_WINDOW_S`, and at least :data:`MIN_WINDOW_FRAMES`."""
    dt = float(np.median(np.diff(time_s)))
    f = kin.dominant_frequency(theta - theta.mean(), time_s) if len(theta) >= 16 else float("nan")
    w_s = WINDOW_PERIODS / f if np.isfinite(f) and f > 0 else VIGOUR_WINDOW_S
    return max(MIN_WINDOW_FRAMES, int(round(float(np.clip(w_s, VIGOUR_WINDOW_S, MAX_WINDOW_S)) / dt)))


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last), ...] index ranges where ``flags`` is true."""
    d = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1))


def _extrema(theta: np.ndarray, prominence: float) -> np.ndarray:
    """Indices of the tail angle's alternating extrema (half-beats) of at least ``prominence``."""
    from scipy.signal import find_peaks

    hi, _ = find_peaks(theta, prominence=prominence)
    lo, _ = find_peaks(-theta, prominence=prominence)
    ext = sorted([(i, 1) for i in hi] + [(i, -1) for i in lo])
    out: list[tuple[int, int]] = []
    for i, s in ext:  # alternate: of two of one sign in a row keep the larger
        if out and out[-1][1] == s:
            j = out[-1][0]
            if s * theta[i] > s * theta[j]:
                out[-1] = (i, s)
        else:
            out.append((i, s))
    return np.array([i for i, _ in out], int)


def _circ_mean(a: np.ndarray) -> float:
    return float(np.angle(np.mean(np.exp(1j * a)))) if a.size else float("nan")


def find_bouts(time_s, theta) -> tuple[list, list, dict]:
    """Bouts and bends of a tail-angle series (see the module doc). Returns (bouts, the vigour
    window and threshold, the active flags per sample)."""
    t = np.asarray(time_s, float)
    n = len(t)
    if n < 2 * MIN_WINDOW_FRAMES:
        return [], [], {"window_frames": 0, "threshold_deg": float("nan"), "active": np.zeros(n, bool), "edges_s": []}
    w = gap = vigour_window(theta, t)
    d2 = theta[2:] - 2 * theta[1:-1] + theta[:-2]
    noise = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0)
    thr = max(np.radians(ACTIVE_MIN_DEG), min(NOISE_Z * noise, np.radians(ACTIVE_MAX_DEG)))
    vig = _rolling_std(theta, w)
    active = vig > thr
    runs = _runs(active)
    merged: list[list[int]] = []
    for a, b in runs:  # gaps shorter than a window belong to the bout
        if merged and a - merged[-1][1] - 1 < gap:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    bouts, edges, flags = [], [], np.zeros(n, bool)
    for k, (a, b) in enumerate(merged):
        lo = max(a - w, merged[k - 1][1] + 1 if k else 0)
        hi = min(b + w, merged[k + 1][0] - 1 if k + 1 < len(merged) else n - 1)
        # the rest's angle before and after: the whole rest between this bout and its neighbours
        r0, r1 = merged[k - 1][1] + 1 if k else 0, merged[k + 1][0] if k + 1 < len(merged) else n
        before = theta[r0:a] if a - r0 >= 3 else theta[max(a - w, 0) : a + 1]
        after = theta[b + 1 : r1] if r1 - b - 1 >= 3 else theta[b : min(b + w, n - 1) + 1]
        out_b = np.nonzero(np.abs(theta[lo : hi + 1] - np.median(before)) > thr)[0]
        out_a = np.nonzero(np.abs(theta[lo : hi + 1] - np.median(after)) > thr)[0]
        if out_b.size == 0 or out_a.size == 0:
            continue
        s, e = lo + int(out_b[0]), lo + int(out_a[-1])
        if e - s + 1 < 3:
            continue
        flags[s : e + 1] = True
        bouts.append((s, e))
        edges.append((_crossing(t, theta, np.median(before), thr, s - 1, s),
                      _crossing(t, theta, np.median(after), thr, e + 1, e)))  # fmt: skip
    info = {"active": flags, "window_frames": int(w), "threshold_deg": float(np.degrees(thr)), "edges_s": edges}
    return bouts, [w, thr], info


def _crossing(t: np.ndarray, theta: np.ndarray, rest: float, thr: float, i_in: int, i_out: int) -> float:
    """The time the tail angle's distance from ``rest`` crosses ``thr`` between the frame ``i_in`` (inside
    the threshold) and ``i_out`` (beyond it), linearly interpolated; ``t[i_out]`` at the clip's ends."""
    if not 0 <= i_in < len(t):
        return float(t[i_out])
    d_in, d_out = abs(theta[i_in] - rest), abs(theta[i_out] - rest)
    if not d_out > thr >= d_in:
        return float(t[i_out])
    return float(t[i_in] + (thr - d_in) / (d_out - d_in) * (t[i_out] - t[i_in]))


def describe_bouts(time_s, theta, heading_rad, head_xy_m, tip_rel_m, bouts, thr, edges_s=None) -> tuple[list, list]:
    """Per bout its numbers (see the module doc): (swimming bouts, bends), lengths in cm. ``edges_s``: each
    bout's start and end between frames (:func:`find_bouts`' ``edges_s``; the first and last frame's
    times without it); the speed is the displacement between the bout's first and last frame over
    their time apart."""
    t = np.asarray(time_s, float)
    n = len(t)
    swims, bends = [], []
    for k, (s, e) in enumerate(bouts):
        seg = theta[s : e + 1]
        ext = s + _extrema(seg, thr)
        nxt = bouts[k + 1][0] if k + 1 < len(bouts) else n - 1
        dist = float(np.linalg.norm(head_xy_m[e] - head_xy_m[s]) * 100)
        dur = float(t[e] - t[s])
        t0, t1 = edges_s[k] if edges_s else (float(t[s]), float(t[e]))
        row = {
            "start_s": t0,
            "end_s": t1,
            "duration_s": t1 - t0,
            "half_beats": int(len(ext)),
            "distance_cm": dist,
            "speed_cm_s": dist / dur if dur > 0 else float("nan"),
            "glide_distance_cm": float(np.linalg.norm(head_xy_m[nxt] - head_xy_m[e]) * 100),
        }
        if len(ext) > BEND_MAX_HALF_BEATS:
            te = t[ext]
            row["beats"] = float(len(ext) / 2)
            # the sinusoid that fits the bout's tail angle best (the half-beats' count, where it fails)
            f_fit = kin.dominant_frequency(seg - seg.mean(), t[s : e + 1]) if e - s + 1 >= 8 else float("nan")
            f_cnt = float((len(ext) - 1) / (2 * (te[-1] - te[0])))
            row["tail_beat_hz"] = float(f_fit) if np.isfinite(f_fit) and abs(f_fit / f_cnt - 1) < 0.3 else f_cnt
            row["tail_angle_amplitude_deg"] = float(np.degrees(0.5 * np.median(np.abs(np.diff(theta[ext])))))
            hm = _circ_mean(heading_rad[s : e + 1])  # across the bout's mean heading
            lateral = np.cos(hm) * tip_rel_m[s : e + 1, 1] - np.sin(hm) * tip_rel_m[s : e + 1, 0]
            lx = _extrema(lateral, 0.1 * float(np.ptp(lateral)))  # the tip's own extremes (it lags the angle)
            swing = np.abs(np.diff(lateral[lx])) if len(lx) >= 2 else np.array([np.nan])
            row["amplitude_cm"] = float(0.5 * np.median(swing) * 100)
            swims.append(row)
        else:
            i = s + int(np.argmax(np.abs(seg - np.median(theta[max(s - 3, 0) : s + 1]))))
            w = max(3, (e - s) // 2)
            h0 = _circ_mean(heading_rad[max(s - w, 0) : s + 1])
            h1 = _circ_mean(heading_rad[e : min(e + w, n - 1) + 1])
            row.update(
                {
                    "max_tail_angle_deg": float(np.degrees(theta[i])),
                    "time_of_max_s": float(t[i]),
                    "heading_change_deg": float(np.degrees(np.angle(np.exp(1j * (h1 - h0))))),
                }
            )
            bends.append(row)
    return swims, bends


def _summary(swims: list, bends: list, active_share: float, duration_s: float) -> dict:
    def med(rows, k):
        v = [r[k] for r in rows if np.isfinite(r.get(k, np.nan))]
        return float(np.median(v)) if v else float("nan")

    starts = sorted(r["start_s"] for r in swims + bends)
    return {
        "bouts": len(swims),
        "bends": len(bends),
        "active_share": float(active_share),
        "bouts_per_s": float(len(swims) / duration_s) if duration_s > 0 else float("nan"),
        "tail_beat_hz_median": med(swims, "tail_beat_hz"),
        "tail_angle_amplitude_deg_median": med(swims, "tail_angle_amplitude_deg"),
        "amplitude_cm_median": med(swims, "amplitude_cm"),
        "duration_s_median": med(swims, "duration_s"),
        "distance_cm_median": med(swims, "distance_cm"),
        "speed_cm_s_median": med(swims, "speed_cm_s"),
        "interbout_s_median": float(np.median(np.diff(starts))) if len(starts) >= 2 else float("nan"),
    }


def tail_angle_and_bouts(ml: kin.Midline, heading_rad: np.ndarray, frame_idx, head_length_cm: float) -> dict:
    """The result's tail-angle, bout and bend keys for a Midline (pool frame, m) and the head's
    axis per sample; ``frame_idx`` the clip's frame of each sample (None when resampled)."""
    t = ml.time_s
    theta = np.unwrap(tail_angle_rad(ml.points_xy_m, ml.arclength_m, heading_rad))
    rel = ml.fin_tip_xy_m - ml.head_xy_m
    bouts, _, info = find_bouts(t, theta)
    thr = np.radians(info["threshold_deg"]) if np.isfinite(info["threshold_deg"]) else np.inf
    swims, bends = describe_bouts(t, theta, heading_rad, ml.head_xy_m, rel, bouts, thr, info["edges_s"])
    dur = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    share = float(np.mean(info["active"])) if len(t) else 0.0
    w = info["window_frames"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    rest_min = max(REST_WINDOWS * w, int(round(REST_MIN_S / dt)))
    rests = [b - a + 1 for a, b in _runs(~info["active"])] if len(t) else []
    throughout = not (any(r >= rest_min for r in rests) or (bends and share < SWIMS_THROUGHOUT_SHARE))
    if w == 0:  # too few frames to tell rest from swimming: the whole-clip numbers stand as they are
        throughout = True
    return {
        "tail_angle_deg": [round(float(v), 3) for v in np.degrees(np.angle(np.exp(1j * theta)))],
        "tail_angle_time_s": [round(float(v), 6) for v in t],
        "tail_angle_frame": None if frame_idx is None else [int(i) for i in frame_idx],
        "tail_angle_definition": DEFINITION,
        "bouts": swims,
        "bends": bends,
        "bout_summary": _summary(swims, bends, share, dur),
        "bout_detection": {
            "window_frames": info["window_frames"],
            "threshold_deg": info["threshold_deg"],
            "rule": "swimming where the tail angle's standard deviation over the window exceeds the threshold "
            f"(max({ACTIVE_MIN_DEG:g} deg, {NOISE_Z:g} x its frame-to-frame noise up to {ACTIVE_MAX_DEG:g} deg)); "
            "a bout of at most "
            f"{BEND_MAX_HALF_BEATS} half-beats is a bend",
        },
        "swims_throughout": throughout,
    }

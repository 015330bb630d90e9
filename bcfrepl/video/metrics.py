"""A Midline -> numbers: tail beat, speed, heading, wavelengths, amplitude, and how periodic (Sec. 5.1 - 5.2).

:func:`midline_metrics` turns a :class:`~bcfrepl.analysis.kinematics.Midline` into numbers with
the *same* functions the simulation uses (shared with the synthetic ground truth);
:func:`cycle_quality` says how periodic the fin tip's motion is; :func:`clean_tracks` and
:func:`smooth_heading` clean the tracked points in time before.
"""

from __future__ import annotations

import numpy as np

from ..analysis import kinematics as kin


def _cycles(m: kin.Midline) -> np.ndarray:
    """Start times of the tail-beat cycles: upward crossings of the fin tip's lateral motion
    relative to the head (the crossings ``kinematics.tail_beat_frequency`` counts)."""
    e, n = kin.path_frame(m)
    rel = (m.fin_tip_xy_m - m.head_xy_m) @ n
    return kin.upward_crossings(rel - rel.mean(), m.time_s)


def _spread(values) -> float:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(v.std()) if v.size >= 2 else float("nan")


def first_body_point(arclength_m: np.ndarray, head_length_cm: float) -> int:
    """Index of the first midline point behind the head (the body wave starts there)."""
    s = np.asarray(arclength_m) * 100.0
    idx = np.nonzero(s >= head_length_cm - 0.25)[0]
    return int(idx[0]) if idx.size else 1


def midline_metrics(m: kin.Midline, heading_rad: np.ndarray, head_length_cm: float) -> dict:
    """Tail-beat frequency, speed, heading, wavelengths, amplitude of one Midline, each with
    its spread over the tail-beat cycles (std; NaN with fewer than two cycles).

    ``heading_rad`` (T,) is the head's direction; ``head_length_cm`` sets where the body wave
    starts (the first point behind the head, as ``body_wavelength``'s ``first_point``).
    """
    t = m.time_s
    if t.size < 4:
        raise ValueError("too few samples for a Midline analysis")
    f = kin.tail_beat_frequency(m)
    c = _cycles(m)
    periods = np.diff(c)
    fp = first_body_point(m.arclength_m, head_length_cm)
    speed = kin.forward_speed_cm_s(m.head_xy_m, heading_rad, t)
    disp_cm = float(np.linalg.norm(m.head_xy_m[-1] - m.head_xy_m[0]) * 100)
    span_cm = float(np.ptp(m.head_xy_m, axis=0).max() * 100)
    body_len_cm = float(m.arclength_m[-1] * 100)
    on_mount = bool(span_cm < 0.05 * body_len_cm and abs(speed) < 1.0)
    tw = kin.track_wavelength(m)
    fbody = f if np.isfinite(f) else float("nan")
    bw = kin.body_wavelength(m, fbody, first_point=fp) if np.isfinite(fbody) else {"wavelength_cm": float("nan")}
    per_cycle = {"speed": [], "body": [], "amp": []}
    for a, b in zip(c[:-1], c[1:]):
        w = m.window(a, b)
        if w.time_s.size < 4:
            continue
        hd = heading_rad[(t > a + 1e-9) & (t <= b + 1e-9)]
        per_cycle["speed"].append(kin.forward_speed_cm_s(w.head_xy_m, hd, w.time_s))
        per_cycle["body"].append(kin.body_wavelength(w, 1.0 / (b - a), first_point=fp)["wavelength_cm"])
        per_cycle["amp"].append(kin.tail_beat_amplitude_cm(w, 1.0 / (b - a)))
    heading_deg = float(np.degrees(kin.wrap_angle(np.angle(np.mean(np.exp(1j * heading_rad))))))
    out = {
        "tail_beat_hz": f,
        "tail_beat_hz_std": float(np.std(1.0 / periods)) if periods.size >= 2 else float("nan"),
        "speed_cm_s": speed,
        "speed_cm_s_std": _spread(per_cycle["speed"]),
        "heading_deg": heading_deg,
        "yaw_rate_deg_s": kin.yaw_rate_deg_s(np.unwrap(heading_rad), t),
        "track_wavelength_cm": float("nan") if on_mount else tw["mean_cm"],
        "track_wavelength_cm_std": float("nan") if on_mount else tw["std_cm"],
        "track_cycles": 0 if on_mount else tw["n"],
        "body_wavelength_cm": bw["wavelength_cm"],
        "body_wavelength_cm_std": _spread(per_cycle["body"]),
        "amplitude_cm": kin.tail_beat_amplitude_cm(m, f),
        "amplitude_cm_std": _spread(per_cycle["amp"]),
        "cycles": int(max(len(c) - 1, 0)),
        "on_mount": on_mount,
        "displacement_cm": disp_cm,
        "duration_s": float(t[-1] - t[0]),
        "body_length_cm": body_len_cm,
    }
    return out


def smooth_heading(heading_rad: np.ndarray, time_s: np.ndarray, freq_hz: float) -> np.ndarray:
    """Heading averaged (on the unit circle) over one tail-beat period centred on each sample:
    the yaw oscillation of a swimming head is taken off, a turn is kept."""
    if not (np.isfinite(freq_hz) and freq_hz > 0) or len(time_s) < 4:
        return heading_rad
    dt = float(np.median(np.diff(time_s)))
    n = min(max(1, int(round(1.0 / (freq_hz * dt)))), len(heading_rad))  # 'same' keeps the length
    z = np.exp(1j * heading_rad)
    k = np.ones(n) / n
    num = np.convolve(z, k, mode="same")
    norm = np.convolve(np.ones_like(z.real), k, mode="same")
    return np.unwrap(np.angle(num / norm))


#: continuous mode: a frame whose centre line is shorter or longer than the clip's median by
#: more than this fraction lost part of the body (a thin, faint tail merging with the water)
#: or took in something else (a glint touching it); its points are interpolated in time
LENGTH_OUTLIER_FRAC = 0.07


#: from this frame rate on (a high-speed camera's) the low-pass of :func:`clean_tracks` keeps
#: at least HIGH_SPEED_CUTOFF_SHARE of the frame rate: a C-start's bend lasts 10 - 20 ms, and a
#: clip's one bend sets no tail-beat frequency to scale the cut-off with
HIGH_SPEED_FPS = 250.0
HIGH_SPEED_CUTOFF_SHARE = 0.2


def clean_tracks(pts: np.ndarray, time_s: np.ndarray, lengths: np.ndarray, fps: float) -> tuple[np.ndarray, int]:
    """The continuous centre line's points over time (T, P, 2): frames of outlying length
    (:data:`LENGTH_OUTLIER_FRAC`) are filled by linear interpolation from their neighbours, then
    every point's path is low-passed (zero-phase
    Butterworth, order 2, cut-off at 4 tail-beat frequencies, estimated from the fin tip,
    or 0.4 x the frame rate if lower; a high-speed clip's at least
    :data:`HIGH_SPEED_CUTOFF_SHARE` of its rate) to take off frame-to-frame tracking noise: the
    tail-beat motion's first three harmonics pass. Returns (points, number of frames filled)."""
    from scipy.signal import butter, filtfilt

    med = float(np.median(lengths))
    bad = np.abs(lengths - med) > LENGTH_OUTLIER_FRAC * med
    good = ~bad
    out = pts.copy()
    if bad.any() and good.sum() >= 4:
        for j in range(pts.shape[1]):
            for c in range(2):
                out[bad, j, c] = np.interp(time_s[bad], time_s[good], pts[good, j, c])
    n = len(time_s)
    if n < 16:
        return out, int(bad.sum())
    e = _mean_dir(out)
    f0 = kin.dominant_frequency((out[:, -1] - out[:, 0]) @ np.array([-e[1], e[0]]), time_s)
    if not (np.isfinite(f0) and f0 > 0):
        return out, int(bad.sum())
    cut_hz = 4.0 * f0
    if fps >= HIGH_SPEED_FPS:  # a single fast bend (a C-start) is not taken off with the noise
        cut_hz = max(cut_hz, HIGH_SPEED_CUTOFF_SHARE * fps)
    wn = min(cut_hz, 0.4 * fps) / (0.5 * fps)
    b, a = butter(2, wn)
    out = filtfilt(b, a, out, axis=0, padtype="odd", padlen=min(3 * max(len(a), len(b)) * 4, n - 1))
    return out, int(bad.sum())


def _mean_dir(pts: np.ndarray) -> np.ndarray:
    """Unit vector of the mean nose-minus-tail direction of a centre line over time."""
    d = (pts[:, 0] - pts[:, -1]).mean(axis=0)
    return d / (np.linalg.norm(d) + 1e-12)


def cycle_quality(m: kin.Midline, freq_hz: float) -> dict:
    """How periodic the fin tip's lateral motion (relative to the head) is: the share of its
    variance a sinusoid at ``freq_hz`` (plus a linear drift) explains, the cycle-to-cycle
    spread of the period (between upward crossings after a zero-phase low-pass at twice that
    frequency), and a confidence in [0, 1] from both: r2 x (1 - spread / 0.25), clipped
    (1: a clean sinusoid with equal periods)."""
    e, n = kin.path_frame(m)
    y = (m.fin_tip_xy_m - m.head_xy_m) @ n
    t = m.time_s
    if not np.isfinite(freq_hz) or len(t) < 8:
        return {"r2": float("nan"), "period_cv": float("nan"), "confidence": 0.0, "cycles": 0}
    w = 2 * np.pi * freq_hz
    X = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t), t - t.mean()], 1)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    drift = y - X[:, :2] @ coef[:2]
    var = float(np.var(y - (drift - res)))
    r2 = float(1 - np.var(res) / var) if var > 0 else 0.0
    # the periods between upward crossings of the signal low-passed at twice the tail-beat
    # frequency (zero phase): tracking noise at low resolution adds no crossing
    ys = y - np.mean(y)
    fs = 1.0 / float(np.median(np.diff(t)))
    if len(t) >= 16 and 2.0 * freq_hz < 0.45 * fs:
        from scipy.signal import butter, filtfilt

        b, a = butter(2, 2.0 * freq_hz / (0.5 * fs))
        ys = filtfilt(b, a, ys, padtype="odd", padlen=min(12, len(t) - 1))
    c = kin.upward_crossings(ys, t)
    per = np.diff(c)
    cv = float(np.std(per) / np.mean(per)) if per.size >= 2 else (0.0 if per.size == 1 else float("nan"))
    conf = float(np.clip(r2, 0, 1) * np.clip(1 - (cv if np.isfinite(cv) else 1.0) / 0.25, 0, 1))
    return {"r2": r2, "period_cv": cv, "confidence": conf, "cycles": int(max(len(c) - 1, 0))}

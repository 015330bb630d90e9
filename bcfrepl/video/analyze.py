"""Overhead footage -> Midline -> tail beat, speed, heading, wavelengths, amplitude (Sec. 5.1 - 5.2, Fig. 6).

:func:`analyze_video` reads a clip frame by frame (OpenCV; any container OpenCV's FFmpeg
reads, any size and frame rate), tracks the robot (:mod:`bcfrepl.video.track`), maps the
tracked midline to the pool frame (:mod:`bcfrepl.video.calib`) and builds one
:class:`bcfrepl.analysis.kinematics.Midline` (pool frame, metres: the kinematics module's
unit) at the robot's own stations, nose, joints and fin tip, the points the simulation's
ground truth uses (the body wavelength, a line fitted to phase against arclength, depends
on where the body is sampled). :func:`midline_metrics` turns that Midline into numbers with the *same* functions
the simulation uses (``track_wavelength``, ``body_wavelength``, ``tail_beat_frequency``,
``tail_beat_amplitude_cm``, ``forward_speed_cm_s``), so footage and simulation compare
number for number; the spread of each quantity is its standard deviation over the tail-beat
cycles of the clip.

On the thrust mount (Fig. 6a) the head does not travel: the result says ``on_mount`` and
the fin-track wavelength, a property of swimming, is null; body wavelength, amplitude and
the fin trajectory (the overlay) remain.

Bad input ends with a one-line :class:`~bcfrepl.errors.UsageError` naming the problem:
not a video, no frames, no robot in view. A truncated file is analysed up to the cut with
a one-line warning saying where the container was cut (:func:`bcfrepl.video.io.container_cut`)
and how many frames were used; an mp4/mov cut before its index (the index written last, as
OpenCV and most cameras do), which no frame can be read from, is a one-line error saying so.
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

# FFmpeg's own log lines (e.g. "[mjpeg @ 0x...] overread 8" on a cut file) would break the
# one-line error contract; our messages say what went wrong instead.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from ..analysis import kinematics as kin  # noqa: E402
from ..errors import UsageError  # noqa: E402

PAPER_RATIOS = {"sim": (0.5, 0.6), "hardware": (0.54, 0.6)}  #: Sec. 5.1 / 5.2: lambda1/lambda2, lambda2/lambda3
PAPER_TRACK_WAVELENGTH_CM = {"sim": (12.2, 24.5, 38.0), "hardware": (13.0, 24.0, 40.0)}


# ---------------------------------------------------------------------------------------
# Midline -> numbers (shared with the synthetic ground truth)
# ---------------------------------------------------------------------------------------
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
        per_cycle["amp"].append(kin.tail_beat_amplitude_cm(w))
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
        "amplitude_cm": kin.tail_beat_amplitude_cm(m),
        "amplitude_cm_std": _spread(per_cycle["amp"]),
        "cycles": int(max(len(c) - 1, 0)),
        "on_mount": on_mount,
        "displacement_cm": disp_cm,
        "duration_s": float(t[-1] - t[0]),
        "body_length_cm": body_len_cm,
    }
    return out


# ---------------------------------------------------------------------------------------
# reading footage
# ---------------------------------------------------------------------------------------
class VideoSource:
    """Frames of a clip with one-line errors for files that are not usable footage."""

    def __init__(self, path, fps: float | None = None):
        import cv2
        self.path = p = Path(path)
        if not p.exists():
            raise UsageError(f"{p}: no such file")
        if p.is_dir():
            raise UsageError(f"{p}: is a directory, not a video")
        if p.stat().st_size == 0:
            raise UsageError(f"{p}: empty file (0 bytes), no frames")
        from .io import mp4_has_index
        cap = cv2.VideoCapture(str(p), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            if mp4_has_index(p) is False:
                raise UsageError(f"{p}: truncated mp4/mov without its index: the writer puts the index (moov box) at "
                                 "the end and the file was cut before it, so no frame can be located; repair it "
                                 "with untrunc and an intact clip from the same camera, and record fragmented "
                                 "MP4 or MKV to survive a cut (see bcfrepl/video/README.md)")
            raise UsageError(f"{p}: not a video (OpenCV/FFmpeg cannot decode it)")
        ok, first = cap.read()
        if not ok or first is None:
            cap.release()
            raise UsageError(f"{p}: a video container with no readable frames")
        self.cap = cap
        self.first = first
        self.height, self.width = first.shape[:2]
        self.declared_frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        f = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if fps is not None:
            f = float(fps)
        if not (0 < f < 1000):
            raise UsageError(f"{p}: the frame rate is unknown ({f}); give --fps")
        self.fps = f

    def frames(self):
        """Yield (index, frame) from the first frame on."""
        yield 0, self.first
        i = 1
        while True:
            ok, fr = self.cap.read()
            if not ok or fr is None:
                break
            yield i, fr
            i += 1
        self.frames_read = i

    def close(self):
        self.cap.release()


# ---------------------------------------------------------------------------------------
# tracking a clip
# ---------------------------------------------------------------------------------------
def _resample(poly_m: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """Polyline (K, 2) -> n points equally spaced in arclength, and its length."""
    seg = np.linalg.norm(np.diff(poly_m, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(s[-1])
    q = np.linspace(0.0, L, n)
    return np.stack([np.interp(q, s, poly_m[:, 0]), np.interp(q, s, poly_m[:, 1])], 1), L


def _resample_to(poly_m: np.ndarray, length_m: float, n: int) -> np.ndarray:
    """n points at arclengths 0..length_m along a polyline (clamped at its end)."""
    seg = np.linalg.norm(np.diff(poly_m, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0.0, length_m, n)
    return np.stack([np.interp(q, s, poly_m[:, 0]), np.interp(q, s, poly_m[:, 1])], 1)


def _resample_at(poly_m: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Points at fractions ``frac`` (0..1) of a polyline's length."""
    seg = np.linalg.norm(np.diff(poly_m, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.asarray(frac) * s[-1]
    return np.stack([np.interp(q, s, poly_m[:, 0]), np.interp(q, s, poly_m[:, 1])], 1)


def _resample_to_at(poly_m: np.ndarray, at_m: np.ndarray) -> np.ndarray:
    """Points at arclengths ``at_m`` along a polyline (clamped at its end)."""
    seg = np.linalg.norm(np.diff(poly_m, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return np.stack([np.interp(at_m, s, poly_m[:, 0]), np.interp(at_m, s, poly_m[:, 1])], 1)


def _along(points: np.ndarray, s_m: np.ndarray, at_m: float) -> np.ndarray:
    """Point at arclength ``at_m`` of a resampled midline (points at arclengths s_m)."""
    return np.array([np.interp(at_m, s_m, points[:, 0]), np.interp(at_m, s_m, points[:, 1])])


def analyze_video(path, calibration=None, *, head_length_cm: float | None = None, fin_chord_cm: float | None = None,
                  n_points: int = 25,
                  markers: str = "auto", overlay=None, fps: float | None = None, progress: bool | None = None,
                  max_frames: int | None = None, track: dict | None = None) -> dict:
    """Track a clip and return its metrics (see the module doc); ``result['midline']`` is the
    :class:`~bcfrepl.analysis.kinematics.Midline` (pool frame, metres) that fed them.

    ``calibration``: a :class:`~bcfrepl.video.calib.Calibration`, a calibration file, or None
    to use the clip's sidecar ``CLIP.json`` (as written by ``bcfrepl video synth``).
    ``head_length_cm`` (where the body wave starts, and the head centre without a marker)
    and ``fin_chord_cm`` (the fin beyond the silhouette, without a fin marker) default to
    the robot of the 'default' parameter set (12 cm, 7 cm).
    """
    from tqdm.auto import tqdm

    from .calib import Calibration
    from .track import Tracker, TrackConfig
    if markers not in ("auto", "off"):
        raise UsageError(f"--markers: must be 'auto' or 'off', got {markers!r}")
    from ..params import load_params
    dp = load_params("default")
    if head_length_cm is None:
        head_length_cm = 200 * dp.head_semi_axes_m[0]
    if fin_chord_cm is None:
        fin_chord_cm = 100 * dp.fin_chord_m
    last_link_cm = 100 * dp.last_link_length_m
    # the robot's stations along the straight body: nose, joints, fin tip (as bcfrepl.model.midline_arclength_m)
    stations_cm = [0.0] + [head_length_cm + k * 100 * dp.joint_spacing_m for k in range(dp.n_joints)]
    stations_cm.append(stations_cm[-1] + last_link_cm + fin_chord_cm)
    src = VideoSource(path, fps)
    cal_source = None
    first_frames = [src.first]
    if calibration is None:
        side = Path(path).with_suffix(".json")
        if side.is_file():
            calibration = Calibration.load(side, first_frames)
            cal_source = f"sidecar {side.name}: {calibration.source}"
        else:
            src.close()
            raise UsageError(f"{path}: no calibration: give --scale CM_PER_PX or --calib FILE "
                             f"(or put {side.name} beside the clip)")
    elif not isinstance(calibration, Calibration):
        calibration = Calibration.load(calibration, first_frames)
    cal_source = cal_source or calibration.source
    try:
        tracker = Tracker(src.first, TrackConfig(markers=markers, **(track or {})))
    except ValueError as e:
        src.close()
        raise UsageError(f"{path}: no robot can be found: {e}") from None

    writer = None
    if overlay is not None:
        from .io import ClipWriter
        try:
            writer = ClipWriter(overlay, src.fps, (src.width, src.height))
        except UsageError as e:
            src.close()
            raise UsageError(f"--overlay: {e}") from None
    total = src.declared_frames or None
    if max_frames is not None and total:
        total = min(total, max_frames)
    bar = tqdm(total=total, desc=Path(path).name, unit="frame", disable=progress is False if progress is not None else None,
               leave=False)
    times, polys, heads, n_head_m, n_fin_m, fin_seen = [], [], [], 0, 0, []
    fin_track_px: list = []
    n_frames = 0
    try:
        for i, frame in src.frames():
            if max_frames is not None and i >= max_frames:
                break
            n_frames += 1
            res = tracker.track(frame)
            if res is not None:
                times.append(i / src.fps)
                polys.append(calibration.to_cm(res.midline_px) / 100.0)
                heads.append(calibration.to_cm(res.head_px) / 100.0 if res.head_marker else np.array([np.nan, np.nan]))
                n_head_m += res.head_marker
                n_fin_m += res.fin_marker
                fin_seen.append(res.fin_marker)
                fin_track_px.append(res.midline_px[-1])
            if writer is not None:
                writer.write(_draw_overlay(frame, res, fin_track_px, i / src.fps))
            bar.update(1)
    finally:
        bar.close()
        src.close()
        if writer is not None:
            writer.close()
    read = getattr(src, "frames_read", n_frames)
    warn = None
    if max_frames is None:
        from .io import container_cut
        cut = container_cut(path)
        short = bool(src.declared_frames) and read < src.declared_frames - 1
        if cut is not None or short:
            where = f"the file ends at byte {cut.file_bytes} {cut.where}" if cut is not None else "the file ends early"
            of = f" of the {src.declared_frames} the container declares" if short else ""
            warn = f"{path}: truncated: {where}; analysed up to the cut: {read} frames ({read / src.fps:.2f} s){of}"
            print(f"warning: {warn}", file=sys.stderr)
    if len(times) == 0:
        raise UsageError(f"{path}: no robot found in any of {n_frames} frames")
    if len(times) < max(8, 0.5 * n_frames):
        raise UsageError(f"{path}: the robot was found in only {len(times)} of {n_frames} frames")

    # midline. Each frame's tracked polyline is resampled densely (``n_points``); the
    # Midline handed to the metrics holds the robot's own stations (nose, joints, fin tip at
    # the arclengths of the straight body, ``bcfrepl.model.midline_arclength_m``), the
    # points the simulation's ground truth uses. The body wavelength is a line fitted to the
    # phase against arclength: it depends on where the body is sampled (the phase is not
    # linear along a chain of rigid links), so footage and simulation must sample the same
    # points. With the fin-tip marker the polyline ends at the fin tip in every frame: the
    # stations are taken at their fraction of its length. Without it the silhouette's far
    # end wanders (the upright fin shows, edge-on or in perspective, in some frames and not
    # in others): the polyline is cut at the 10th percentile of the lengths, a point the
    # body reaches in (nearly) every frame, and the fin tip is extrapolated (below).
    fin_tip = n_fin_m >= 0.5 * len(times)
    if fin_tip:  # the frames where the fin marker was hidden (a glint, blur) are left out
        keep = np.nonzero(fin_seen)[0]
        times = [times[i] for i in keep]
        polys = [polys[i] for i in keep]
        heads = [heads[i] for i in keep]
    lens = np.array([float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) for p in polys])
    st_m = np.array(stations_cm) / 100.0
    body_m = st_m[-1]
    if fin_tip:
        L = float(np.median(lens))
        pts = np.array([_resample(p, n_points)[0] for p in polys])
        s_m = np.linspace(0.0, L, n_points)
        # each frame's stations at their fraction of that frame's polyline
        st_pts = np.array([_resample_at(p, st_m / body_m) for p in polys])
    else:
        L = float(np.percentile(lens, 10))
        jN = st_m[-2]  # the last joint; the last link and the rigid fin run straight from it
        if L < jN + 0.5 * last_link_cm / 100.0:
            raise UsageError(f"{path}: the silhouette is {100 * L:.1f} cm long in 10 % of the frames, shorter "
                             f"than the body up to the middle of the last link ({100 * jN + 0.5 * last_link_cm:.1f} cm): "
                             "the fin tip cannot be extrapolated; check --calib/--scale or film with a fin marker")
        pts = np.array([_resample_to(p, L, n_points) for p in polys])
        s_m = np.linspace(0.0, L, n_points)
        st_pts = np.array([_resample_to_at(p, st_m[:-1]) for p in polys])
        # the fin tip: the rigid fin continues the last link straight. The last link's axis is
        # fitted (principal axis) to the midline over the link's interior, from 30 % of its
        # length behind the last joint (the midline rounds the joint's bend) to the
        # silhouette's cut; the tip lies on it, ``last link + fin chord`` behind the joint.
        a_m = jN + 0.3 * last_link_cm / 100.0
        b_m = min(L, jN + last_link_cm / 100.0)
        q = np.linspace(a_m, b_m, 9)
        seg = np.array([_resample_to_at(p, q) for p in polys])  # (T, 9, 2)
        cen = seg.mean(axis=1)
        c = seg - cen[:, None]
        w, v = np.linalg.eigh(np.einsum("tki,tkj->tij", c, c))
        tan = v[:, :, 1]
        tan *= np.sign(np.einsum("ti,ti->t", tan, seg[:, -1] - seg[:, 0]))[:, None]
        tip = cen + tan * (body_m - q.mean())
        st_pts = np.concatenate([st_pts, tip[:, None]], axis=1)
    hl = head_length_cm / 100.0
    heads = np.array(heads)
    est = np.array([_along(p, s_m, hl / 2) for p in pts])
    head_xy = np.where(np.isfinite(heads), heads, est)
    rear = np.array([_along(p, s_m, hl) for p in pts])
    d = pts[:, 0] - rear
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    pts, s_m = st_pts, st_m
    ml = kin.Midline(np.array(times), pts, s_m, head_xy)
    try:
        out = midline_metrics(ml, heading, head_length_cm)
    except ValueError as e:
        raise UsageError(f"{path}: {e}") from None
    out.update({
        "frames_used": len(times), "frames_read": int(n_frames), "frames_declared": src.declared_frames,
        "fps": src.fps, "width_px": src.width, "height_px": src.height,
        "head_marker_frames": int(n_head_m), "fin_marker_frames": int(n_fin_m),
        "tail_point": "fin-tip marker" if fin_tip else
        f"fin tip extrapolated: the last link's axis (fitted up to the silhouette's end reached in 90 % of "
        f"frames) + {fin_chord_cm:g} cm rigid fin",
        "calibration": cal_source, "head_length_cm": head_length_cm, "truncated": warn is not None,
        "warning": warn, "video": str(path),
    })
    out["midline"] = ml
    return out


def _draw_overlay(frame, res, fin_track_px, t_s):
    import cv2
    img = frame.copy()
    if len(fin_track_px) >= 2:
        cv2.polylines(img, [np.round(np.array(fin_track_px) * 4).astype(np.int32)], False, (0, 230, 255), 1,
                      cv2.LINE_AA, shift=2)
    if res is not None:
        cv2.polylines(img, [np.round(res.midline_px * 4).astype(np.int32)], False, (0, 255, 0), 2, cv2.LINE_AA, shift=2)
        for p in res.midline_px:
            cv2.circle(img, tuple(int(v) for v in np.round(p)), 2, (255, 255, 255), -1)
        hp = res.head_px if res.head_marker else res.midline_px[0]
        cv2.circle(img, tuple(int(v) for v in np.round(hp)), 7, (0, 0, 255), 2)
        cv2.circle(img, tuple(int(v) for v in np.round(res.midline_px[-1])), 6, (0, 230, 255), 2)
        label = f"t = {t_s:6.2f} s   head {'marker' if res.head_marker else 'silhouette'}   fin {'marker' if res.fin_marker else 'silhouette'}"
    else:
        label = f"t = {t_s:6.2f} s   robot not found"
    cv2.putText(img, label, (12, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
    cv2.putText(img, "green: midline  red: head  yellow: fin track", (12, 56), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                (255, 255, 255), 1, cv2.LINE_AA)
    return img


def public(result: dict) -> dict:
    """The JSON-serialisable part of an analysis result (no Midline), NaN -> None."""
    out = {}
    for k, v in result.items():
        if k == "midline":
            continue
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out


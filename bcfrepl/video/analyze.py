"""Overhead footage -> Midline -> tail beat, speed, wavelengths, amplitude, tail angle, bouts (Sec. 5.1 - 5.2).

:func:`analyze_video` reads a clip frame by frame (:class:`~bcfrepl.video.source.VideoSource`:
any container OpenCV's FFmpeg reads, any size, any frame rate to 10,000 fps), tracks the
swimmer (:mod:`bcfrepl.video.track`), maps the tracked centre line to the pool frame
(:mod:`bcfrepl.video.pool_homography`) and builds one
:class:`bcfrepl.analysis.kinematics.Midline` (pool frame, metres: the kinematics module's
unit) in one of the body modes of :mod:`bcfrepl.video.body` (``continuous``: the
silhouette's centre line, nothing assumed of the body; ``stations``: our robot's nose,
joints and fin tip; ``auto`` picks). :func:`~bcfrepl.video.metrics.midline_metrics` turns
that Midline into numbers with the *same* functions the simulation uses, so footage and
simulation compare number for number; the spread of each quantity is its standard
deviation over the tail-beat cycles of the clip. :func:`~bcfrepl.video.metrics.cycle_quality`
says how periodic the fin tip's motion is; below a confidence, or with no whole cycle in
view, a quantity is null with its reason.

Per frame the result also holds the **tail angle** (:mod:`bcfrepl.video.bouts`: the tail's
last segment against the head's axis), and from it the **bouts** (rest told from swimming;
per bout its start, end, tail-beat frequency, amplitude, distance and speed) and the
**bends** (a C-start or a turn: one strong bend and its return). Where the swimmer rests
part of the clip, the whole-clip tail-beat numbers are null (the bouts carry them).

On the thrust mount (Fig. 6a) the head does not travel: the result says ``on_mount`` and
the fin-track wavelength, a property of swimming, is null; body wavelength, amplitude and
the fin trajectory (the overlay) remain.

Bad input ends with a one-line :class:`~bcfrepl.errors.UsageError` naming the problem:
not a video, no frames, no swimmer in view, a frame rate out of range. A truncated file is
analysed up to the cut with a one-line warning saying where the container was cut
(:func:`bcfrepl.video.containers.container_cut`) and how many frames were used; an mp4/mov
cut before its index, which no frame can be read from, is a one-line error saying so.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import paper
from ..analysis import kinematics as kin
from ..errors import UsageError
from ..params import RobotParams
from . import body as _bd
from .body import BODY_MODES, CONTINUOUS_HEAD_FRACTION, STEPPED_OUTLINE_RATIO  # noqa: F401 (the package's names)
from .metrics import cycle_quality, first_body_point, midline_metrics, smooth_heading  # noqa: F401
from .report import public  # noqa: F401
from .source import MAX_FPS, VideoSource  # noqa: F401

#: Sec. 5.1 / 5.2: lambda1/lambda2, lambda2/lambda3 (read from :mod:`bcfrepl.paper`)
PAPER_RATIOS = {
    "sim": (paper.SIM_RATIO_ANG_SUB, paper.SIM_RATIO_SUB_CAR),
    "hardware": (paper.HW_RATIO_ANG_SUB, paper.HW_RATIO_SUB_CAR),
}

PAPER_TRACK_WAVELENGTH_CM = {
    "sim": tuple(paper.SIM_TRACK_WAVELENGTH_CM.values()),
    "hardware": tuple(paper.HW_TRACK_WAVELENGTH_CM.values()),
}

#: the clip is refused when the swimmer is found in fewer than this share of its frames
MIN_TRACKED_SHARE = 0.5

#: the swimmer is refused as not swimming when nothing of it moves by this share of its length
MIN_MOTION_L = 0.02

#: frames held in memory to learn the background from (those of the first LEARN_SECONDS)
LEARN_BUFFER_FRAMES = 120
#: ``--body auto`` is taken as the stations mode while tracking (the continuous centre line is
#: then not computed) when the first EARLY_PROFILES outlines are stepped by EARLY_MARGIN x the
#: ratio; should the whole clip say otherwise, it is tracked again with the centre lines
EARLY_PROFILES = 15
EARLY_MARGIN = 1.15


@dataclass(frozen=True)
class AnalyzeOptions:
    """How :func:`analyze_video` reads a clip (the ``bcfrepl video analyze`` options).

    Body: ``body`` auto | continuous | stations (:mod:`bcfrepl.video.body`); ``body_length_cm``
    (nose to fin tip; measured when None), ``head_length_cm`` (where the body wave starts, the
    head centre without a marker), ``fin_length_cm`` (the fin beyond the silhouette in the
    stations mode without a fin marker; ``fin_chord_cm`` is its older name), ``n_points``
    along the continuous centre line. Defaults: the robot of ``params`` in the stations mode;
    in the continuous mode the body length is measured and the head is
    :data:`~bcfrepl.video.body.CONTINUOUS_HEAD_FRACTION` of it.

    Footage: ``fps`` (the capture rate, overriding the container's; up to
    :data:`~bcfrepl.video.source.MAX_FPS`), ``max_frames``, ``overlay`` (a video file to write
    the detections to), ``progress`` (a bar; None: when interactive).

    Segmentation (:mod:`bcfrepl.video.background`): ``segment`` auto | chroma | luma,
    ``polarity`` auto | dark | light, ``roi`` a polygon [(u, v), ...] in pixels and/or ``mask``
    an image file (the swimmer is searched inside only), ``pick`` 'largest' or a pixel (u, v),
    ``markers`` (:func:`bcfrepl.video.track.parse_markers`), ``track`` a dict of
    :class:`~bcfrepl.video.track.TrackConfig` fields.

    ``min_confidence``: the cycle confidence below which the cycle-based quantities are null;
    ``flow_speed_cm_s``: a flow tank's flow (speed and fin track in the water's frame).
    """

    body: str = "auto"
    body_length_cm: float | None = None
    head_length_cm: float | None = None
    fin_length_cm: float | None = None
    fin_chord_cm: float | None = None
    n_points: int = 25
    markers: str = "auto"
    overlay: object = None
    fps: float | None = None
    progress: bool | None = None
    max_frames: int | None = None
    track: dict | None = None
    min_confidence: float = 0.5
    segment: str = "auto"
    polarity: str = "auto"
    roi: object = None
    mask: object = None
    pick: object = "largest"
    flow_speed_cm_s: float | None = None


def analyze_video(path, calibration=None, *, params: RobotParams, options: AnalyzeOptions | None = None, **kw) -> dict:
    """Track a clip and return its metrics (see the module doc); ``result['midline']`` is the
    :class:`~bcfrepl.analysis.kinematics.Midline` (pool frame, metres) that fed them.

    ``calibration``: a :class:`~bcfrepl.video.pool_homography.Calibration`, a calibration file,
    or None to use the clip's sidecar ``CLIP.json`` (as written by ``bcfrepl video synth``);
    without either every length is in pixels (``length_unit`` 'px', the keys ``*_px``; the
    body-length-relative values ``*_L`` in both).

    ``params``: the robot (:class:`~bcfrepl.params.RobotParams`) whose head, joints, last link
    and fin the stations mode uses, resolved by the caller.

    ``options``: an :class:`AnalyzeOptions`; keyword arguments are its fields, given alone or
    replacing those of ``options``.

    A quantity that cannot be measured is NaN (null in JSON) with its reason in
    ``result['null_reasons']``.

    The steps, in order: :func:`_check_options` (a one-line error for each bad option),
    :func:`~bcfrepl.video.body._robot_geometry`, :func:`_open_clip` (the clip and its
    calibration), :func:`_start_tracker` (the background and the swimmer's size learned from
    the first frames), :func:`_track_frames` (every frame tracked, the overlay written),
    :func:`_truncation_warning`, :func:`_frame_times`, the body's points
    (:mod:`bcfrepl.video.body`), :func:`_check_it_swims`, :func:`_water_frame`,
    :func:`~bcfrepl.video.metrics.midline_metrics`, the tail angle, bouts and bends
    (:func:`bcfrepl.video.bouts.tail_angle_and_bouts`), the nulls with their reasons and the
    result's other keys (:mod:`bcfrepl.video.report`).
    """
    from .bouts import tail_angle_and_bouts
    from .report import _null_quantities, _report, _to_px_keys, null_for_bouts

    opt = dataclasses.replace(options, **kw) if options is not None else AnalyzeOptions(**kw)
    mk, fin_length_cm = _check_options(path, calibration, opt)
    geo = _bd._robot_geometry(params, opt.head_length_cm, fin_length_cm)
    clip = _open_clip(path, opt.fps, calibration)
    tracker, first, rest = _start_tracker(path, clip.src, mk, opt)
    tr = _track_frames(path, clip, tracker, first, rest, opt)
    warn = _truncation_warning(path, clip.src, tr.n_frames, opt.max_frames)
    times, time_source, eff_fps = _frame_times(path, clip.src, tr)
    bd = _bd._choose_body_mode(opt.body, tr.profiles)
    bd.thin = tracker.thin
    # each tracked midline's length (the stations mode's, used twice)
    poly_lens = _bd._lengths_m(tr.polys) if bd.mode == "stations" else None
    _bd._not_the_robot(bd, tr.polys, geo, clip.length_unit, poly_lens)
    if bd.mode == "continuous" and tr.centre_skipped:  # the early guess was wrong: again, with the centre lines
        clip = _open_clip(path, opt.fps, calibration)
        tracker, first, rest = _start_tracker(path, clip.src, mk, opt)
        tr = _track_frames(path, clip, tracker, first, rest, opt, force_centre=True)
        times, time_source, eff_fps = _frame_times(path, clip.src, tr)
    times, polys, heads = _bd._centre_lines(bd, tr, times)
    if bd.mode == "stations":  # (the midlines kept by _centre_lines: those with the fin marker, when it is used)
        lens = poly_lens[np.nonzero(tr.fin_seen)[0]] if bd.fin_tip and poly_lens is not None else poly_lens
        _bd._station_points(path, bd, polys, geo, opt.n_points, opt.body_length_cm, opt.head_length_cm, lens)
    else:
        _bd._continuous_points(bd, polys, times, eff_fps, opt.n_points, opt.body_length_cm, opt.head_length_cm)
    head_xy, heading = _bd._head_and_heading(bd, heads, opt.n_points)
    st_pts, head_xy, heading, times, resampled = _bd._uniform_times(time_source, times, bd.st_pts, head_xy, heading)
    _check_it_swims(path, st_pts, bd.st_m, clip.length_unit)
    axis_heading = heading  # the head's own axis, frame by frame (the tail angle's reference)
    st_pts, head_xy, flow_note = _water_frame(opt.flow_speed_cm_s, times, st_pts, head_xy)
    ml = kin.Midline(np.array(times), st_pts, bd.st_m, head_xy)
    if bd.mode == "continuous":
        # speed along the path: the head's yaw oscillation taken off the heading (a swimmer's
        # speed is its progress along its path). The stations mode keeps the instantaneous
        # heading, as the simulation's ground truth defines the robot's speed.
        heading = smooth_heading(heading, ml.time_s, kin.tail_beat_frequency(ml))
    try:
        out = midline_metrics(ml, heading, bd.head_length_cm)
    except ValueError as e:
        raise UsageError(f"{path}: {e}") from None
    q = cycle_quality(ml, out["tail_beat_hz"])
    null_reasons, holds_station = _null_quantities(
        out, q, bd, opt.min_confidence, opt.flow_speed_cm_s, clip.length_unit
    )
    used = [tr.frame_idx[i] for i in np.nonzero(tr.fin_seen)[0]] if bd.fin_tip else list(tr.frame_idx)
    frames = used if resampled is None and len(used) == len(ml.time_s) else None  # the clip's frame of each sample
    ta = tail_angle_and_bouts(ml, axis_heading, frames, bd.head_length_cm)
    null_for_bouts(out, null_reasons, ta)
    out.update(ta)
    out.update(_report(
        path, clip, tracker, tr, bd, geo, mk, q, opt.pick, warn, frames_used=len(times), time_source=time_source,
        resampled=resampled, holds_station=holds_station, flow_speed_cm_s=opt.flow_speed_cm_s, flow_note=flow_note,
        null_reasons=null_reasons,
    ))  # fmt: skip
    if clip.length_unit == "px":
        out = _to_px_keys(out)
    out["midline"] = ml
    return out


def _check_options(path, calibration, opt: AnalyzeOptions) -> tuple[dict, float | None]:
    """A one-line :class:`UsageError` for the first bad option; returns the parsed markers and
    the fin length (``fin_chord_cm``, its older name, when it is not given)."""
    from .background import METHODS, POLARITIES
    from .track import parse_markers

    if opt.body not in BODY_MODES:
        raise UsageError(f"--body: must be one of {', '.join(BODY_MODES)}, got {opt.body!r}")
    try:
        mk = parse_markers(opt.markers)
    except ValueError as e:
        raise UsageError(f"--markers: {e}") from None
    for name, v in (
        ("--body-length-cm", opt.body_length_cm),
        ("--head-length-cm", opt.head_length_cm),
        ("--fin-length-cm", opt.fin_length_cm),
    ):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name}: must be a length in cm > 0, got {v}")
    fin_length_cm = opt.fin_length_cm if opt.fin_length_cm is not None else opt.fin_chord_cm
    flow = opt.flow_speed_cm_s
    if flow is not None and not (math.isfinite(flow) and flow >= 0):
        raise UsageError(f"--flow-speed-cm-s: must be a speed in cm/s >= 0, got {flow}")
    if opt.fps is not None and not (math.isfinite(opt.fps) and 0 < opt.fps <= MAX_FPS):
        raise UsageError(f"--fps: must be a frame rate in fps, > 0 and <= {MAX_FPS:g}, got {opt.fps!r}")
    if opt.segment not in METHODS:
        raise UsageError(f"--segment: must be one of {', '.join(METHODS)}, got {opt.segment!r}")
    if opt.polarity not in POLARITIES:
        raise UsageError(f"--polarity: must be one of {', '.join(POLARITIES)}, got {opt.polarity!r}")
    pick = opt.pick
    if not (pick == "largest" or (np.ndim(pick) == 1 and len(pick) == 2 and np.all(np.isfinite(pick)))):
        raise UsageError(f"--pick: 'largest' or a pixel U,V, got {pick!r}")
    if flow and calibration is None and not Path(path).with_suffix(".json").is_file():
        raise UsageError("--flow-speed-cm-s: needs a scale (--scale or --calib) to combine cm/s with the clip's pixels")
    return mk, fin_length_cm


@dataclass
class _Clip:
    src: VideoSource
    calibration: object  #: a :class:`~bcfrepl.video.pool_homography.Calibration`
    source: str  #: where the calibration came from (the result's ``calibration``)
    length_unit: str  #: 'cm', or 'px' without any scale


def _open_clip(path, fps, calibration) -> _Clip:
    """The clip and its calibration: the one given, else the sidecar ``CLIP.json``, else 1 px
    per unit (every length in pixels)."""
    from .pool_homography import Calibration

    src = VideoSource(path, fps)
    cal_source = None
    first_frames = [src.first]
    length_unit = "cm"
    if calibration is None:
        side = Path(path).with_suffix(".json")
        if side.is_file():
            calibration = Calibration.load(side, first_frames)
            cal_source = f"sidecar {side.name}: {calibration.source}"
        else:  # no scale: every length in pixels
            calibration = Calibration.from_scale(1.0)
            cal_source = "none: no --scale, --calib or sidecar, so every length is in pixels"
            length_unit = "px"
    elif not isinstance(calibration, Calibration):
        calibration = Calibration.load(calibration, first_frames)
    return _Clip(src, calibration, cal_source or calibration.source, length_unit)


def _start_tracker(path, src, mk, opt: AnalyzeOptions):
    """The first frames, held to learn the background from (then tracked like the rest), and
    the tracker. Returns (tracker, those frames as [(index, frame), ...], the clip's other
    frames still to be read)."""
    from .background import LEARN_FRAMES, LEARN_SECONDS, Background, BackgroundConfig, region_mask
    from .track import TrackConfig, Tracker

    track, max_frames, pick = opt.track, opt.max_frames, opt.pick
    n_learn = max(2, int(round(LEARN_SECONDS * src.fps)))
    n_hold = min(n_learn, LEARN_BUFFER_FRAMES, max_frames if max_frames is not None else n_learn)
    frames_iter = src.frames(hold=n_hold)
    buffered = []
    for i, frame in frames_iter:
        buffered.append((i, frame))
        if len(buffered) >= min(n_learn, LEARN_BUFFER_FRAMES) or (
            max_frames is not None and len(buffered) >= max_frames
        ):
            break
    step = max(1, len(buffered) // LEARN_FRAMES)
    try:
        region = region_mask((src.height, src.width), opt.roi, opt.mask)
    except ValueError as e:
        src.close()
        raise UsageError(f"--roi/--mask: {e}") from None
    try:
        bg = Background(
            [f for _, f in buffered[::step]][:LEARN_FRAMES],
            BackgroundConfig(
                method=opt.segment, polarity=opt.polarity, water_fraction=(track or {}).get("water_fraction", 0.4)
            ),
            region,
        )
        cfg = {k: v for k, v in mk.items() if k != "description"}
        cfg["pick"] = pick if pick == "largest" else tuple(float(v) for v in pick)
        tracker = Tracker(src.first, TrackConfig(**cfg, **(track or {})), background=bg)
    except ValueError as e:
        src.close()
        raise UsageError(f"{path}: no swimmer can be found: {e}") from None
    return tracker, buffered, frames_iter


@dataclass
class _Tracked:
    """What :func:`_track_frames` gathers, per frame read or per frame the swimmer was found in."""

    frame_idx: list = field(default_factory=list)  #: per frame found: its index
    polys: list = field(default_factory=list)  #: its midline (stations), pool frame, m
    centres: list = field(default_factory=list)  #: its centre lines (tail's tip, fin marker), m; or None, None
    heads: list = field(default_factory=list)  #: its head marker (m) or NaN
    fin_seen: list = field(default_factory=list)  #: whether its fin marker was seen
    profiles: list = field(default_factory=list)  #: its width profile
    per_frame: list = field(default_factory=list)  #: per frame read: [head marker, fin marker, blobs]
    tracked: list = field(default_factory=list)  #: per frame read: found or not
    n_head_m: int = 0
    n_fin_m: int = 0
    n_frames: int = 0  #: frames read (up to max_frames)
    centre_skipped: bool = False  #: the continuous centre lines were not computed (stations certain)


def _stations_already(body: str, profiles: list) -> bool:
    """The stations mode is certain: given, or (``auto``) the first EARLY_PROFILES outlines
    are stepped by a margin (the continuous centre line, not needed then, is not computed)."""
    if body == "stations":
        return True
    if body != "auto" or len(profiles) != EARLY_PROFILES:
        return False
    return _bd._choose_body_mode("auto", profiles).peak_ratio >= EARLY_MARGIN * STEPPED_OUTLINE_RATIO


def _track_frames(path, clip: _Clip, tracker, first, rest, opt: AnalyzeOptions, force_centre=False) -> _Tracked:
    """Track every frame (the learning frames ``first``, then the ``rest``), mapping
    each detection to the pool frame; writes the overlay when asked."""
    from tqdm.auto import tqdm

    from .report import _draw_overlay as draw_overlay

    src, calibration = clip.src, clip.calibration
    overlay, progress, max_frames = opt.overlay, opt.progress, opt.max_frames
    writer = None
    if overlay is not None:
        from .containers import ClipWriter

        try:
            writer = ClipWriter(overlay, src.fps, (src.width, src.height))
        except UsageError as e:
            src.close()
            raise UsageError(f"--overlay: {e}") from None
    total = src.declared_frames or None
    if max_frames is not None and total:
        total = min(total, max_frames)
    bar = tqdm(
        total=total,
        desc=Path(path).name,
        unit="frame",
        disable=progress is False if progress is not None else None,
        leave=False,
    )
    tr = _Tracked()
    fin_track_px: list = []
    # ``--body auto``: the centre lines wait until the body mode is known (skipped for stations)
    tracker.defer_centre = opt.body == "auto" and not force_centre and tracker.need_centre
    pending: list = []  # (index in tr.centres, its detection's centre_later)

    def centres_now():
        for k, later in pending:
            c, cm = later()
            tr.centres[k] = (calibration.to_cm(c) / 100.0, None if cm is None else calibration.to_cm(cm) / 100.0)
        pending.clear()
        tracker.defer_centre = False

    def all_frames():
        yield from first
        first.clear()  # the learning frames are not kept once tracked
        yield from rest

    try:
        for i, frame in all_frames():
            if max_frames is not None and i >= max_frames:
                break
            tr.n_frames += 1
            res = tracker.track(frame)
            if tracker.need_centre and not force_centre and _stations_already(opt.body, tr.profiles):
                tracker.need_centre, tr.centre_skipped, tracker.defer_centre = False, True, False
                pending.clear()
            decided = tracker.defer_centre and len(tr.profiles) >= EARLY_PROFILES
            tr.tracked.append(res is not None)
            if res is not None:
                tr.frame_idx.append(i)
                tr.polys.append(calibration.to_cm(res.midline_px) / 100.0)
                if res.centre_later is not None and tracker.defer_centre:  # (not once stations are certain)
                    pending.append((len(tr.centres), res.centre_later))
                tr.centres.append(
                    (None, None)  # (stations certain: the centre lines are not used)
                    if tr.centre_skipped
                    else (
                        calibration.to_cm(res.centre_px) / 100.0,
                        None if res.centre_marker_px is None else calibration.to_cm(res.centre_marker_px) / 100.0,
                    )
                )
                tr.heads.append(
                    calibration.to_cm(res.head_px) / 100.0 if res.head_marker else np.array([np.nan, np.nan])
                )
                tr.n_head_m += res.head_marker
                tr.n_fin_m += res.fin_marker
                tr.fin_seen.append(res.fin_marker)
                fin_track_px.append(res.midline_px[-1])
                if res.width_profile is not None:
                    tr.profiles.append(res.width_profile)
                tr.per_frame.append([int(res.head_marker), int(res.fin_marker), int(res.blobs)])
            else:
                tr.per_frame.append([0, 0, 0])
            if decided:  # the continuous centre lines wanted after all: those waiting, now
                centres_now()
            if writer is not None:
                writer.write(draw_overlay(frame, res, fin_track_px, i / src.fps, clip.length_unit))
            bar.update(1)
        if pending:  # fewer outlines than the early guess needs: the centre lines of them all
            centres_now()
    finally:
        bar.close()
        src.close()
        if writer is not None:
            writer.close()
    return tr


def _truncation_warning(path, src: VideoSource, n_frames: int, max_frames) -> str | None:
    """A file cut short (by its container's structure, or fewer frames than it declares) is
    analysed up to the cut: the warning saying so (printed), else None."""
    read = getattr(src, "frames_read", n_frames)
    warn = None
    if max_frames is None:
        from .containers import container_cut

        cut = container_cut(path)
        short = bool(src.declared_frames) and read < src.declared_frames - 1
        if short and len(src.pts_ms) >= 2 and not src.fps_given:
            # a variable frame rate declares duration x nominal rate: short only if time ends early
            end_s = (src.pts_ms[-1] - src.pts_ms[0]) / 1000.0
            short = end_s < (src.declared_frames - 1) / src.fps - 1.5 / src.fps
        if cut is not None or short:
            where = f"the file ends at byte {cut.file_bytes} {cut.where}" if cut is not None else "the file ends early"
            of = f" of the {src.declared_frames} the container declares" if short else ""
            warn = f"{path}: truncated: {where}; analysed up to the cut: {read} frames ({read / src.fps:.2f} s){of}"
            print(f"warning: {warn}", file=sys.stderr)
    return warn


def _frame_times(path, src: VideoSource, tr: _Tracked) -> tuple[list, str, float]:
    """The times of the frames the swimmer was found in, where they come from, and the clip's
    effective frame rate; a one-line error when it was found in too few frames."""
    n_frames = tr.n_frames
    if len(tr.frame_idx) == 0:
        raise UsageError(f"{path}: no swimmer found in any of {n_frames} frames")
    if len(tr.frame_idx) < max(8, MIN_TRACKED_SHARE * n_frames):
        raise UsageError(
            f"{path}: the swimmer was found in only {len(tr.frame_idx)} of {n_frames} frames "
            f"(at least {MIN_TRACKED_SHARE:.0%} needed; see --roi, --mask, --pick, --segment, --polarity)"
        )
    frame_times, time_source = src.times_s(n_frames)
    times = [float(frame_times[i]) for i in tr.frame_idx]
    if len(times) >= 2 and not np.all(np.diff(times) > 0):
        raise UsageError(f"{path}: the frame times do not increase ({time_source}); give --fps")
    eff_fps = (len(frame_times) - 1) / (frame_times[-1] - frame_times[0]) if n_frames >= 2 else src.fps
    return times, time_source, eff_fps


def _check_it_swims(path, st_pts, st_m, length_unit: str) -> None:
    """Nothing swims when no point of the body moves by MIN_MOTION_L of its length (a stone,
    a toy): a one-line error."""
    motion = float(np.max(np.ptp(st_pts - st_pts.mean(axis=1, keepdims=True), axis=0)))
    travel = float(np.linalg.norm(st_pts[-1].mean(axis=0) - st_pts[0].mean(axis=0)))
    if max(motion, travel) < MIN_MOTION_L * st_m[-1]:
        raise UsageError(
            f"{path}: nothing swims: the only object found neither moves nor bends "
            f"(largest motion {100 * max(motion, travel):.2g} {length_unit}, body {100 * st_m[-1]:.3g} {length_unit})"
        )


def _water_frame(flow_speed_cm_s, times, st_pts, head_xy):
    """With a flow speed, the water's frame: every point moved downstream (against the
    heading) at the flow speed. Returns (points, head, the note for the result or None)."""
    if not flow_speed_cm_s:
        return st_pts, head_xy, None
    d0 = st_pts[:, 0] - st_pts[:, -1]
    u = np.mean(d0 / np.maximum(np.linalg.norm(d0, axis=1, keepdims=True), 1e-12), axis=0)
    u /= max(np.linalg.norm(u), 1e-12)
    shift = (np.array(times) - times[0])[:, None] * (flow_speed_cm_s / 100.0) * u[None]
    note = f"--flow-speed-cm-s {flow_speed_cm_s:g}: speed and fin track in the water's frame"
    return st_pts + shift[:, None, :], head_xy + shift, note

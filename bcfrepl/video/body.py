"""The Midline's points from the tracked centre lines: the body mode, our robot's stations or a
continuous centre line, the head and the heading (:func:`bcfrepl.video.analyze.analyze_video`'s
middle steps).

* ``continuous``: the silhouette's centre line from the nose to the tail's tip found on the
  outline (fin included), resampled at equal arclength, its length measured or given; the
  points' paths cleaned in time (:func:`bcfrepl.video.metrics.clean_tracks`); nothing is
  assumed of the body;
* ``stations``: our robot's own stations, nose, joints and fin tip, the points the
  simulation's ground truth uses;

``auto`` picks ``stations`` when the outline has the robot's stepped head
(:data:`STEPPED_OUTLINE_RATIO`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from ..params import RobotParams
from .metrics import clean_tracks

BODY_MODES = ("auto", "continuous", "stations")


#: ``--body auto`` picks the robot's stations when the silhouette's widest in its front 35 %
#: is at least this many times its mean width over 40 - 65 % of the length: the BCFbot's head
#: is 2.5 - 3 times as wide as its links (6 and 5 cm against 2 cm), a fish tapers smoothly;
#: the value sits between the two as measured on the shipped sample and on the tuning set of
#: :mod:`bcfrepl.video.fishgen` (the tests check both sides: the sample, the held-out set)
STEPPED_OUTLINE_RATIO = 1.75


#: continuous mode: the head's share of the body length where no --head-length-cm is given
#: (an assumption of a fish's proportions, used for the heading and where the body wave's
#: phase fit starts; not our robot's geometry)
CONTINUOUS_HEAD_FRACTION = 0.2


def _arclengths(poly_m: np.ndarray) -> np.ndarray:
    """A polyline's (K, 2) arclength at each vertex (0 at the first)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly_m, axis=0), axis=1))])


def _points_along(poly_m: np.ndarray, at_m=None, *, frac=None, n: int | None = None, s=None) -> np.ndarray:
    """Points along a polyline (K, 2), linear between its vertices and clamped at its ends: at
    the arclengths ``at_m``, at the fractions ``frac`` (0..1) of its length, or ``n`` points
    equally spaced over its whole length (give one of the three). ``s``: its
    :func:`_arclengths` when already known."""
    if s is None:
        s = _arclengths(poly_m)
    if n is not None:
        q = np.linspace(0.0, s[-1], n)
    elif frac is not None:
        q = np.asarray(frac) * s[-1]
    else:
        q = at_m
    return np.stack([np.interp(q, s, poly_m[:, 0]), np.interp(q, s, poly_m[:, 1])], 1)


def _along(points: np.ndarray, s_m: np.ndarray, at_m: float) -> np.ndarray:
    """Point at arclength ``at_m`` of a resampled midline (points at arclengths s_m)."""
    return np.array([np.interp(at_m, s_m, points[:, 0]), np.interp(at_m, s_m, points[:, 1])])


@dataclass
class _Geometry:
    """The body's geometry the stations mode uses: the robot of the parameter set unless a
    head or fin length is given."""

    params: RobotParams  #: the parameter set (joints: ``n_joints``, ``joint_spacing_m``)
    robot_head_cm: float
    head_given: bool
    fin_length_cm: float
    fin_given: bool
    last_link_cm: float


def _robot_geometry(params: RobotParams, head_length_cm, fin_length_cm) -> _Geometry:
    """The parameter set's head, joints, last link and fin (the fin length as given when it is)."""
    fin_given = fin_length_cm is not None
    return _Geometry(
        params=params,
        robot_head_cm=200 * params.head_semi_axes_m[0],
        head_given=head_length_cm is not None,
        fin_length_cm=fin_length_cm if fin_given else 100 * params.fin_chord_m,
        fin_given=fin_given,
        last_link_cm=100 * params.last_link_length_m,
    )


@dataclass
class _Body:
    """The body mode and the Midline's points, filled step by step."""

    mode: str  #: 'stations' | 'continuous'
    mode_reason: str
    step_ratio: float  #: the outline's front-zone / mid-body width
    peak_ratio: float  #: the outline's front-third peak / mid-body width
    fin_tip: bool = False  #: the fin marker was seen in at least half the frames (those are used)
    head_end: str = ""
    thin: bool = False  #: a thin swimmer (the tracker's): its centre line was traced from the eyes
    st_pts: np.ndarray = None  #: (T, P, 2) the Midline's points, m
    st_m: np.ndarray = None  #: (P,) their arclengths, m
    pts: np.ndarray = None  #: stations: each frame's centre line resampled (T, n_points, 2)
    s_m: np.ndarray = None  #: stations: the arclengths of ``pts``
    body_length_cm: float = None
    length_source: str = ""
    measured_len_cm: float = None
    head_length_cm: float = None
    tail_point: str = ""
    n_filled: int = 0


def _choose_body_mode(body: str, profiles: list) -> _Body:
    """The body mode: our robot's stepped outline (a head three times as wide as the links)
    or a smoothly tapering body, from the median width profile (``auto``), or as given."""
    prof = np.median(np.array(profiles), axis=0) if profiles else None
    step_ratio = peak_ratio = float("nan")
    if prof is not None:
        K = len(prof)
        zone = lambda a, b: float(np.mean(prof[int(a * K) : max(int(b * K), int(a * K) + 1)]))  # noqa: E731
        step_ratio = zone(0.10, 0.35) / max(zone(0.40, 0.65), 1e-9)
        peak_ratio = float(np.max(prof[: max(int(0.35 * K), 1)])) / max(zone(0.40, 0.65), 1e-9)
    if body == "auto":
        mode = "stations" if peak_ratio >= STEPPED_OUTLINE_RATIO else "continuous"
        mode_reason = (
            f"auto: the silhouette's front-third peak / mid-body width ratio is {peak_ratio:.2f} "
            f"({'>=' if mode == 'stations' else '<'} {STEPPED_OUTLINE_RATIO}: "
            f"{'the robot' if mode == 'stations' else 'a tapering body'})"
        )
    else:
        mode, mode_reason = body, f"--body {body}"
    return _Body(mode, mode_reason, step_ratio, peak_ratio)


def _centre_lines(bd: _Body, tr, times: list) -> tuple[list, list, list]:
    """The frames used (those with the fin marker, when it is the clip's tail point), the line
    each gives (the stations' midline, or the continuous centre line) and which end is the
    head (``bd.head_end``). Returns (times, lines, head markers) of the frames used."""
    polys, centres, heads = tr.polys, tr.centres, tr.heads
    bd.fin_tip = fin_tip = tr.n_fin_m >= 0.5 * len(times)
    if fin_tip:  # the frames where the fin marker was hidden (a glint, blur) are left out
        keep = np.nonzero(tr.fin_seen)[0]
        times = [times[i] for i in keep]
        polys = [polys[i] for i in keep]
        centres = [centres[i] for i in keep]
        heads = [heads[i] for i in keep]
    bd.head_end = (
        "the head marker"
        if tr.n_head_m >= 0.5 * len(times)
        else "the wider front zone of the outline, kept from frame to frame"
    )
    if bd.mode == "continuous":  # ending at the fin marker only when it is the clip's tail point
        polys = [c[1] if fin_tip and c[1] is not None else c[0] for c in centres]
        if bd.thin:
            bd.head_end = (
                "the spot of highest contrast (a larva's eyes): a thin swimmer's centre line is traced from it"
            )
        elif tr.n_head_m < 0.5 * len(times) and not fin_tip:
            # without a head marker the widths chose the head; a swimmer leads with its head:
            # when the body travels more than half its length tail first, the widths chose wrong
            # (a wide fan-shaped fin), and every frame's centre line is turned round
            ax = np.mean([p[0] - p[-1] for p in polys], axis=0)
            mid = np.array([p[len(p) // 2] for p in polys])
            travel = mid[-1] - mid[0]
            L_med = float(np.median([np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)) for p in polys]))
            if travel @ ax < 0 and np.linalg.norm(travel) > 0.5 * L_med:
                polys = [p[::-1] for p in polys]
                heads = [np.array([np.nan, np.nan]) for _ in heads]
                bd.head_end = (
                    "the leading end: the outline's widths put the head at the end that trailed over "
                    f"{100 * np.linalg.norm(travel):.0f} cm of travel, so the ends were swapped"
                )
    return times, polys, heads


def _lengths_m(polys: list) -> np.ndarray:
    """Each polyline's length."""
    return np.array([float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) for p in polys])


def _station_points(
    path, bd: _Body, polys: list, geo: _Geometry, n_points, body_length_cm, head_length_cm, lens=None
) -> None:
    """The stations mode: the nose, the joints and the fin tip at the arclengths of the
    parameter set's straight body (scaled to a given body length); the fin tip is the fin
    marker's, or extrapolated along the last link's axis (fills ``bd``). ``lens``: the
    polylines' :func:`_lengths_m` when already known."""
    lens = _lengths_m(polys) if lens is None else lens
    bd.measured_len_cm = float(np.median(lens) * 100)
    dp, fin_length_cm, last_link_cm = geo.params, geo.fin_length_cm, geo.last_link_cm
    if head_length_cm is None:
        head_length_cm = geo.robot_head_cm
    # the robot's stations along the straight body: nose, joints, fin tip (as bcfrepl.model.midline_arclength_m)
    stations_cm = [0.0] + [head_length_cm + k * 100 * dp.joint_spacing_m for k in range(dp.n_joints)]
    stations_cm.append(stations_cm[-1] + last_link_cm + fin_length_cm)
    st_m = np.array(stations_cm) / 100.0
    if body_length_cm is not None:  # a given length scales the stations
        st_m = st_m * (body_length_cm / stations_cm[-1])
    body_m = st_m[-1]
    arc = [_arclengths(p) for p in polys]  # (each polyline's, once for the several points along it)
    if bd.fin_tip:
        L = float(np.median(lens))
        pts = np.array([_points_along(p, n=n_points, s=a) for p, a in zip(polys, arc)])
        s_m = np.linspace(0.0, L, n_points)
        # each frame's stations at their fraction of that frame's polyline
        st_pts = np.array([_points_along(p, frac=st_m / body_m, s=a) for p, a in zip(polys, arc)])
        tail_point = "fin-tip marker"
    else:
        L = float(np.percentile(lens, 10))
        jN = st_m[-2]  # the last joint; the last link and the rigid fin run straight from it
        ll_m = last_link_cm / 100.0 * (st_m[-1] / (stations_cm[-1] / 100.0))  # scaled with a given length
        if L < jN + 0.5 * ll_m:
            raise UsageError(
                f"{path}: the silhouette is {100 * L:.1f} cm long in 10 % of the frames, shorter "
                f"than the body up to the middle of the last link ({100 * (jN + 0.5 * ll_m):.1f} cm): "
                "the fin tip cannot be extrapolated; check --calib/--scale, film with a fin marker "
                "or use --body continuous"
            )
        pts = np.array([_points_along(p, np.linspace(0.0, L, n_points), s=a) for p, a in zip(polys, arc)])
        s_m = np.linspace(0.0, L, n_points)
        st_pts = np.array([_points_along(p, st_m[:-1], s=a) for p, a in zip(polys, arc)])
        # the fin tip: the rigid fin continues the last link straight. The last link's axis is
        # fitted (principal axis) to the midline over the link's interior, from 30 % of its
        # length behind the last joint (the midline rounds the joint's bend) to the
        # silhouette's cut; the tip lies on it, ``last link + fin chord`` behind the joint.
        a_m = jN + 0.3 * ll_m
        b_m = min(L, jN + ll_m)
        q = np.linspace(a_m, b_m, 9)
        seg = np.array([_points_along(p, q, s=a) for p, a in zip(polys, arc)])  # (T, 9, 2)
        cen = seg.mean(axis=1)
        c = seg - cen[:, None]
        w, v = np.linalg.eigh(np.einsum("tki,tkj->tij", c, c))
        tan = v[:, :, 1]
        tan *= np.sign(np.einsum("ti,ti->t", tan, seg[:, -1] - seg[:, 0]))[:, None]
        tip = cen + tan * (body_m - q.mean())
        st_pts = np.concatenate([st_pts, tip[:, None]], axis=1)
        tail_point = (
            f"fin tip extrapolated: the last link's axis (fitted up to the silhouette's end reached in "
            f"90 % of frames) + {fin_length_cm:g} cm rigid fin"
        )
    bd.length_source = "given" if body_length_cm is not None else "the parameter set's stations"
    bd.body_length_cm = float(100 * body_m)
    bd.st_pts, bd.st_m, bd.pts, bd.s_m = st_pts, st_m, pts, s_m
    bd.head_length_cm, bd.tail_point = head_length_cm, tail_point


def _continuous_points(bd: _Body, polys: list, times, eff_fps, n_points, body_length_cm, head_length_cm) -> None:
    """The continuous mode: the silhouette's centre line from the nose to its far end (the fin
    included), each frame resampled at equal fractions of its own length, the paths cleaned
    in time (:func:`_clean_tracks`); arclength = fraction x the body length (fills ``bd``)."""
    lens = _lengths_m(polys)
    frac = np.linspace(0.0, 1.0, n_points)
    st_pts = np.array([_points_along(p, frac=frac) for p in polys])
    st_pts, bd.n_filled = clean_tracks(st_pts, np.array(times), lens, eff_fps)
    # the length after the temporal low-pass: frame-to-frame jitter of the points would
    # otherwise lengthen every frame's polyline
    bd.measured_len_cm = float(np.median(np.sum(np.linalg.norm(np.diff(st_pts, axis=1), axis=2), axis=1)) * 100)
    bd.length_source = "given" if body_length_cm is not None else "measured (median over frames)"
    if body_length_cm is None:
        body_length_cm = bd.measured_len_cm
    bd.st_m = frac * body_length_cm / 100.0
    if head_length_cm is None:
        head_length_cm = CONTINUOUS_HEAD_FRACTION * body_length_cm
    bd.tail_point = "fin-tip marker" if bd.fin_tip else "the silhouette's far end (fin included)"
    bd.st_pts, bd.body_length_cm, bd.head_length_cm = st_pts, body_length_cm, head_length_cm


def _head_and_heading(bd: _Body, heads: list, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """The head centre (the marker where seen, else the midline's point half a head length
    behind the nose) and the heading (from the head's rear to the nose), per frame."""
    hl = bd.head_length_cm / 100.0
    heads = np.array(heads)
    if bd.mode == "stations":
        est = np.array([_along(p, bd.s_m, hl / 2) for p in bd.pts])
        rear = np.array([_along(p, bd.s_m, hl) for p in bd.pts])
        nose = bd.pts[:, 0]
    else:  # by fraction of the measured length
        sm = np.linspace(0.0, 1.0, n_points) * bd.measured_len_cm / 100.0
        hl_meas = hl * bd.measured_len_cm / bd.body_length_cm
        est = np.array([_along(p, sm, hl_meas / 2) for p in bd.st_pts])
        rear = np.array([_along(p, sm, hl_meas) for p in bd.st_pts])
        nose = bd.st_pts[:, 0]
    head_xy = np.where(np.isfinite(heads), heads, est)
    d = nose - rear
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return head_xy, heading


def _uniform_times(time_source: str, times: list, st_pts, head_xy, heading):
    """A variable frame rate: the frequency and phase fits want uniform samples, so every
    point's path is interpolated (linear in time) onto the median frame interval. Returns
    (points, head, heading, times, what was done or None)."""
    if not ("variable" in time_source and len(times) >= 4):
        return st_pts, head_xy, heading, times, None
    tt = np.asarray(times, float)
    dt = float(np.median(np.diff(tt)))
    tu = np.arange(tt[0], tt[-1] + 1e-9, dt)

    def _interp(a):
        flat = a.reshape(len(tt), -1)
        return np.stack([np.interp(tu, tt, flat[:, k]) for k in range(flat.shape[1])], 1).reshape(len(tu), *a.shape[1:])

    resampled = f"{len(tt)} frames at variable times resampled to {len(tu)} at {1 / dt:.4g} Hz (linear in time)"
    return _interp(st_pts), _interp(head_xy), np.interp(tu, tt, heading), list(tu), resampled


#: ``--body auto`` keeps the stations (our robot) only for a silhouette between these shares of
#: the parameter set's body length (nose to fin tip), when the clip has a scale: a stepped
#: outline of another size (a larva's eyes are wider than its body) is not our robot
ROBOT_LENGTH_SHARE = (0.5, 2.0)


def _not_the_robot(bd: _Body, polys: list, geo: _Geometry, length_unit: str, lens=None) -> None:
    """``auto`` chose the stations for a stepped outline: back to the continuous mode when the
    silhouette is far from the robot's length (in cm; in pixels the length cannot tell).
    ``lens``: the polylines' :func:`_lengths_m` when already known."""
    if bd.mode != "stations" or not bd.mode_reason.startswith("auto"):
        return
    if bd.thin:
        bd.mode = "continuous"
        bd.mode_reason += "; but the swimmer is thin (a larva, not the robot), so continuous"
        return
    if length_unit != "cm" or not polys:
        return
    p = geo.params
    robot_cm = geo.robot_head_cm + 100 * (p.n_joints - 1) * p.joint_spacing_m + geo.last_link_cm + geo.fin_length_cm
    seen_cm = float(np.median(_lengths_m(polys) if lens is None else lens) * 100)
    lo, hi = ROBOT_LENGTH_SHARE
    if not lo * robot_cm <= seen_cm <= hi * robot_cm:
        bd.mode = "continuous"
        bd.mode_reason += (
            f"; but the silhouette is {seen_cm:.3g} cm long against the robot's {robot_cm:.3g} cm "
            f"(outside {lo:g} - {hi:g} x): not the robot, so continuous"
        )

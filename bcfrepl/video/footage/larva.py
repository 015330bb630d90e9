"""Larvae and fish filmed the way labs film them: small grey frames, high-speed rates, bouts and C-starts.

An independent generator (as :mod:`bcfrepl.video.fishgen`: it imports only numpy and OpenCV,
and its truth comes from its own equations, not from the analysis). It draws one swimmer,
a dark larva (darkest at its two eyes) on a noisy grey floor, back-lit as in a lab arena, at
a high frame rate, resting and then moving in **events**:

* a **bout** (:class:`Bout`): a travelling wave of curvature behind the rigid head,
  ``kappa(s, t) = E(t) K g(s) sin(2 pi (s / lambda - f (t - t0)))``, with ``g`` 0 over the
  head (the first :data:`HEAD_FRAC` of the body) rising linearly to 1 at the tip and ``E`` a
  raised-cosine ramp over the first and the last half-beat; ``beats`` tail beats at ``f``; the
  nose moves along the heading at a speed rising to ``speed_mm_s`` (time constant
  :data:`SPEED_RISE_S`) and, after the bout, gliding to rest (:data:`GLIDE_DECAY_S`);
* a **bend** (:class:`Bend`, a C-start or a turn): a uniform curvature behind the head rising
  to its peak over 40 % of ``duration_s`` and back over the rest (raised cosines), the heading
  turning by ``heading_change_deg`` over the bend (smoothstep), a push of ``push_mm``.

The centre line is the integral of the curvature from the head's axis, so s is the true
arclength. The truth: per bout its start and end (``t0``, ``t0 + beats / f``), frequency,
the tail angle's and the fin tip's amplitudes, distance and glide (the integral of the
speed), speed; per bend its maximal tail angle and its time, duration and heading change;
the tail angle per frame. The tail angle is computed here on the drawn centre line with the
definition the analysis documents (the last tenth's chord against the head's axis, both
pointing backward, counterclockwise positive in the pool frame, x right and y up); the
amplitudes are half the median swing between consecutive extrema of the finely sampled truth.

The frames: grey floor (blotches, grain), sensor noise each frame, the swimmer drawn at
4 x and averaged down (anti-aliased: a 1 px tail is a faint line), written by OpenCV's
``VideoWriter`` as Motion-JPEG in AVI; its container rate is the capture rate, or
``container_fps`` (a high-speed camera's file stored at a playback rate; ``--fps`` then gives
the capture rate). ``LarvaSet(seed)`` is a declared set of scenes (:data:`LARVA_RECIPES`: a
larva's bout at 500 fps, two bouts with rests, a routine turn, an adult's C-start at 1057 fps
stored at 30 fps, a larva's C-start at 2000 fps stored at 25 fps), their numbers drawn from the seed;
``LARVA_TUNE_SEED`` may be tuned on, ``LARVA_TEST_SEED`` is held out. :data:`TARGETS` states
what the analysis must meet per quantity.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

#: the rigid head's share of the body
HEAD_FRAC = 0.2
#: the nose's speed rises with this time constant in a bout (s)
SPEED_RISE_S = 0.02
#: ... and decays with this one in the glide after it (s)
GLIDE_DECAY_S = 0.04
#: the tail angle's last segment: the body's last tenth (as the analysis documents it)
LAST_SEGMENT_FRAC = 0.1
#: points along the drawn centre line
N_POINTS = 160

#: what the analysis must meet on the held-out set, per quantity: relative (``rel``) or
#: absolute (``abs``, in the quantity's unit, or ``frames`` of the clip at least)
TARGETS = {
    "bout_start_s": {"abs_s": 0.010, "frames": 3},
    "bout_end_s": {"abs_s": 0.010, "frames": 3},
    "tail_beat_hz": {"rel": 0.05},
    "tail_angle_amplitude_deg": {"rel": 0.15},
    "amplitude_cm": {"rel": 0.20},
    "distance_cm": {"rel": 0.15},
    "speed_cm_s": {"rel": 0.20},
    "max_tail_angle_deg": {"rel": 0.15},
    "time_of_max_s": {"abs_s": 0.004, "frames": 2},
    "bend_duration_s": {"rel": 0.30},
    "heading_change_deg": {"abs": 10.0},
    "body_length_cm": {"rel": 0.10},
    "tail_angle_deg_rms": {"abs": 6.0},  #: rms difference of the tail angle per frame (deg)
}


@dataclass(frozen=True)
class Bout:
    """A bout of swimming (see the module doc)."""

    t0_s: float
    beats: float = 4.5
    freq_hz: float = 30.0
    curvature_per_l: float = 9.0  #: K x L: the curvature's peak times the body length
    wavelength_l: float = 0.9  #: lambda / L
    speed_mm_s: float = 15.0


@dataclass(frozen=True)
class Bend:
    """A single bend: a C-start (strong, fast) or a turn (see the module doc)."""

    t0_s: float
    duration_s: float = 0.02
    curvature_per_l: float = 3.0  #: the uniform curvature's peak behind the head, times L
    heading_change_deg: float = 60.0
    push_mm: float = 0.6


@dataclass(frozen=True)
class LarvaScene:
    """One clip: the swimmer, its events, the frame and the camera."""

    body_length_px: float = 84.0
    body_length_mm: float = 4.0
    max_width_px: float = 7.0  #: across the eyes
    tail_width_px: float = 1.2  #: at the tip
    width_px: int = 210
    height_px: int = 80
    fps: float = 500.0
    container_fps: float | None = None  #: the rate the file says (None: ``fps``)
    duration_s: float = 0.4
    nose_px: tuple = (110.0, 40.0)  #: the nose at the start
    heading_deg: float = 0.0  #: pool frame (x right, y up)
    events: tuple = ()
    floor_grey: float = 165.0
    body_grey: float = 95.0
    eye_grey: float = 30.0
    noise_sigma: float = 6.0
    texture_sigma: float = 5.0
    seed: int = 0
    codec: str = "MJPG"

    @property
    def cm_per_px(self) -> float:
        return self.body_length_mm / 10.0 / self.body_length_px


def _raised(x):
    """0 -> 1 over x in [0, 1] (raised cosine), clipped."""
    x = np.clip(x, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * x)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _bend_profile(b: Bend, t):
    """The bend's share of its peak at t (rises over 40 % of the duration, back over 60 %)."""
    x = (np.asarray(t, float) - b.t0_s) / b.duration_s
    up = _raised(x / 0.4)
    down = 1 - _raised((x - 0.4) / 0.6)
    return np.where(x < 0.4, up, down) * ((x >= 0) & (x <= 1))


def _bout_envelope(b: Bout, t):
    T = b.beats / b.freq_hz
    half = 0.5 / b.freq_hz
    x = np.asarray(t, float) - b.t0_s
    return _raised(x / half) * (1 - _raised((x - (T - half)) / half)) * ((x >= 0) & (x <= T))


def _speed_mm_s(sc: LarvaScene, t: np.ndarray) -> np.ndarray:
    """The nose's speed along the heading: bouts push it up, glides let it decay."""
    v = np.zeros_like(t)
    bouts = sorted([e for e in sc.events if isinstance(e, Bout)], key=lambda e: e.t0_s)
    for k, b in enumerate(bouts):
        T = b.beats / b.freq_hz
        nxt = bouts[k + 1].t0_s if k + 1 < len(bouts) else np.inf
        x = t - b.t0_s
        during = (x >= 0) & (x <= T)
        v_end = b.speed_mm_s * (1 - math.exp(-T / SPEED_RISE_S))
        v[during] = b.speed_mm_s * (1 - np.exp(-x[during] / SPEED_RISE_S))
        after = (x > T) & (t < nxt)
        v[after] = v_end * np.exp(-(x[after] - T) / GLIDE_DECAY_S)
    for b in (e for e in sc.events if isinstance(e, Bend)):
        # the push: a raised-cosine pulse of speed over the bend, integrating to push_mm
        x = (t - b.t0_s) / b.duration_s
        on = (x >= 0) & (x <= 1)
        v[on] += b.push_mm / b.duration_s * (1 - np.cos(2 * np.pi * x[on]))
    return v


def _heading_rad(sc: LarvaScene, t):
    h = np.full_like(np.asarray(t, float), math.radians(sc.heading_deg))
    for b in (e for e in sc.events if isinstance(e, Bend)):
        h = h + math.radians(b.heading_change_deg) * _smoothstep((np.asarray(t) - b.t0_s) / b.duration_s)
    return h


class _Path:
    """The nose's path (pool mm from its start) and the heading, integrated on a fine grid."""

    def __init__(self, sc: LarvaScene):
        self.dt = 1.0 / (sc.fps * 8)
        self.t = np.arange(0.0, sc.duration_s + 2 * self.dt, self.dt)
        v = _speed_mm_s(sc, self.t)
        h = _heading_rad(sc, self.t)
        step = np.stack([np.cos(h), np.sin(h)], 1) * (v * self.dt)[:, None]
        self.xy_mm = np.concatenate([[[0.0, 0.0]], np.cumsum(step[:-1], axis=0)])
        self.sc = sc

    def at(self, t: float) -> tuple[np.ndarray, float]:
        x = np.interp(t, self.t, self.xy_mm[:, 0])
        y = np.interp(t, self.t, self.xy_mm[:, 1])
        return np.array([x, y]), float(_heading_rad(self.sc, t))

    def distance_mm(self, t0: float, t1: float) -> float:
        a, _ = self.at(t0)
        b, _ = self.at(t1)
        return float(np.linalg.norm(b - a))


def centreline_mm(sc: LarvaScene, path: _Path, t: float) -> np.ndarray:
    """The centre line (N_POINTS, 2), nose -> tip, pool frame in mm from the nose's start."""
    L = sc.body_length_mm
    s = np.linspace(0.0, L, N_POINTS)
    g = np.clip((s / L - HEAD_FRAC) / (1 - HEAD_FRAC), 0.0, None)
    kappa = np.zeros_like(s)
    for e in sc.events:
        if isinstance(e, Bout):
            E = float(_bout_envelope(e, t))
            if E > 0:
                ph = 2 * np.pi * (s / (e.wavelength_l * L) - e.freq_hz * (t - e.t0_s))
                kappa += E * e.curvature_per_l / L * g * np.sin(ph)
        else:
            B = float(_bend_profile(e, t))
            if B > 0:
                kappa += B * e.curvature_per_l / L * (s / L > HEAD_FRAC)
    nose, h = path.at(t)
    # the tangent's angle: the heading reversed (the body trails behind the nose), bent by the curvature
    phi = h + np.pi + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
    d = np.stack([np.cos(phi), np.sin(phi)], 1)
    pts = nose + np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (d[1:] + d[:-1]) * np.diff(s)[:, None], axis=0)])
    return pts


def tail_angle_deg(pts: np.ndarray, heading_rad: float) -> float:
    """The tail angle of a centre line (pool frame; the definition of the module doc)."""
    k = int(round((1 - LAST_SEGMENT_FRAC) * (len(pts) - 1)))
    seg = pts[-1] - pts[k]
    a = math.atan2(seg[1], seg[0]) - (heading_rad + math.pi)
    return math.degrees(math.atan2(math.sin(a), math.cos(a)))


def _width_px(sc: LarvaScene, u: np.ndarray) -> np.ndarray:
    """The body's width along its length (u = s / L): eyes widest, tapering to the tip."""
    w0, w1 = sc.max_width_px, sc.tail_width_px
    return np.interp(
        u, [0.0, 0.04, 0.12, 0.25, 0.45, 0.75, 1.0], [0.5 * w0, 0.95 * w0, w0, 0.7 * w0, 0.55 * w0, 0.35 * w0, w1]
    )


def _floor(sc: LarvaScene, rng) -> np.ndarray:
    import cv2

    H, W = sc.height_px, sc.width_px
    base = np.full((H, W), sc.floor_grey, np.float32)
    blot = cv2.GaussianBlur(rng.normal(0, 1, (H, W)).astype(np.float32), (0, 0), 6)
    blot *= sc.texture_sigma / max(float(blot.std()), 1e-6)
    grain = rng.normal(0, 0.5 * sc.texture_sigma, (H, W)).astype(np.float32)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    light = 1.0 - 0.08 * (((xx - W / 2) / W) ** 2 + ((yy - H / 2) / H) ** 2)
    return (base + blot + grain) * light


def _draw(sc: LarvaScene, pts_mm: np.ndarray, origin_px, floor: np.ndarray) -> np.ndarray:
    """The frame (float32 grey) with the swimmer drawn at 4 x and averaged down."""
    import cv2

    q = 4
    H, W = sc.height_px, sc.width_px
    px = pts_mm / (sc.cm_per_px * 10.0)
    uv = np.stack([origin_px[0] + px[:, 0], origin_px[1] - px[:, 1]], 1)  # pool y up -> image v down
    body = np.zeros((H * q, W * q), np.float32)
    eyes = np.zeros_like(body)
    u = np.linspace(0, 1, len(uv))
    w = _width_px(sc, u)
    d = np.gradient(uv, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-12
    n = np.stack([-d[:, 1], d[:, 0]], 1)
    poly = np.vstack([uv + n * (w / 2)[:, None], (uv - n * (w / 2)[:, None])[::-1]])
    cv2.fillPoly(body, [np.round(poly * q * 16).astype(np.int32)], 1.0, cv2.LINE_AA, shift=4)
    k = int(0.08 * (len(uv) - 1))
    for side in (1, -1):
        c = uv[k] + side * n[k] * 0.27 * sc.max_width_px
        ax = (int(round(0.22 * sc.max_width_px * q * 16)), int(round(0.17 * sc.max_width_px * q * 16)))
        ang = math.degrees(math.atan2(d[k, 1], d[k, 0]))
        cv2.ellipse(eyes, tuple(int(v) for v in np.round(c * q * 16)), ax, ang, 0, 360, 1.0, -1, cv2.LINE_AA, shift=4)
    body = cv2.resize(body, (W, H), interpolation=cv2.INTER_AREA)
    eyes = np.clip(cv2.resize(eyes, (W, H), interpolation=cv2.INTER_AREA), 0, 1)
    img = floor * (1 - body) + sc.body_grey * body
    return img * (1 - eyes) + sc.eye_grey * eyes


def truth(sc: LarvaScene) -> dict:
    """Every quantity of the module doc, from the equations (and the drawn centre line)."""
    path = _Path(sc)
    L_cm = sc.body_length_mm / 10.0
    fine = np.arange(0.0, sc.duration_s, 1.0 / (sc.fps * 4))

    def theta(t):
        return np.array([tail_angle_deg(centreline_mm(sc, path, x), path.at(x)[1]) for x in np.atleast_1d(t)])

    def lateral_mm(t, hm):  # the fin tip's offset from the head (half a head behind the nose) across hm
        out = []
        for x in np.atleast_1d(t):
            p = centreline_mm(sc, path, x)
            head = p[int(round(0.5 * HEAD_FRAC * (len(p) - 1)))]
            r = p[-1] - head
            out.append(math.cos(hm) * r[1] - math.sin(hm) * r[0])
        return np.array(out)

    def half_swing(v):
        from_peaks = _alternating_extrema(v)
        return float(0.5 * np.median(np.abs(np.diff(v[from_peaks])))) if len(from_peaks) >= 2 else float("nan")

    events = sorted(sc.events, key=lambda e: e.t0_s)
    bouts, bends = [], []
    for k, e in enumerate(events):
        nxt = events[k + 1].t0_s if k + 1 < len(events) else sc.duration_s
        if isinstance(e, Bout):
            t1 = e.t0_s + e.beats / e.freq_hz
            tt = fine[(fine >= e.t0_s) & (fine <= t1)]
            dist = path.distance_mm(e.t0_s, t1) / 10.0
            bouts.append(
                {
                    "start_s": e.t0_s,
                    "end_s": t1,
                    "beats": e.beats,
                    "tail_beat_hz": e.freq_hz,
                    "tail_angle_amplitude_deg": half_swing(theta(tt)),
                    "amplitude_cm": half_swing(lateral_mm(tt, math.radians(sc.heading_deg))) / 10.0,
                    "distance_cm": dist,
                    "speed_cm_s": dist / (t1 - e.t0_s),
                    "glide_distance_cm": path.distance_mm(t1, min(nxt, sc.duration_s - 1.0 / sc.fps)) / 10.0,
                }
            )
        else:
            tt = fine[(fine >= e.t0_s) & (fine <= e.t0_s + e.duration_s)]
            th = theta(tt)
            i = int(np.argmax(np.abs(th)))
            bends.append(
                {
                    "start_s": e.t0_s,
                    "end_s": e.t0_s + e.duration_s,
                    "duration_s": e.duration_s,
                    "max_tail_angle_deg": float(th[i]),
                    "time_of_max_s": float(tt[i]),
                    "heading_change_deg": e.heading_change_deg,
                }
            )
    n_frames = int(round(sc.duration_s * sc.fps))
    t_frames = np.arange(n_frames) / sc.fps
    return {
        "body_length_cm": L_cm,
        "bouts": bouts,
        "bends": bends,
        "tail_angle_deg": [round(float(v), 4) for v in theta(t_frames)],
        "swims_throughout": False,
    }


def _alternating_extrema(v: np.ndarray) -> np.ndarray:
    """Indices of the local extrema of a finely sampled curve, alternating in kind."""
    d = np.sign(np.diff(v))
    idx = np.nonzero(d[1:] * d[:-1] < 0)[0] + 1
    return idx[np.abs(v[idx]) > 0.05 * np.max(np.abs(v))] if idx.size else idx


def render(sc: LarvaScene, out, progress: bool = False) -> dict:
    """Draw the clip to ``out`` (.avi) and write ``out``.json (the scale calibration and the
    truth). Returns that document."""
    import cv2

    rng = np.random.default_rng(sc.seed)
    path = _Path(sc)
    floor = _floor(sc, rng)
    H, W = sc.height_px, sc.width_px
    n_frames = int(round(sc.duration_s * sc.fps))
    noise = [rng.normal(0, sc.noise_sigma, (H, W)).astype(np.float32) for _ in range(16)]
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*sc.codec), sc.container_fps or sc.fps, (W, H), False)
    if not writer.isOpened():
        raise ValueError(f"{out}: OpenCV cannot write {sc.codec}")
    for i in range(n_frames):
        t = i / sc.fps
        img = _draw(sc, centreline_mm(sc, path, t), sc.nose_px, floor)
        img = img + noise[int(rng.integers(len(noise)))]
        writer.write(np.clip(img, 0, 255).astype(np.uint8))
    writer.release()
    doc = {
        "generator": "bcfrepl.video.footage.larva",
        "cm_per_px": sc.cm_per_px,
        "n_frames": n_frames,
        "fps": sc.fps,
        "container_fps": sc.container_fps or sc.fps,
        "size": [W, H],
        "scene": _scene_dict(sc),
        "truth": truth(sc),
        "targets": TARGETS,
    }
    Path(out).with_suffix(".json").write_text(json.dumps(doc, indent=1))
    return doc


def _scene_dict(sc: LarvaScene) -> dict:
    d = asdict(sc)
    d["events"] = [{"kind": type(e).__name__.lower(), **asdict(e)} for e in sc.events]
    return d


# --- the declared set ------------------------------------------------------------------------
#: each recipe: a name and how its numbers are drawn from the seed (see :class:`LarvaSet`)
LARVA_RECIPES = (
    "larva_bout_500fps",
    "larva_two_bouts_500fps",
    "larva_turn_500fps",
    "adult_cstart_1057fps",
    "cstart_2000fps",
)
LARVA_TUNE_SEED = 11
LARVA_TEST_SEED = 13


@dataclass(frozen=True)
class LarvaSet:
    """The declared scenes of :data:`LARVA_RECIPES`, their numbers drawn from ``seed``."""

    seed: int = LARVA_TEST_SEED
    names: tuple = field(default=LARVA_RECIPES)

    def scene(self, name: str) -> LarvaScene:
        rng = np.random.default_rng([self.seed, LARVA_RECIPES.index(name)])
        u = lambda a, b: float(rng.uniform(a, b))  # noqa: E731
        base = LarvaScene(
            body_length_px=u(66, 96),
            max_width_px=u(6.0, 8.0),
            tail_width_px=u(1.0, 1.6),
            noise_sigma=u(4.0, 8.0),
            heading_deg=u(-8, 8),
            seed=int(rng.integers(1 << 30)),
        )
        if name == "larva_bout_500fps":
            b = Bout(t0_s=u(0.08, 0.12), beats=float(rng.choice([3.5, 4.5, 5.5])), freq_hz=u(22, 38),
                     curvature_per_l=u(4.5, 7), speed_mm_s=u(10, 18))  # fmt: skip
            nose = (base.body_length_px + 22.0, 40.0)
            return replace(base, events=(b,), duration_s=0.4, nose_px=nose)
        if name == "larva_two_bouts_500fps":
            b1 = Bout(t0_s=u(0.06, 0.09), beats=float(rng.choice([3.5, 4.5])), freq_hz=u(22, 38),
                      curvature_per_l=u(4.5, 7), speed_mm_s=u(6, 10))  # fmt: skip
            b2 = Bout(t0_s=u(0.34, 0.40), beats=float(rng.choice([3.5, 4.5])), freq_hz=u(22, 38),
                      curvature_per_l=u(4.5, 7), speed_mm_s=u(6, 10))  # fmt: skip
            return replace(
                base, events=(b1, b2), duration_s=0.66, width_px=240, nose_px=(base.body_length_px + 18.0, 40.0)
            )
        if name == "larva_turn_500fps":
            t = Bend(t0_s=u(0.06, 0.1), duration_s=u(0.025, 0.04), curvature_per_l=u(1.5, 2.5),
                     heading_change_deg=float(rng.choice([-1, 1])) * u(25, 45), push_mm=u(0.2, 0.4))  # fmt: skip
            return replace(base, events=(t,), duration_s=0.24, width_px=200, height_px=200, nose_px=(130.0, 100.0))
        fps = 1057.0 if name == "adult_cstart_1057fps" else 2000.0
        c = Bend(t0_s=u(0.03, 0.05), duration_s=u(0.012, 0.02), curvature_per_l=u(2.0, 2.8),
                 heading_change_deg=float(rng.choice([-1, 1])) * u(60, 110), push_mm=u(0.5, 1.0))  # fmt: skip
        adult = name == "adult_cstart_1057fps"
        return replace(
            base,
            body_length_px=u(110, 130) if adult else base.body_length_px,
            body_length_mm=30.0 if adult else 4.0,
            max_width_px=u(12, 15) if adult else base.max_width_px,
            tail_width_px=2.0 if adult else base.tail_width_px,
            events=(c,),
            fps=fps,
            container_fps=30.0 if adult else 25.0,
            duration_s=0.12 if adult else 0.08,
            width_px=320 if adult else 220,
            height_px=320 if adult else 220,
            nose_px=(200.0, 160.0) if adult else (150.0, 110.0),
        )

    def render_all(self, workdir, progress: bool = False) -> list:
        """Draw every scene into ``workdir`` (``larva_s{seed}_{name}.avi`` + .json); returns
        [(name, path, document), ...]."""
        out = []
        for name in self.names:
            p = Path(workdir) / f"larva_s{self.seed}_{name}.avi"
            out.append((name, p, render(self.scene(name), p, progress)))
        return out

"""The pool generator's scenes: floors, light, occluders, a second swimmer, station holding.

See :mod:`bcfrepl.video.fishgen` for the generator as a whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .pool_swimmer import BODY_BGR, Swimmer, random_swimmer

#: the floors (``Scene.floor``); 'blue_tiles' is the default and the only one with blue water
FLOORS = ("blue_tiles", "grey", "white_tiles", "green", "turbid", "backlit", "dark")


#: the haze of each floor when ``Scene.haze`` is None: the share of the swimmer's contrast with
#: the water behind it that the water takes away (drawn = water + (1 - haze) (swimmer - water))
FLOOR_HAZE = {
    "blue_tiles": 0.0,
    "grey": 0.0,
    "white_tiles": 0.0,
    "green": 0.3,
    "turbid": 0.5,
    "backlit": 0.0,
    "dark": 0.0,
}


#: swimmer colours (BGR) that suit each floor, by tone: a dark, a mid-grey, a coloured or a light body
FLOOR_BODY_BGR = {
    "blue_tiles": {"mid": BODY_BGR},
    "grey": {
        "dark": ((40, 42, 45), (52, 50, 48)),
        "colour": ((45, 110, 200), (40, 45, 165)),
        "light": ((205, 208, 210), (185, 195, 200)),
    },
    "white_tiles": {
        "dark": ((50, 52, 55), (35, 38, 40)),
        "mid": ((110, 115, 120), (120, 118, 112)),
        "colour": ((40, 45, 170), (45, 110, 200)),
    },
    "green": {
        "dark": ((50, 75, 65), (40, 55, 50)),
        "mid": ((105, 110, 112),),
        "colour": ((45, 110, 200), (60, 140, 190)),
    },
    "turbid": {
        "dark": ((40, 45, 50), (50, 60, 70)),
        "mid": ((95, 100, 105),),
        "light": ((175, 185, 195), (160, 175, 190)),
    },
    "backlit": {"dark": ((55, 58, 60), (70, 72, 75)), "mid": ((100, 102, 105), (115, 118, 120))},
    "dark": {"light": ((215, 220, 225), (175, 180, 185), (200, 205, 205)), "colour": ((120, 200, 230), (90, 170, 235))},
}


OCCLUDERS = ("none", "wall", "hand")


#: sub-streams of a scene's seed, one per optional part, so that switching one on changes
#: neither the default draws nor the other parts
_STREAM = {
    "floor": 1,
    "drift": 2,
    "layout": 3,
    "wall": 4,
    "hand": 5,
    "second": 6,
    "station": 7,
    "debris": 8,
    "vignette": 9,
    "shadow": 10,
}


def _rng(seed: int, part: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), 19, _STREAM[part]])


@dataclass(frozen=True)
class Scene:
    """How the swimmer is filmed; every nuisance can be switched off (0, None, 'none', False).
    The defaults draw blue tiles without the optional parts below ``seed``, as the clips of
    ``ClipSet`` always were."""

    width_px: int = 1280
    height_px: int = 720
    fps: float = 30.0
    duration_s: float = 3.0
    margin_cm: float = 10.0  #: free water around the swept path
    ripple_px: float = 0.8  #: refraction displacement, peak
    caustics: float = 0.12  #: brightness modulation (fraction)
    glints: int = 12  #: glints alive at any time
    blur_subframes: int = 3  #: instants averaged per frame across the exposure (1 = none)
    shutter_frames: float = 0.8  #: exposure, in frame periods
    uneven_light: float = 0.25  #: peak-to-peak gain across the frame
    noise_sigma: float = 3.0  #: grey levels
    marker_radius_cm: float = 1.0
    codec: str = "mp4v"  #: OpenCV fourcc (.mp4) or 'MJPG' (.avi)
    seed: int = 0
    floor: str = "blue_tiles"  #: one of FLOORS
    haze: float | None = None  #: share of the swimmer's contrast the water takes (None: FLOOR_HAZE)
    vignette: float = 0.0  #: darkening of one corner of the frame (its share at the very corner)
    exposure_drift: float = 0.0  #: peak global gain change over the clip (0.2: +-20 %); white balance +-1/4 of it
    occluder: str = "none"  #: 'none' | 'wall' (a pool wall or a lane rope, static) | 'hand' (enters and leaves)
    second_swimmer: bool = False  #: a second, smaller swimmer beside the main one's path
    grayscale: bool = False  #: a monochrome stream (VideoWriter isColor=False)
    station_holding: bool = False  #: the swimmer holds station in a flow of its own speed (a flow tank)
    surge_cm: float = 0.0  #: station holding: the nose's fore-aft drift about its place, peak
    fin_opacity: float = 1.0  #: below 1 a translucent fin (as a back-lit fish's): its share of the body's contrast
    shadow_cm: float = 0.0  #: a soft shadow of the swimmer on the floor, this far from it (0 = none)

    def effective_haze(self) -> float:
        return FLOOR_HAZE[self.floor] if self.haze is None else float(self.haze)

    def check(self) -> None:
        if self.floor not in FLOORS:
            raise ValueError(f"floor {self.floor!r}: must be one of {', '.join(FLOORS)}")
        if self.occluder not in OCCLUDERS:
            raise ValueError(f"occluder {self.occluder!r}: must be one of {', '.join(OCCLUDERS)}")
        if not 0.0 <= self.effective_haze() < 1.0:
            raise ValueError(f"haze {self.haze}: must be in [0, 1)")
        if not 0.0 <= self.vignette < 1.0 or not 0.0 <= self.exposure_drift < 0.5:
            raise ValueError("vignette must be in [0, 1) and exposure_drift in [0, 0.5)")
        if not 0.0 < self.fin_opacity <= 1.0 or self.shadow_cm < 0:
            raise ValueError("fin_opacity must be in (0, 1] and shadow_cm >= 0")


def default_duration_s(sw: Swimmer, cycles: float = 3.3, max_travel_cm: float = 150.0) -> float:
    """A clip of about ``cycles`` tail beats, shortened so the swimmer travels at most
    ``max_travel_cm`` (but never below 3 beats)."""
    d = cycles / sw.freq_hz
    d = min(d, max_travel_cm / sw.speed_cm_s)
    return float(max(d, 3.0 / sw.freq_hz))


# --- station holding ----------------------------------------------------------------------
def _surge_cm(scene: Scene, which: str = "main") -> float:
    """The surge's peak: ``surge_cm`` for the main swimmer, 0.6 of it for the second."""
    return scene.surge_cm if which == "main" else 0.6 * scene.surge_cm


def _surge(scene: Scene, sw: Swimmer, which: str = "main"):
    """The nose's fore-aft position about its station, a function of time (cm), drawn from the
    scene's seed: ``surge_cm`` sin(2 pi t / period + phase), period 3 - 6 s."""
    r = _rng(scene.seed, "station")
    periods = r.uniform(3.0, 6.0, 2)
    phases = r.uniform(0, 2 * np.pi, 2)
    k = 0 if which == "main" else 1
    a = _surge_cm(scene, which)
    return lambda t: a * math.sin(2 * math.pi * t / periods[k] + phases[k])


def _shift(scene: Scene, sw: Swimmer, which: str = "main"):
    """How far the water carries the body frame back along the heading by time t (cm): U t
    less the surge, so the nose sits at the surge about its station."""
    if not scene.station_holding:
        return None
    surge = _surge(scene, sw, which)
    U = sw.speed_cm_s
    return lambda t: U * t - surge(t)


def scene_truth(sw: Swimmer, scene: Scene, which: str = "main") -> dict:
    """The truth of the main swimmer in this scene: ``sw.truth()``, and when it holds station
    the flow speed (the speed through the water, U), the nose's mean speed over the ground
    across the clip (0 but for the surge) and the fin track through the water (U / f; over the
    ground there is none, the fin tip oscillates about a fixed place)."""
    t = sw.truth()
    if not scene.station_holding:
        return t
    n_frames = int(round(scene.duration_s * scene.fps))
    surge = _surge(scene, sw, which)
    t_end = (n_frames - 1) / scene.fps
    t.update(
        station_holding=True,
        flow_speed_cm_s=sw.speed_cm_s,
        speed_through_water_cm_s=sw.speed_cm_s,
        ground_speed_cm_s=(surge(t_end) - surge(0.0)) / t_end if t_end > 0 else 0.0,
        surge_cm=_surge_cm(scene, which),
        track_wavelength_cm=sw.speed_cm_s / sw.freq_hz,
        track_wavelength_over_ground_cm=None,
        note="station holding: speed_cm_s and track_wavelength_cm are through the water "
        "(flow speed U, fin track U / f); the nose stays at its station but for the surge",
    )
    return t


class _Pose:
    """Body frame (along the heading, lateral) to pool frame (x right, y up), cm: a rotation,
    the water's carriage back along the heading (station holding) and an offset."""

    def __init__(self, sw: Swimmer, shift=None, offset=None):
        h = math.radians(sw.heading_deg)
        self.e = np.array([math.cos(h), math.sin(h)])
        self.nvec = np.array([-self.e[1], self.e[0]])
        self.shift, self.offset = shift, offset

    def pool(self, P: np.ndarray, t: float) -> np.ndarray:
        if self.shift is not None:
            P = P - np.array([self.shift(t), 0.0])
        Q = P[:, :1] * self.e + P[:, 1:] * self.nvec
        return Q if self.offset is None else Q + self.offset


def _swept(sw: Swimmer, pose: _Pose, scene: Scene) -> np.ndarray:
    """Centre-line points over the clip (sampled), pool frame."""
    n_t = 12 if pose.shift is None else 48
    pts = []
    for t in np.linspace(-scene.shutter_frames / scene.fps, scene.duration_s, n_t):
        _, P = sw.centreline_cm(t, 60)
        pts.append(pose.pool(P, t))
    return np.vstack(pts)


def _scaled(sw: Swimmer, k: float, **kw) -> Swimmer:
    """The same swimmer with every length multiplied by k (the same shape, smaller)."""
    names = ("body_length_cm", "wavelength_cm", "tail_amp_cm", "head_length_cm", "fin_length_cm", "max_width_cm")
    return replace(sw, **{n: getattr(sw, n) * k for n in names}, fin_span_cm=sw.fin_span_cm * k, **kw)


def _layout(sw: Swimmer, scene: Scene, lo, hi, W: int, H: int, palette) -> tuple[dict, np.ndarray, np.ndarray]:
    """Room beside the main swimmer's framed path for the parts that must never touch it: the
    second swimmer's path, the hand's reach, the wall's band. Each takes a strip on its own side
    of the main box (first across the axis the frame has room on). Returns the parts and the
    box that frames them all."""
    r = _rng(scene.seed, "layout")
    bw, bh = hi - lo
    axis = 1 if bw / bh > W / H else 0  # strips on top/bottom when the path is wide
    s0 = int(r.choice([-1, 1]))
    s1 = int(r.choice([-1, 1]))
    slots = [(axis, s0), (axis, -s0), (1 - axis, s1), (1 - axis, -s1)]
    parts, box_lo, box_hi = {}, lo.copy(), hi.copy()
    wanted = [p for p, on in (("second", scene.second_swimmer), ("hand", scene.occluder == "hand")) if on]
    wanted += ["wall"] if scene.occluder == "wall" else []
    for name, (ax, sg) in zip(wanted, slots):
        a = 1 - ax  # the strip runs along this axis
        edge = hi[ax] if sg > 0 else lo[ax]
        if name == "second":
            rr = _rng(scene.seed, "second")
            s2 = random_swimmer(rr, markers=False)
            k = float(rr.uniform(0.45, 0.7)) * sw.body_length_cm / s2.body_length_cm
            along = (0.0 if ax == 1 else 90.0) + (180.0 if rr.uniform() < 0.5 else 0.0) + float(rr.uniform(-15, 15))
            body = palette[int(rr.integers(len(palette)))]
            kw = dict(heading_deg=along % 360, body_bgr=tuple(int(v) for v in body))
            if scene.station_holding:
                kw["speed_cm_s"] = sw.speed_cm_s  # the same flow
            else:  # its path no longer than the main box along the strip
                dur = max(scene.duration_s, 1e-6)
                kw["speed_cm_s"] = float(min(s2.speed_cm_s * k, max((hi[a] - lo[a]) / dur * 0.6, 3.0)))
            s2 = _scaled(s2, k, **kw)
            pose2 = _Pose(s2, _shift(scene, s2, "second"))
            p2 = _swept(s2, pose2, scene)
            m2 = 3.0 + s2.max_width_cm
            lo2, hi2 = p2.min(0) - m2, p2.max(0) + m2
            off = np.zeros(2)
            off[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * (lo2[a] + hi2[a])
            off[ax] = (edge + 2.0 - lo2[ax]) if sg > 0 else (edge - 2.0 - hi2[ax])
            pose2.offset = off
            parts["second"] = {"swimmer": s2, "pose": pose2, "side": (ax, sg)}
            box_lo, box_hi = np.minimum(box_lo, lo2 + off), np.maximum(box_hi, hi2 + off)
        elif name == "hand":
            rr = _rng(scene.seed, "hand")
            gap, reach = 4.0, float(rr.uniform(24, 34))
            span = hi[a] - lo[a]
            inset = min(20.0, 0.5 * span)
            at = float(rr.uniform(lo[a] + inset, hi[a] - inset)) if span > 2 * inset else 0.5 * (lo[a] + hi[a])
            parts["hand"] = {
                "side": (ax, sg),
                "tip_line_cm": edge + sg * gap,  # the hand's deepest point never passes this line
                "along_cm": at,
                "tilt_deg": float(rr.uniform(-20, 20)),
                "t_in_s": float(rr.uniform(0.1, 0.35) * scene.duration_s),
                "t_out_s": float(rr.uniform(0.65, 0.9) * scene.duration_s),
                "ramp_s": 0.6,
                "sway_cm": float(rr.uniform(0.5, 2.0)),
                "bgr": tuple(
                    int(v) for v in ((120, 150, 200), (95, 125, 175), (70, 95, 140), (45, 45, 50))[int(rr.integers(4))]
                ),
                "sleeve_bgr": (None, (60, 60, 70), (40, 40, 140), (170, 170, 165))[int(rr.integers(4))],
            }
            o = np.array(box_lo if sg < 0 else box_hi)
            o[ax] = edge + sg * (gap + reach)
            box_lo, box_hi = np.minimum(box_lo, o), np.maximum(box_hi, o)
        else:  # wall
            rr = _rng(scene.seed, "wall")
            gap = 2.0
            band = float(max(10.0, rr.uniform(0.15, 0.25) * (hi[ax] - lo[ax])))
            parts["wall"] = {
                "side": (ax, sg),
                "style": "lane_rope" if rr.uniform() < 0.4 else "wall",
                "toward_edge": float(rr.uniform(0.0, 0.7)),
                "inner_cm": edge + sg * gap,
                "band_cm": band,
            }
            o = np.array(box_lo if sg < 0 else box_hi)
            o[ax] = edge + sg * (gap + band)
            box_lo, box_hi = np.minimum(box_lo, o), np.maximum(box_hi, o)
    return parts, box_lo, box_hi


# --- floors -------------------------------------------------------------------------------
def _blotches(rng, H: int, W: int, cell: int, sigma: float) -> np.ndarray:
    import cv2

    f = cv2.GaussianBlur(rng.normal(0, 1, (H // cell + 1, W // cell + 1)).astype(np.float32), (0, 0), sigma)
    f = cv2.resize(f, (W, H), interpolation=cv2.INTER_CUBIC)
    return f / (float(f.std()) + 1e-6)


def _floor(kind: str, scene: Scene, H: int, W: int, cm_per_px: float, xx, yy) -> np.ndarray:
    """A floor other than blue tiles (float32 BGR, before the uneven light). None of them has
    a blue cast: each is grey, or tinted toward green, yellow or red."""
    import cv2

    r = _rng(scene.seed, "floor")
    base = np.empty((H, W, 3), np.float32)
    grain = cv2.GaussianBlur(r.normal(0, 1, (H, W)).astype(np.float32), (0, 0), 0.8)
    grain /= float(grain.std()) + 1e-6
    if kind == "grey":  # concrete: blotches at two scales, fine grain, a few stains and saw cuts
        level = float(r.uniform(110, 150))
        base[:] = np.array([level - 2, level, level + 2], np.float32)
        tex = 9 * _blotches(r, H, W, 24, 2) + 5 * _blotches(r, H, W, 6, 1.5) + 4 * grain
        base += tex[..., None]
        for _ in range(int(r.integers(2, 6))):
            m = np.zeros((H, W), np.float32)
            cv2.ellipse(
                m,
                (int(r.uniform(0, W)), int(r.uniform(0, H))),
                (int(r.uniform(10, 60) / cm_per_px), int(r.uniform(8, 40) / cm_per_px)),
                float(r.uniform(0, 180)),
                0,
                360,
                1.0,
                -1,
            )
            m = cv2.GaussianBlur(m, (0, 0), max(2.0, 5 / cm_per_px))
            base *= (1 - float(r.uniform(0.05, 0.15)) * m)[..., None]
        cut_px = 100 / cm_per_px  # saw cuts every metre
        if cut_px < max(W, H):
            ox = r.uniform(0, cut_px)
            cut = ((xx + ox) % cut_px) < max(1.0, 0.4 / cm_per_px)
            base[cut] *= 0.7
    elif kind == "white_tiles":  # white tiles, grey grout, a little per-tile variation
        level = float(r.uniform(205, 225))
        base[:] = np.array([level - 3, level - 1, level], np.float32)
        base += (3 * _blotches(r, H, W, 16, 2) + 1.5 * grain)[..., None]
        tile_px = float(r.uniform(10, 25)) / cm_per_px
        if tile_px >= 6:
            ox, oy = r.uniform(0, tile_px, 2)
            ti, tj = np.floor((xx + ox) / tile_px).astype(int), np.floor((yy + oy) / tile_px).astype(int)
            jitter = r.normal(0, 2.5, (tj.max() + 1, ti.max() + 1)).astype(np.float32)
            base += jitter[tj, ti][..., None]
            gw = max(1.0, 0.5 / cm_per_px)
            grout = (((xx + ox) % tile_px) < gw) | (((yy + oy) % tile_px) < gw)
            g = float(r.uniform(130, 165))
            base[grout] = np.array([g - 3, g, g + 3], np.float32)
    elif kind == "green":  # green water, algae: blotches toward yellow-brown, low contrast
        base[:] = np.array([62, 118, 84], np.float32) + r.uniform(-1, 1, 3).astype(np.float32) * [4, 8, 6]
        alg = _blotches(r, H, W, 20, 2.5)
        base += (alg[..., None] * np.array([-3, 6, 8], np.float32)) + (3 * grain)[..., None]
        fil = np.clip(_blotches(r, H, W, 5, 1.0) - 1.2, 0, None)  # darker algae patches
        base *= (1 - 0.12 * fil)[..., None]
    elif kind == "turbid":  # brown, silty: soft mottling, little texture
        base[:] = np.array([78, 118, 142], np.float32) + r.uniform(-1, 1, 3).astype(np.float32) * [5, 6, 8]
        base += (6 * _blotches(r, H, W, 30, 3))[..., None] * np.array([0.6, 0.9, 1.0], np.float32)
        base += (2 * grain)[..., None]
    elif kind == "backlit":  # a diffuser lit from below: near white, a soft fall-off, debris specks
        level = float(r.uniform(228, 242))
        base[:] = np.array([level - 2, level, level], np.float32)
        cx, cy = r.uniform(0.3, 0.7) * W, r.uniform(0.3, 0.7) * H
        rad = np.hypot((xx - cx) / W, (yy - cy) / H)
        base *= (1 - 0.08 * rad**2)[..., None]
        base += (2 * _blotches(r, H, W, 20, 2))[..., None]
        for _ in range(int(W * H / 5000)):  # specks of debris lying on the diffuser
            u, v = int(r.uniform(0, W)), int(r.uniform(0, H))
            rad_px = float(r.uniform(0.6, 2.2))
            val = float(r.uniform(0.35, 0.8)) * level
            cv2.circle(base, (u, v), max(1, int(round(rad_px))), (val, val, val), -1, cv2.LINE_AA)
    elif kind == "dark":  # dark water over a dark floor
        level = float(r.uniform(26, 40))
        base[:] = np.array([level - 2, level, level + 2], np.float32)
        base += (3 * _blotches(r, H, W, 20, 2) + 1.0 * grain)[..., None]
    return base


def _vignette(scene: Scene, H: int, W: int, xx, yy) -> tuple[np.ndarray, str]:
    r = _rng(scene.seed, "vignette")
    corner = int(r.integers(4))
    cx, cy = (0.0 if corner in (0, 3) else W - 1.0), (0.0 if corner in (0, 1) else H - 1.0)
    R = float(r.uniform(0.35, 0.55)) * math.hypot(W, H)
    d = np.clip(1 - np.hypot(xx - cx, yy - cy) / R, 0, 1)
    return (1 - scene.vignette * d**1.5).astype(np.float32), ("top-left", "top-right", "bottom-right", "bottom-left")[
        corner
    ]


def _exposure(scene: Scene, n_frames: int) -> np.ndarray:
    """(n_frames, 3) gains for B, G, R: a global gain drifting by at most ``exposure_drift``
    (two slow sinusoids) times a white balance drifting by at most a quarter of it per channel."""
    r = _rng(scene.seed, "drift")
    a = scene.exposure_drift
    T = max(scene.duration_s, 1e-3)
    p1, p2 = r.uniform(0.8, 1.6) * T, r.uniform(0.3, 0.6) * T
    f1, f2 = r.uniform(0, 2 * np.pi, 2)
    pc, fc = r.uniform(0.6, 1.5, 3) * T, r.uniform(0, 2 * np.pi, 3)
    t = np.arange(n_frames) / scene.fps
    g = 1 + a * (0.65 * np.sin(2 * np.pi * t / p1 + f1) + 0.35 * np.sin(2 * np.pi * t / p2 + f2))
    wb = 1 + (a / 4) * np.sin(2 * np.pi * t[:, None] / pc[None] + fc[None])
    return (g[:, None] * wb).astype(np.float32)


def _hand_shape_cm() -> list:
    """An open hand and forearm in a local frame (cm): x along the arm, into the view, with the
    fingertips' front at x = 0; y across. Capsules (x0, y0, x1, y1, radius) and the palm."""
    fingers = [(-8.0, -3.0, -1.0, -3.6, 0.85), (-8.5, -1.0, 0.0, -1.2, 0.9), (-8.5, 1.0, -0.4, 1.1, 0.9)]
    fingers += [(-8.0, 3.0, -1.8, 3.4, 0.8), (-10.5, 4.2, -6.0, 7.2, 0.95)]  # little finger, thumb
    palm = (-12.0, 0.0, 5.0, 4.5)  # centre x, y, half-length, half-width (an ellipse)
    arm = (-16.0, -80.0, 3.6, 4.4)  # from x, to x (beyond the view), half-width at the wrist, at the far end
    return [fingers, palm, arm]


def _draw_hand(img, hand: dict, t: float, to_px, cm_per_px: float) -> float | None:
    """Draw the hand at time t; return the depth (cm, pool frame, along the strip's axis) of its
    deepest point, or None while it is out of view."""
    import cv2

    def ramp(x):
        x = min(max(x / hand["ramp_s"], 0.0), 1.0)
        return x * x * (3 - 2 * x)

    ax, sg = hand["side"]
    depth = hand["reach_cm"] * (ramp(t - hand["t_in_s"]) - ramp(t - hand["t_out_s"]))
    if depth <= 0.5:
        return None
    # the local frame: x into the view (-sg along ax), y along the strip
    inward = np.zeros(2)
    inward[ax] = -sg
    across = np.zeros(2)
    across[1 - ax] = 1.0
    c, s = math.cos(math.radians(hand["tilt_deg"])), math.sin(math.radians(hand["tilt_deg"]))
    dx, dy = c * inward + s * across, -s * inward + c * across
    tip = np.zeros(2)
    tip[ax] = hand["edge_cm"] - sg * depth
    tip[1 - ax] = hand["along_cm"] + hand["sway_cm"] * math.sin(2 * math.pi * 0.4 * t)
    fingers, palm, arm = _hand_shape_cm()
    # the deepest point of the drawn shape (capsule ends plus radius) sits exactly at the tip line
    # (a local point's depth into the view is (x - front) c - y s)
    front = max(max(x0 * c - y0 * s, x1 * c - y1 * s) + rad for x0, y0, x1, y1, rad in fingers)
    front = max(front, palm[0] * c + math.hypot(palm[2] * c, palm[3] * s))

    def P(x, y):  # local (cm) -> pixel
        q = tip + (x - front) * dx + y * dy
        return to_px(q[None])[0]

    col = tuple(float(v) for v in hand["bgr"])
    sleeve = tuple(float(v) for v in hand["sleeve_bgr"]) if hand["sleeve_bgr"] is not None else col
    x0, x1, w0, w1 = arm
    quad = np.array([P(x0, -w0), P(x0, w0), P(x1, w1), P(x1, -w1)])
    cv2.fillPoly(img, [np.round(quad * 16).astype(np.int32)], sleeve, cv2.LINE_AA, shift=4)
    cxy = P(palm[0], palm[1])
    ang = math.degrees(math.atan2(-(dx[1]), dx[0]))  # pixel v points down
    axes = (int(round(palm[2] / cm_per_px * 16)), int(round(palm[3] / cm_per_px * 16)))
    cv2.ellipse(img, (int(round(cxy[0] * 16)), int(round(cxy[1] * 16))), axes, ang, 0, 360, col, -1, cv2.LINE_AA, 4)
    wrist = np.array([P(x0 + 0.5, -w0), P(x0 + 0.5, w0), P(palm[0], palm[3]), P(palm[0], -palm[3])])
    cv2.fillPoly(img, [np.round(wrist * 16).astype(np.int32)], col, cv2.LINE_AA, shift=4)
    for fx0, fy0, fx1, fy1, rad in fingers:
        a, b = P(fx0, fy0), P(fx1, fy1)
        th = max(1, int(round(2 * rad / cm_per_px)))
        cv2.line(
            img,
            (int(round(a[0] * 16)), int(round(a[1] * 16))),
            (int(round(b[0] * 16)), int(round(b[1] * 16))),
            col,
            th,
            cv2.LINE_AA,
            4,
        )
    return float(tip[ax])


def _draw_wall(wall: dict, base_img, to_px, cm_per_px: float, H: int, W: int, xx, yy):
    """The wall's static layer and its mask: a pool wall's coping (from the strip's inner line
    to the frame's edge) or a lane rope of floats along the strip."""
    import cv2

    ax, sg = wall["side"]
    rr = np.random.default_rng([int(wall["seed"]), 19, _STREAM["wall"], 1])
    # pixel coordinate of the inner line: pool ax -> pixel (u for x, v for y, v downwards)
    line = np.zeros((1, 2))
    line[0, ax] = wall["inner_cm"]
    q = to_px(line)[0]
    coord = xx if ax == 0 else yy
    pix_in = q[ax]
    outward_px = sg if ax == 0 else -sg  # pool +y is pixel -v
    dist = (coord - pix_in) * outward_px  # >0 beyond the inner line, toward the frame edge
    layer = np.zeros((H, W, 3), np.float32)
    mask = np.zeros((H, W), np.float32)
    if wall["style"] == "wall":
        lvl = float(rr.uniform(170, 215))
        layer[:] = np.array([lvl - 4, lvl - 1, lvl], np.float32)
        layer += (5 * _blotches(rr, H, W, 10, 1.5))[..., None]
        mask[:] = np.clip(dist + 0.5, 0, 1)
        edge = (dist > 0) & (dist < max(2.0, 1.2 / cm_per_px))
        layer[edge] *= 0.55  # the coping's rounded edge, in shade
    else:
        band_px = wall["band_cm"] / cm_per_px
        mid = 0.5 * band_px
        float_r = min(0.45 * band_px, 5.5 / cm_per_px)
        spacing = 2.1 * float_r
        cols = (
            [(40.0, 40.0, 200.0), (225.0, 225.0, 225.0)]
            if rr.uniform() < 0.5
            else [(40.0, 200.0, 220.0), (60.0, 150.0, 60.0)]
        )
        rope = np.abs(dist - mid) < max(1.0, 0.6 / cm_per_px)
        layer[rope] = (60.0, 60.0, 60.0)
        mask[rope] = 1.0
        along = np.arange(-spacing, (W if ax == 1 else H) + spacing, spacing) + rr.uniform(0, spacing)
        fl = np.zeros((H, W, 3), np.float32)
        fm = np.zeros((H, W), np.float32)
        for j, p in enumerate(along):
            cpx = pix_in + outward_px * mid
            ctr = (p, cpx) if ax == 1 else (cpx, p)
            ctr16 = (int(round(ctr[0] * 16)), int(round(ctr[1] * 16)))
            axes = (int(round(float_r * 16)), int(round(0.8 * float_r * 16)))
            angle = 90.0 if ax == 1 else 0.0
            cv2.ellipse(fl, ctr16, axes, angle, 0, 360, cols[j % 2], -1, cv2.LINE_AA, 4)
            cv2.ellipse(fm, ctr16, axes, angle, 0, 360, 1.0, -1, cv2.LINE_AA, 4)
        sel = fm > 0
        layer[sel] = fl[sel] / np.maximum(fm[sel], 1e-6)[:, None]
        mask = np.maximum(mask, fm)
    return layer, np.clip(mask, 0, 1)

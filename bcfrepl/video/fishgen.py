"""A second, independent generator of overhead swimming footage with exact truth (Sec. 5.2, Fig. 6b).

The video analysis was built on clips from :mod:`bcfrepl.video.synth` (MuJoCo, the
rigid-link robot of our parameter set, red and green markers). This module draws other
swimmers directly with OpenCV, so that the analysis can be checked on footage it was not
built from. It shares no code with ``synth``, ``track`` or ``analyze``: it imports only
numpy and OpenCV, and its truth comes from its own equations, not from the analysis
functions (a test checks both).

The swimmer. A body of length L (nose to fin tip) parametrised by arclength s in [0, L]
carries a travelling wave of lateral displacement

    y(s, t) = A(s) sin(2 pi (s / lambda - f t) + phi0),   A(s) = A_tail (a0 + (1 - a0) (s / L)^p),

and its along-body coordinate follows from inextensibility, x(s, t) = U t - integral_0^s
sqrt(1 - y_s^2) ds', so s stays the true arclength in every frame. The nose advances at
exactly U along the heading. Kinds:

* ``continuous``: the whole centre line is the curve above;
* ``chain``: a rigid head and rigid links whose joints lie on the curve (straight links
  between them), then the fin.

Both end in a fan-shaped fin (it widens to the trailing edge) whose centre line is the
wave's last part, so the fin bends. The truth, from the equations: tail-beat frequency f,
speed U, fin-track wavelength U / f (the fin tip advances U per period), body wavelength
lambda (the phase of y falls by 2 pi per lambda of arclength), tail-beat amplitude A_tail
(the fin tip's lateral excursion), body length L.

The nuisances, all drawn from one seed: blue water with thin tile grout lines and moving
ripples (refraction warp and caustic brightness), specular glints, uneven light, motion blur
(the fish drawn at several instants across the exposure and averaged), sensor noise, and the
codec (MPEG-4 part 2 through OpenCV's ``VideoWriter``, not the suite's PyAV writer).
Markers (discs on the head centre and the fin tip) in named colours are optional.

The camera looks straight down; the sidecar ``CLIP.json`` holds ``cm_per_px`` (a calibration
file for ``bcfrepl video analyze``), the truth and the drawn parameters.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

#: marker colours (BGR) the generator draws; the analyser's names are its own
MARKER_BGR = {
    "red": (30, 30, 215),
    "green": (40, 190, 40),
    "yellow": (30, 220, 235),
    "white": (245, 245, 245),
    "magenta": (200, 40, 210),
    "orange": (20, 130, 245),
    "black": (20, 20, 20),
}
#: body colours (BGR), none of them blue
BODY_BGR = ((110, 115, 120), (45, 110, 200), (50, 75, 115), (60, 60, 62), (70, 120, 110), (150, 160, 175))


@dataclass(frozen=True)
class Swimmer:
    """The swimmer's equations (lengths in cm, along the arclength)."""

    body_length_cm: float = 45.0  #: L, nose to fin tip
    wavelength_cm: float = 30.0  #: lambda of y(s, t)
    speed_cm_s: float = 20.0  #: U, the nose's speed along the heading
    freq_hz: float = 1.0  #: f
    heading_deg: float = 0.0  #: direction of travel in the pool frame (x right, y up)
    tail_amp_cm: float = 4.0  #: A_tail = A(L)
    head_amp_frac: float = 0.2  #: a0 = A(0) / A(L)
    envelope_power: float = 2.0  #: p
    phase0_rad: float = 0.0  #: phi0
    kind: str = "continuous"  #: 'continuous' | 'chain'
    n_links: int = 6  #: chain: rigid links between the head and the fin
    head_length_cm: float = 10.0  #: the rigid head of a chain; the head marker sits at its middle
    fin_length_cm: float = 7.0  #: the fin along the body
    max_width_cm: float = 6.0  #: the body's widest
    peduncle_frac: float = 0.22  #: width at the fin's base / max width
    fin_span_cm: float = 6.0  #: the fan's trailing edge, across
    body_bgr: tuple = (110, 115, 120)
    head_marker: str | None = None  #: a colour of MARKER_BGR, or None
    tail_marker: str | None = None

    def amplitude_cm(self, s):
        s = np.asarray(s, float)
        return self.tail_amp_cm * (
            self.head_amp_frac + (1 - self.head_amp_frac) * (s / self.body_length_cm) ** self.envelope_power
        )

    def truth(self) -> dict:
        """The quantities the analysis measures, from the equations."""
        return {
            "tail_beat_hz": self.freq_hz,
            "speed_cm_s": self.speed_cm_s,
            "track_wavelength_cm": self.speed_cm_s / self.freq_hz,
            "body_wavelength_cm": self.wavelength_cm,
            "amplitude_cm": self.tail_amp_cm,
            "heading_deg": (self.heading_deg + 180) % 360 - 180,
            "body_length_cm": self.body_length_cm,
        }

    def centreline_cm(self, t_s: float, n: int = 240) -> tuple[np.ndarray, np.ndarray]:
        """Arclengths s (n,) and body-frame points (n, 2): along the heading (nose at U t), lateral."""
        L = self.body_length_cm
        s = np.linspace(0.0, L, n)
        k = 2 * np.pi / self.wavelength_cm
        ph = k * s - 2 * np.pi * self.freq_hz * t_s + self.phase0_rad
        A = self.amplitude_cm(s)
        dA = (
            self.tail_amp_cm * (1 - self.head_amp_frac) * self.envelope_power * (s / L) ** (self.envelope_power - 1) / L
        )
        y = A * np.sin(ph)
        ys = dA * np.sin(ph) + A * k * np.cos(ph)
        if np.max(np.abs(ys)) >= 0.97:
            raise ValueError("the wave is too steep for an inextensible body (max |dy/ds| >= 0.97)")
        c = np.sqrt(1 - ys**2)
        x = self.speed_cm_s * t_s - np.concatenate([[0.0], np.cumsum(0.5 * (c[1:] + c[:-1]) * np.diff(s))])
        return s, np.stack([x, y], 1)

    def outline_cm(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Polygon (M, 2) of the silhouette in the body frame, and the centre line (n, 2) drawn."""
        s, P = self.centreline_cm(t_s)
        L = self.body_length_cm
        if self.kind == "chain":  # joints on the curve, straight links between them
            fin0 = L - self.fin_length_cm
            nodes = np.concatenate(
                [[0.0, self.head_length_cm], np.linspace(self.head_length_cm, fin0, self.n_links + 1)[1:]]
            )
            Q = np.stack([np.interp(nodes, s, P[:, 0]), np.interp(nodes, s, P[:, 1])], 1)
            keep = s > fin0
            # sample the straight links densely so the width profile is drawn along them
            dense = []
            for a, b in zip(Q[:-1], Q[1:]):
                for u in np.linspace(0, 1, 12, endpoint=False):
                    dense.append(a + u * (b - a))
            P = np.vstack([np.array(dense), Q[-1:], P[keep]])
            seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
            s = np.concatenate([[0.0], np.cumsum(seg)])
            s = s * (L / s[-1])  # the width profile by fraction of the length
        w = self.width_cm(s)
        d = np.gradient(P, axis=0)
        d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-12
        nrm = np.stack([-d[:, 1], d[:, 0]], 1)
        left, right = P + nrm * (w / 2)[:, None], P - nrm * (w / 2)[:, None]
        return np.vstack([left, right[::-1]]), P

    def width_cm(self, s) -> np.ndarray:
        """Plan-view width along the body: a rounded nose, the widest at 25 % of the length, a
        taper to the peduncle, then the fan of the fin widening to ``fin_span_cm``."""
        s = np.asarray(s, float)
        L, W = self.body_length_cm, self.max_width_cm
        fin0 = L - self.fin_length_cm
        xm = 0.25 * L
        w = np.empty_like(s)
        a = s <= xm
        w[a] = W * np.sqrt(np.clip(1 - ((xm - s[a]) / xm) ** 2, 0, 1))
        b = (s > xm) & (s <= fin0)
        u = (s[b] - xm) / (fin0 - xm)
        w[b] = W * (1 - (1 - self.peduncle_frac) * (3 * u**2 - 2 * u**3))
        c = s > fin0
        v = (s[c] - fin0) / self.fin_length_cm
        w[c] = W * self.peduncle_frac + (self.fin_span_cm - W * self.peduncle_frac) * v**1.5
        w[-1] = w[-2] if len(w) > 1 else w[-1]
        return np.maximum(w, 0.3)


def random_swimmer(rng: np.random.Generator, markers: bool | None = None) -> Swimmer:
    """Parameters drawn over these ranges: body length 30 - 60 cm, lambda 15 - 60 cm,
    speed 5 - 45 cm/s, 0.7 - 1.6 Hz, heading 0 - 360 deg; continuous bodies or rigid-link
    chains; with markers of various colours or none (``markers`` None: either, at random)."""
    L = float(rng.uniform(30, 60))
    lam = float(rng.uniform(15, 60))
    p = float(rng.uniform(1.5, 3.0))
    # a tail amplitude of 6 - 11 % of the length, kept below the slope an inextensible body allows
    a_max = 0.75 / (2 * np.pi / lam + p / L)
    amp = float(min(rng.uniform(0.06, 0.11) * L, a_max))
    kind = "chain" if rng.uniform() < 0.35 else "continuous"
    W = float(rng.uniform(0.10, 0.16) * L)
    head_len = float(rng.uniform(0.18, 0.28) * L)
    fin_len = float(rng.uniform(0.12, 0.2) * L)
    n_links = int(np.clip(round((L - head_len - fin_len) / max(lam / 5, 3.0)), 3, 10))
    if markers is None:
        markers = bool(rng.uniform() < 0.5)
    hm = tm = None
    if markers:
        names = [n for n in MARKER_BGR]
        hm = names[int(rng.integers(len(names)))]
        tm = names[int(rng.integers(len(names)))] if rng.uniform() < 0.6 else None
    body = BODY_BGR[int(rng.integers(len(BODY_BGR)))]
    span = float(rng.uniform(0.8, 1.4) * W)
    # the fan must not fold over itself where the wave bends it most: half its span at most
    # half the smallest radius of curvature of the centre line, 1 / (A_tail k^2)
    span = min(span, 1.0 / (amp * (2 * np.pi / lam) ** 2))
    return Swimmer(
        body_length_cm=L,
        wavelength_cm=lam,
        speed_cm_s=float(rng.uniform(5, 45)),
        freq_hz=float(rng.uniform(0.7, 1.6)),
        heading_deg=float(rng.uniform(0, 360)),
        tail_amp_cm=amp,
        head_amp_frac=float(rng.uniform(0.08, 0.3)),
        envelope_power=p,
        phase0_rad=float(rng.uniform(0, 2 * np.pi)),
        kind=kind,
        n_links=n_links,
        head_length_cm=head_len,
        fin_length_cm=fin_len,
        max_width_cm=W,
        peduncle_frac=float(rng.uniform(0.25, 0.4)),
        fin_span_cm=max(span, 0.5 * W),
        body_bgr=tuple(int(v) for v in body),
        head_marker=hm,
        tail_marker=tm,
    )


@dataclass(frozen=True)
class Scene:
    """How the swimmer is filmed; every nuisance can be switched off (0)."""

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


def default_duration_s(sw: Swimmer, cycles: float = 3.3, max_travel_cm: float = 150.0) -> float:
    """A clip of about ``cycles`` tail beats, shortened so the swimmer travels at most
    ``max_travel_cm`` (but never below 3 beats)."""
    d = cycles / sw.freq_hz
    d = min(d, max_travel_cm / sw.speed_cm_s)
    return float(max(d, 3.0 / sw.freq_hz))


def render(sw: Swimmer, scene: Scene, out, progress: bool = False) -> dict:
    """Draw the clip to ``out`` (.mp4 or .avi) and write ``out``.json (calibration + truth).
    Returns that document."""
    import cv2

    rng = np.random.default_rng(scene.seed)
    W, H, fps = scene.width_px, scene.height_px, scene.fps
    n_frames = int(round(scene.duration_s * fps))
    h = math.radians(sw.heading_deg)
    e = np.array([math.cos(h), math.sin(h)])
    nvec = np.array([-e[1], e[0]])
    # the region swept by the body over the clip (sampled), framed with a margin
    pts = []
    for t in np.linspace(-scene.shutter_frames / fps, scene.duration_s, 12):
        _, P = sw.centreline_cm(t, 60)
        pts.append(P[:, :1] * e + P[:, 1:] * nvec)
    pts = np.vstack(pts)
    lo = pts.min(0) - scene.margin_cm - sw.max_width_cm
    hi = pts.max(0) + scene.margin_cm + sw.max_width_cm
    cm_per_px = float(max((hi[0] - lo[0]) / (W - 1), (hi[1] - lo[1]) / (H - 1)))
    centre = 0.5 * (lo + hi)
    # pool (x, y) cm <-> pixel (u right, v down): pool = (u s, -v s) (the scale calibration's convention)
    origin = centre - np.array([(W - 1) / 2 * cm_per_px, -(H - 1) / 2 * cm_per_px])

    def to_px(xy):
        rel = (xy - origin) / cm_per_px
        return np.stack([rel[:, 0], -rel[:, 1]], 1)

    # the pool floor: blue tiles with light grout lines, slow colour variation
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    base = np.empty((H, W, 3), np.float32)
    tint = rng.uniform(-1, 1, 3) * np.array([12, 10, 6])
    base[:] = np.array([165.0, 112.0, 45.0]) + tint
    var = cv2.GaussianBlur(rng.normal(0, 1, (H // 16 + 1, W // 16 + 1)).astype(np.float32), (0, 0), 2)
    var = cv2.resize(var, (W, H)) * 6
    base += var[..., None]
    tile_px = 12.5 / cm_per_px
    if tile_px >= 6:
        ox, oy = rng.uniform(0, tile_px, 2)
        grout = (((xx + ox) % tile_px) < 1.0) | (((yy + oy) % tile_px) < 1.0)
        base[grout] = base[grout] * 0.55 + np.array([200.0, 190.0, 170.0]) * 0.45
    gain = 1 + scene.uneven_light * (0.5 * (xx / W - 0.5) + 0.5 * (yy / H - 0.5) * rng.choice([-1, 1]))
    base *= gain[..., None]  # uneven light (the swimmer is drawn in the light of its place, below)
    noise = [rng.standard_normal((H, W, 3), dtype=np.float32) * np.float32(scene.noise_sigma) for _ in range(5)]
    # ripples: three travelling plane waves
    waves = [
        (rng.uniform(0, 2 * np.pi), rng.uniform(40, 120), rng.uniform(0.3, 0.8), rng.uniform(0, 2 * np.pi))
        for _ in range(3)
    ]  # (direction, wavelength px, Hz, phase)
    glints = [None] * scene.glints
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*scene.codec), fps, (W, H))
    if not writer.isOpened():
        raise ValueError(f"{out}: OpenCV cannot write {scene.codec}")
    sub = max(1, scene.blur_subframes)
    # ripples are computed on a coarse grid (they are smooth) and interpolated up
    q = 4
    yq, xq = np.mgrid[0:H:q, 0:W:q].astype(np.float32)
    for i in range(n_frames):
        t = i / fps
        ripple = np.zeros(yq.shape, np.float32)
        dx = np.zeros(yq.shape, np.float32)
        for ang, wl_px, f_r, ph in waves:
            arg = (2 * np.pi / wl_px) * (xq * math.cos(ang) + yq * math.sin(ang)) - 2 * np.pi * f_r * t + ph
            ripple += np.sin(arg)
            dx += np.cos(arg)
        ripple = cv2.resize(ripple, (W, H), interpolation=cv2.INTER_LINEAR)
        img = base * (1 + scene.caustics / 3 * ripple)[..., None]
        if scene.ripple_px > 0:
            d = cv2.resize(dx, (W, H), interpolation=cv2.INTER_LINEAR) * (scene.ripple_px / 3)
            img = cv2.remap(img, xx + d, yy + d * 0.6, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        # the swimmer (and its markers), drawn at several instants across the exposure and
        # averaged (inside the box they sweep)
        shapes = []
        for k in range(sub):
            tk = t - (scene.shutter_frames / fps) * (k / (sub - 1) if sub > 1 else 0.0)
            poly, P = sw.outline_cm(tk)
            s_c, Pc = sw.centreline_cm(tk)
            shapes.append(
                (
                    to_px(poly[:, :1] * e + poly[:, 1:] * nvec),
                    to_px(P[:, :1] * e + P[:, 1:] * nvec),
                    s_c,
                    to_px(Pc[:, :1] * e + Pc[:, 1:] * nvec),
                )
            )
        allp = np.vstack([sh[0] for sh in shapes])
        pad = int(scene.marker_radius_cm / cm_per_px) + 4
        u0, v0 = max(int(allp[:, 0].min()) - pad, 0), max(int(allp[:, 1].min()) - pad, 0)
        u1, v1 = min(int(allp[:, 0].max()) + pad + 1, W), min(int(allp[:, 1].max()) + pad + 1, H)
        crop = img[v0:v1, u0:u1]
        acc = np.zeros_like(crop)
        off = np.array([u0, v0], float)
        g_here = float(gain[min(max((v0 + v1) // 2, 0), H - 1), min(max((u0 + u1) // 2, 0), W - 1)])
        col = tuple(float(v) * g_here for v in sw.body_bgr)
        dark = tuple(0.75 * v for v in col)
        thick = max(1, int(round(0.25 * sw.max_width_cm / cm_per_px)))
        r_px = scene.marker_radius_cm / cm_per_px
        for px, mid, s_c, cen in shapes:
            layer = crop.copy()
            cv2.fillPoly(layer, [np.round((px - off) * 16).astype(np.int32)], col, cv2.LINE_AA, shift=4)
            cv2.polylines(
                layer,
                [np.round((mid[: int(0.8 * len(mid))] - off) * 16).astype(np.int32)],
                False,
                dark,
                thick,
                cv2.LINE_AA,
                shift=4,
            )  # a darker stripe along the back
            for which, name in (("head", sw.head_marker), ("tail", sw.tail_marker)):
                if name is None:
                    continue
                at = sw.head_length_cm / 2 if which == "head" else sw.body_length_cm
                c = np.array([np.interp(at, s_c, cen[:, 0]), np.interp(at, s_c, cen[:, 1])]) - off
                rr = r_px if which == "head" else 0.8 * r_px
                cv2.circle(
                    layer,
                    (int(round(c[0] * 16)), int(round(c[1] * 16))),
                    int(round(rr * 16)),
                    tuple(g_here * v for v in MARKER_BGR[name]),
                    -1,
                    cv2.LINE_AA,
                    shift=4,
                )
            acc += layer
        img[v0:v1, u0:u1] = acc / sub
        # glints: short-lived bright specks
        for g in range(len(glints)):
            if glints[g] is None or glints[g][3] <= 0:
                glints[g] = [rng.uniform(0, W), rng.uniform(0, H), rng.uniform(1.0, 3.0), int(rng.integers(2, 8))]
            u, v, r, left = glints[g]
            cv2.circle(img, (int(u), int(v)), int(round(r)), (250.0, 250.0, 250.0), -1, cv2.LINE_AA)
            glints[g][3] = left - 1
        if scene.noise_sigma > 0:
            img += noise[int(rng.integers(len(noise)))]  # a bank of noise frames, drawn from at random
        writer.write(np.clip(img, 0, 255, out=img).astype(np.uint8))
    writer.release()
    # the origin of the scale calibration is the top-left pixel: the pool frame here is shifted by ``origin``
    doc = {
        "generator": "bcfrepl.video.fishgen",
        "cm_per_px": cm_per_px,
        "n_frames": n_frames,
        "fps": fps,
        "size": [W, H],
        "truth": sw.truth(),
        "swimmer": asdict(sw),
        "scene": asdict(scene),
        "pool_origin_cm": origin.tolist(),
    }
    Path(out).with_suffix(".json").write_text(json.dumps(doc, indent=1))
    return doc


@dataclass(frozen=True)
class ClipSet:
    """A declared, seeded set of random clips: clip i draws its swimmer and its nuisances from
    ``seed * 1000 + i``."""

    seed: int
    n: int
    width_px: int = 960
    height_px: int = 540
    markers: bool | None = None
    scene: dict = field(default_factory=dict)

    def clip(self, i: int) -> tuple[Swimmer, Scene]:
        rng = np.random.default_rng(self.seed * 1000 + i)
        sw = random_swimmer(rng, self.markers)
        sc = Scene(
            width_px=self.width_px,
            height_px=self.height_px,
            duration_s=default_duration_s(sw),
            seed=self.seed * 1000 + i,
        )
        return sw, replace(sc, **self.scene)


#: the seed sets: TUNE is what the analysis was tuned on; TEST is the held-out set the tests
#: and the docs' table check. Seeds 2 and 3 were earlier held-out sets, each run once: seed 2
#: found markers taken from glints, seed 3 a head/tail swap and bent fins' tips (both then
#: worked on with the tuning set), so both are spent and seed 4 took their place.
TUNE_SEED = 1
TEST_SEED = 4

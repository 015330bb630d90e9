"""The pool generator's swimmer: its equations, its truth, its outline (see :mod:`bcfrepl.video.fishgen`)."""

from __future__ import annotations

from dataclasses import dataclass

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
        poly, P, _ = self._outline(t_s)
        return poly, P

    def fin_outline_cm(self, t_s: float) -> np.ndarray:
        """Polygon of the fin alone (from its base to the tip), body frame."""
        poly, P, s = self._outline(t_s)
        n = len(P)
        k = int(np.searchsorted(s, self.body_length_cm - self.fin_length_cm))
        left, right = poly[:n], poly[n:][::-1]
        return np.vstack([left[k:], right[k:][::-1]])

    def _outline(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        return np.vstack([left, right[::-1]]), P, s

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

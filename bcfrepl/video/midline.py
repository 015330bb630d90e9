"""The centre line of one frame's silhouette: refined across the body, its far end found on the
outline (a fan-shaped fin's trailing edge), or traced from the head for a thin swimmer (a larva).

The geometry behind :class:`bcfrepl.video.track.Tracker`: :func:`_refine` (the second slicing
pass), :func:`_far_end` and :func:`_redraw_to` (the tail's tip on the outline), :func:`_trace_thin`
(a thin swimmer's centre line on its contrast) and :func:`_grow` (hysteresis: the faint tail kept).
"""

from __future__ import annotations

import math

import numpy as np

#: a thin swimmer's centre line is traced in this many steps per body length ...
TRACE_STEPS = 16


#: ... each turning by at most this much (deg) from the one before
TRACE_MAX_TURN_DEG = 75.0


def _bilinear(img: np.ndarray, q: np.ndarray, padded: np.ndarray | None = None) -> np.ndarray:
    """``img`` at the points q (..., 2) (x, y), bilinear; 0 outside. ``padded``: ``img`` with a
    border of 2 zero pixels, when the caller samples it many times."""
    if padded is None:
        padded = np.pad(img, 2)
    H, W = padded.shape
    x, y = q[..., 0] + 2.0, q[..., 1] + 2.0
    x = np.clip(x, 0.0, W - 1.001)
    y = np.clip(y, 0.0, H - 1.001)
    x0, y0 = x.astype(int), y.astype(int)
    fx, fy = x - x0, y - y0
    a, b = padded[y0, x0], padded[y0, x0 + 1]
    c, d = padded[y0 + 1, x0], padded[y0 + 1, x0 + 1]
    return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d)


def _trace_thin(C: np.ndarray, P: np.ndarray, low: float, ref_len):
    """A thin swimmer's centre line (crop px, nose -> tail tip), traced on its contrast ``C``
    (as tail trackers of larvae do): from the head, the centroid of the pixels of highest
    contrast (a larva's eyes are darkest), along the body in steps of 1/TRACE_STEPS of its
    length, each step to the contrast's centre of mass along an arc ahead (the run of the arc
    above ``low`` nearest straight on), until the arc finds no body; the tip where the
    contrast falls below ``low``; the nose ahead of the head on the body's edge. None when
    the silhouette is too small to trace."""
    if len(P) < 12:
        return None
    Cp = np.pad(C, 2)  # sampled many times below
    ix = P.astype(int)
    vals = C[ix[:, 1], ix[:, 0]]
    k = max(3, int(0.04 * len(P)))
    eye = P[np.argpartition(-vals, k)[:k]].mean(axis=0)
    d_all = np.linalg.norm(P - eye, axis=1)
    L = float(ref_len) if ref_len else 1.1 * float(d_all.max())
    ring = (d_all > 0.12 * L) & (d_all < 0.3 * L)
    if ring.sum() < 3:
        return None
    d = P[ring].mean(axis=0) - eye
    d /= np.linalg.norm(d) + 1e-12
    rel = P - eye
    ahead = rel @ -d
    band = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) < 1.5
    nose = eye - d * (float(ahead[band].max()) + 0.5 if band.any() else 0.0)
    ds = L / TRACE_STEPS
    ang = np.radians(np.arange(-TRACE_MAX_TURN_DEG, TRACE_MAX_TURN_DEG + 0.1, 3.0))
    pts = [eye]
    for _ in range(2 * TRACE_STEPS):
        a0 = math.atan2(d[1], d[0]) + ang
        q = pts[-1] + ds * np.stack([np.cos(a0), np.sin(a0)], 1)
        w = np.clip(_bilinear(C, q, Cp) - low, 0, None)
        if w.max() <= 0:
            break
        on = w > 0
        edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
        r0, r1 = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
        mid = len(ang) // 2
        j = int(np.argmin([0 if a <= mid < b else min(abs(a - mid), abs(b - 1 - mid)) for a, b in zip(r0, r1)]))
        sl = slice(r0[j], r1[j])
        a_new = float(np.sum(w[sl] * a0[sl]) / np.sum(w[sl]))
        d = np.array([math.cos(a_new), math.sin(a_new)])
        nxt = pts[-1] + ds * d
        if len(pts) >= 3 and np.min(np.linalg.norm(np.array(pts[:-2]) - nxt, axis=1)) < 0.6 * ds:
            break  # it would turn back along the body
        pts.append(nxt)
    last = pts[-1]
    step = np.arange(0.5, ds + 0.5, 0.5)
    v = _bilinear(C, last + step[:, None] * d, Cp)
    below = np.nonzero(v < low)[0]
    tip = last + d * (step[below[0]] if below.size else step[-1])
    if len(pts) < 3:
        return None
    return np.vstack([nose, *pts, tip])


def _grow(contrast: np.ndarray, core: np.ndarray, low: float):
    """The component of ``contrast > low`` that holds the ``core`` mask's pixels: (x, y, w, h,
    its mask within that box)."""
    import cv2

    m = ((contrast > low) | core).astype(np.uint8)
    n, lab = cv2.connectedComponents(m, connectivity=8)
    ids = lab[core]
    k = int(np.bincount(ids[ids > 0]).argmax()) if np.any(ids > 0) else 0
    sub = lab == k
    x, y, w, h = cv2.boundingRect(sub.astype(np.uint8))
    return x, y, w, h, sub[y : y + h, x : x + w]


def _mean_rows(a: np.ndarray) -> np.ndarray:
    """``a.mean(axis=0)`` of an (N, 2) float64 array, N > 0: the same numbers (both add the
    rows in order), several times faster (numpy reduces a short last axis slowly)."""
    import cv2

    return cv2.reduce(np.ascontiguousarray(a, dtype=np.float64), 0, cv2.REDUCE_SUM, dtype=cv2.CV_64F)[0] / len(a)


def _roll(a: np.ndarray, k: int) -> np.ndarray:
    """``np.roll(a, -k, axis=0)`` for 0 <= k < len(a) (a loop's points from the k-th on), faster."""
    return np.concatenate((a[k:], a[:k]))


def _far_end(P: np.ndarray, Q: np.ndarray, frac: float, C: np.ndarray) -> np.ndarray:
    """The centre line's last part redrawn to the tail's tip, whatever the tail's shape.

    Slicing across the body hooks the centre line into one corner of a fan-shaped fin when
    the fin is bent (the corner reaches furthest along the slices). Instead: a pivot on the
    centre line ``frac`` of its length before the far end, and an axis from it to the
    centroid of the silhouette beyond it (on a symmetric fin's centre line). The outline's
    backward-facing run: the outline points beyond the pivot whose outward normal is within
    70 deg of the axis (the run reaching farthest), then within 35 deg of that run's own mean
    normal, three times (the edge's direction, for a fin bent against the axis). Across that
    normal the tail's far part spans from one corner to the other: the tip is midway across,
    at the far end. That is the centre of a fan's trailing edge, of a blunt link's end face,
    or the apex of a pointed tail. From the pivot, a quadratic curve leaving along the centre
    line's direction reaches the tip (the fin may bend).

    P: (N, 2) silhouette pixels, Q: (M, 2) centre line nose -> tail, C: (K, 2) the outline
    (OpenCV's external contour, one closed loop)."""
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    S = np.concatenate([[0.0], np.cumsum(seg)])
    a = S[-1] * (1 - frac)
    k = int(np.searchsorted(S, a, side="right"))  # first point beyond the pivot
    k = min(max(k, 1), len(Q) - 1)
    u = (a - S[k - 1]) / max(seg[k - 1], 1e-9)
    pivot = Q[k - 1] + u * (Q[k] - Q[k - 1])
    t = (Q[k] - Q[k - 1]) / max(seg[k - 1], 1e-9)
    rel = P - pivot
    ahead = rel @ t > 0
    if ahead.sum() < 3:
        return Q
    ax = _mean_rows(rel[ahead])
    ax /= np.linalg.norm(ax) + 1e-12
    # outward normals of the outline (tangent over +-3 points, turned away from the inside)
    n = len(C)
    tan = _roll(C, 3 % n) - _roll(C, (n - 3) % n)
    C1 = _roll(C, 1 % n)
    area2 = float(np.sum(C[:, 0] * C1[:, 1] - C1[:, 0] * C[:, 1]))
    sgn = 1.0 if area2 > 0 else -1.0  # orientation of the loop (image axes: v down)
    nrm = sgn * np.stack([tan[:, 1], -tan[:, 0]], 1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
    ahead_c = (C - pivot) @ ax > 0
    pts = None
    for cone_deg in (70.0, 35.0, 35.0, 35.0):  # then around the run's own mean normal: the edge's direction
        back = ahead_c & (nrm @ ax > np.cos(np.radians(cone_deg)))
        run = _longest_far_run(back, C, pivot, ax)
        if run is None:
            break
        pts = C[run]
        ax = _mean_rows(nrm[run])
        ax /= np.linalg.norm(ax) + 1e-12
    if pts is None:
        return Q
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    tip = np.array([np.interp(d[-1] / 2, d, pts[:, 0]), np.interp(d[-1] / 2, d, pts[:, 1])])
    # the outline runs along the silhouette's outer pixel centres: half a pixel short of its edge
    tip = tip + ax * 0.5
    # across the edge's own normal, the tail's far part spans from one corner to the other:
    # the tip is midway across, at the far end (the run's middle leans to the outer corner
    # when a side of a bent fan faces backward too)
    nx = np.array([-ax[1], ax[0]])
    R2 = P - pivot
    pa, qa = R2 @ ax, R2 @ nx
    far = pa > pa.max() - max(0.5 * d[-1], 2.0)
    if far.sum() >= 3:
        qc = 0.5 * (qa[far].min() + qa[far].max())
        band = far & (np.abs(qa - qc) <= 1.0)
        if band.any():
            tip = pivot + ax * (pa[band].max() + 0.5) + nx * qc
    span = np.linalg.norm(tip - pivot)
    ctrl = pivot + t * 0.5 * span
    w = np.linspace(0, 1, 7)[1:, None]
    curve = (1 - w) ** 2 * pivot + 2 * (1 - w) * w * ctrl + w**2 * tip
    return np.vstack([Q[:k], pivot[None], curve])


def _redraw_to(Q: np.ndarray, tip: np.ndarray) -> np.ndarray:
    """A centre line from :func:`_far_end` (its last 6 points the curve from the pivot) with
    that curve redrawn to end at ``tip``."""
    pivot, prev = Q[-7], Q[-8] if len(Q) >= 8 else Q[0]
    t = (pivot - prev) / (np.linalg.norm(pivot - prev) + 1e-12)
    span = np.linalg.norm(tip - pivot)
    ctrl = pivot + t * 0.5 * span
    w = np.linspace(0, 1, 7)[1:, None]
    return np.vstack([Q[:-6], (1 - w) ** 2 * pivot + 2 * (1 - w) * w * ctrl + w**2 * tip])


def _longest_far_run(mask: np.ndarray, C: np.ndarray, pivot: np.ndarray, ax: np.ndarray):
    """Indices (in loop order) of the run of True in the circular ``mask`` over the outline C
    that reaches farthest along ``ax`` from ``pivot`` (None if there is none)."""
    n = len(mask)
    if not mask.any() or mask.all():
        return None
    start = int(np.argmin(mask))  # rotate so the loop starts outside a run
    m2 = _roll(mask, start)
    edges = np.diff(np.concatenate([[0], m2.astype(np.int8), [0]]))
    r0, r1 = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    # each run's reach (its farthest point along ax) at once: maxima over [r0, r1) by reduceat
    proj = np.append(_roll((C - pivot) @ ax, start), -np.inf)
    far = np.maximum.reduceat(proj, np.stack([r0, r1], 1).ravel())[::2] + 0.01 * (r1 - r0)
    j = int(np.argmax(far))  # (the first of equal reaches)
    return (np.arange(r0[j], r1[j]) + start) % n


def _refine(P: np.ndarray, bins: np.ndarray, Q: np.ndarray, K: int) -> np.ndarray:
    """Second pass of the midline: each pixel P (N, 2) projected on the polyline Q (M, 2)
    (the end segments extended as lines), binned by arclength into K slices; each slice's
    mean lateral offset moves the polyline. Returns nose, K slice centres, tail end.

    ``bins`` (N,) are the pixels' first-pass slices: a pixel's nearest segment is searched
    among the three around its slice only (Q[k + 1] is slice k's centre)."""
    d = np.diff(Q, axis=0)  # (M-1, 2)
    ln = np.linalg.norm(d, axis=1) + 1e-9
    u = d / ln[:, None]
    S = np.concatenate([[0.0], np.cumsum(ln)])
    nseg = len(u)
    # (np.minimum / np.maximum in place of np.clip: the same numbers, less overhead per call)
    cand = np.minimum(np.maximum(bins[:, None] + np.array([-1, 0, 1, 2])[None], 0), nseg - 1)  # (N, 4)
    # each pixel relative to its candidate segments' starts, u and v apart (contiguous (N, 4) arrays)
    rx = P[:, 0:1] - Q[:, 0][cand]
    ry = P[:, 1:2] - Q[:, 1][cand]
    ux, uy = u[:, 0][cand], u[:, 1][cand]
    t = rx * ux + ry * uy  # (the dot product, written out: faster)
    lnc = ln[cand]
    tc = np.minimum(np.maximum(t, 0.0), lnc)
    first, last = cand == 0, cand == nseg - 1
    tc = np.where(first, np.minimum(t, lnc), tc)  # before the nose: extend the first segment
    tc = np.where(last, np.maximum(t, 0.0), tc)  # beyond the tail: extend the last
    lat_all = ry * ux - rx * uy
    dist2 = (t - tc) ** 2 + lat_all**2
    # each pixel's nearest candidate, by plain indexing (np.take_along_axis's values, less overhead)
    rows, j = np.arange(len(P)), np.argmin(dist2, axis=1)
    seg = cand[rows, j]
    arc = S[seg] + tc[rows, j]
    lat = lat_all[rows, j]
    a0, a1 = arc.min(), arc.max()
    span = max(a1 - a0, 1e-6)
    idx = np.minimum(((arc - a0) / span * K).astype(np.int64), K - 1)
    cnt = np.bincount(idx, minlength=K)
    ok = cnt > 0
    sa = np.bincount(idx, weights=arc, minlength=K)[ok] / cnt[ok]
    la = np.bincount(idx, weights=lat, minlength=K)[ok] / cnt[ok]

    def at(a, off):
        k = np.minimum(np.maximum(np.searchsorted(S, a, side="right") - 1, 0), nseg - 1)
        base = Q[k] + (a - S[k])[:, None] * u[k]
        nrm = np.stack([-u[k, 1], u[k, 0]], 1)
        return base + off[:, None] * nrm

    mids = at(sa, la)
    if len(mids) < 2:
        ends = at(np.array([a0, a1]), la[[0, -1]])
        return np.vstack([ends[0], mids, ends[1]])
    # the ends continue the line through the two outermost slice centres. (Placing them at
    # the end slice's mean lateral offset hooks the midline sideways: the end face of a
    # link tilted against the slices fills the last slice on one side only.)
    a, b = mids[0], mids[1]
    nose = a + (a - b) / (np.linalg.norm(a - b) + 1e-9) * (sa[0] - a0)
    a, b = mids[-2], mids[-1]
    tail = b + (b - a) / (np.linalg.norm(b - a) + 1e-9) * (a1 - sa[-1])
    return np.vstack([nose, mids, tail])

"""Find the BCFbot against the water in overhead frames: head, fin tip, midline (Sec. 4.2, Fig. 6a - b).

Segmentation works on *blueness*, b = (B - max(R, G)) / (R + G + B): the water and the
pool floor are blue, the robot (white head, orange or grey links, dark fin, coloured
markers) is not. The ratio ignores brightness, so ripples' caustics, shadows and uneven
light leave it alone; saturated glints and thin grout lines are removed by a morphological
opening and by keeping the body's connected component. The threshold is a fixed fraction
of the water's own blueness, measured on the first frame.

Per frame, inside a region of interest around the last detection (the whole frame, at a
quarter of the resolution, when the robot is lost):

* markers, when present: a red disc on the head centre and a green one on the fin tip
  (hue windows in HSV); a marker seen in one frame and not in the next falls back to
  the silhouette for that frame;
* the body's principal axis from the silhouette's pixels; the head end is the end with
  the head marker or, without markers, the wider end (the head is three times as wide as
  the links), kept consistent from frame to frame;
* the midline: the silhouette sliced across the axis in ``n_slices`` bins, each slice's
  centre a midline point, the nose and the tail end (fin marker, or the silhouette's far
  end, on the line through the last two slice centres) closing it.

Output per frame, pixel coordinates (OpenCV convention): :class:`FrameTrack`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrackConfig:
    """Tuning of the tracker (defaults fit the BCFbot in a blue pool)."""

    water_fraction: float = 0.4  #: a pixel is robot when its blueness < this x the water's
    n_slices: int = 24  #: slices across the body axis -> midline points
    roi_margin: float = 0.12  #: ROI margin around the last detection, x body length
    markers: str = "auto"  #: 'auto' (use when seen), 'off' (silhouette only)
    min_area_frac: float = 0.35  #: a detection smaller than this x the reference area is rejected
    head_frac: float = 0.2  #: fraction of the body length at each end compared to find the head
    refine: bool = True  #: second pass: slice across the first midline itself, not the principal axis
    refine_stride: int = 2  #: every n-th silhouette pixel in the second pass
    half_res_from_px: int = 960  #: frames at least this wide are segmented at half resolution (0: never)


@dataclass
class FrameTrack:
    """One frame's detection, pixel coordinates (u right, v down)."""

    midline_px: np.ndarray  #: (K, 2) nose -> tail end
    head_px: np.ndarray  #: (2,) head centre (marker) or NaN (from the midline later)
    head_marker: bool
    fin_marker: bool
    area_px: int
    bbox: tuple  #: (u0, v0, u1, v1) of the silhouette


def blueness_mask(bgr: np.ndarray, thr: float) -> np.ndarray:
    """uint8 mask (255 = not water): (B - max(R, G)) < thr (R + G + B)."""
    import cv2
    b, g, r = cv2.split(bgr)
    b16 = b.astype(np.int16)
    mx = cv2.max(g, r).astype(np.int16)
    s = cv2.add(cv2.add(b.astype(np.float32), g.astype(np.float32)), r.astype(np.float32))
    diff = (b16 - mx).astype(np.float32)
    return ((diff < thr * s + 0.5) * 255).astype(np.uint8)


def water_blueness(bgr: np.ndarray) -> float:
    """Median blueness of a frame (the robot covers a small part of it)."""
    small = bgr[::4, ::4].astype(np.float32)
    b, g, r = small[..., 0], small[..., 1], small[..., 2]
    return float(np.median((b - np.maximum(g, r)) / (b + g + r + 1.0)))


class Tracker:
    """Stateful per-clip tracker; call :meth:`track` on consecutive frames."""

    def __init__(self, first_frame: np.ndarray, config: TrackConfig = TrackConfig()):
        import cv2
        self.c = config
        self.H, self.W = first_frame.shape[:2]
        self.water_b = water_blueness(first_frame)
        if not self.water_b > 0.02:
            raise ValueError(f"the background is not blue water (median blueness {self.water_b:.3f})")
        self.thr = config.water_fraction * self.water_b
        self.kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        self.ref_area = None  # silhouette area of the first good detections
        self.ref_len = None  # body length in pixels (nose to tail end)
        self.prev: FrameTrack | None = None
        self.use_markers = config.markers != "off"
        # the silhouette is segmented at half resolution on large frames (each midline point
        # still averages hundreds of pixels); markers are always found at full resolution
        self.sil_scale = 0.5 if (config.half_res_from_px and self.W >= config.half_res_from_px) else 1.0

    # --- search ---------------------------------------------------------------------------
    def _roi(self):
        if self.prev is None or self.ref_len is None:
            return None
        m = int(self.c.roi_margin * self.ref_len) + 8
        u0, v0, u1, v1 = self.prev.bbox
        return max(u0 - m, 0), max(v0 - m, 0), min(u1 + m, self.W), min(v1 + m, self.H)

    def _coarse(self, bgr):
        """Whole frame at 1/4 resolution: bounding box of the largest non-water blob."""
        import cv2
        small = cv2.resize(bgr, (self.W // 4, self.H // 4), interpolation=cv2.INTER_AREA)
        mask = cv2.morphologyEx(blueness_mask(small, self.thr), cv2.MORPH_OPEN, self.kernel)
        n, lab, st, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        i = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
        if st[i, cv2.CC_STAT_AREA] < 12:
            return None
        x, y, w, h = st[i, :4]
        pad = max(w, h) // 2 + 4
        return (max(4 * (x - pad), 0), max(4 * (y - pad), 0), min(4 * (x + w + pad), self.W), min(4 * (y + h + pad), self.H))

    def track(self, bgr: np.ndarray) -> FrameTrack | None:
        """Detect the robot in one frame; None when it is not found."""
        roi = self._roi()
        res = self._detect(bgr, roi) if roi is not None else None
        if res is None:
            roi = self._coarse(bgr)
            if roi is None:
                self.prev = None
                return None
            res = self._detect(bgr, roi)
        self.prev = res
        if res is not None:
            L = float(np.sum(np.linalg.norm(np.diff(res.midline_px, axis=0), axis=1)))
            if self.ref_area is None:
                self.ref_area, self.ref_len = res.area_px, L
            else:  # slow running estimates
                self.ref_area = 0.95 * self.ref_area + 0.05 * res.area_px
                self.ref_len = 0.95 * self.ref_len + 0.05 * L
        return res

    # --- one frame --------------------------------------------------------------------------
    def _markers(self, crop, origin):
        """Centroids (crop pixels) of the red (head) and green (fin-tip) marker blobs, or None.

        Each is searched in a window around where it was in the last frame (the whole crop
        when it was not seen)."""
        import cv2
        u0, v0 = origin
        prev = self.prev
        out = []
        r = int(0.12 * (self.ref_len or 0)) + 16
        for which in ("head", "fin"):
            x0, y0, x1, y1 = 0, 0, crop.shape[1], crop.shape[0]
            if prev is not None and self.ref_len is not None:
                last = prev.head_px if which == "head" and prev.head_marker else (
                    prev.midline_px[-1] if which == "fin" and prev.fin_marker else None)
                if last is not None:
                    cu, cv = int(last[0]) - u0, int(last[1]) - v0
                    x0, y0 = max(cu - r, 0), max(cv - r, 0)
                    x1, y1 = min(cu + r, crop.shape[1]), min(cv + r, crop.shape[0])
            if x1 - x0 < 3 or y1 - y0 < 3:
                out.append(None)
                continue
            hsv = cv2.cvtColor(crop[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
            if which == "head":
                m = cv2.bitwise_or(cv2.inRange(hsv, (0, 130, 70), (7, 255, 255)),
                                   cv2.inRange(hsv, (173, 130, 70), (180, 255, 255)))
            else:
                m = cv2.inRange(hsv, (45, 110, 60), (85, 255, 255))
            n, lab, st, cen = cv2.connectedComponentsWithStats(m, connectivity=8)
            if n <= 1:
                out.append(None)
                continue
            i = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
            # a disc is a compact blob; the thin green fringe that 4:2:0 chroma (H.264) leaves
            # where an orange link meets blue water is not
            if st[i, cv2.CC_STAT_AREA] < 12 or st[i, cv2.CC_STAT_AREA] < 0.4 * st[i, 2] * st[i, 3]:
                out.append(None)
                continue
            # saturation-weighted centroid of the blob's pixels (sub-pixel)
            x, y, w, h = st[i, :4]
            sub = (lab[y:y + h, x:x + w] == i).astype(np.float32) * hsv[y:y + h, x:x + w, 1].astype(np.float32)
            mom = cv2.moments(sub)
            if mom["m00"] <= 0:
                out.append(None)
                continue
            out.append(np.array([x0 + x + mom["m10"] / mom["m00"], y0 + y + mom["m01"] / mom["m00"]]))
        return out

    def _detect(self, bgr, roi) -> FrameTrack | None:
        import cv2
        u0, v0, u1, v1 = roi
        crop = bgr[v0:v1, u0:u1]
        if crop.size == 0:
            return None
        f = self.sil_scale
        small = crop if f == 1 else cv2.resize(crop, (max((u1 - u0) // 2, 1), max((v1 - v0) // 2, 1)),
                                               interpolation=cv2.INTER_AREA)
        mask = cv2.morphologyEx(blueness_mask(small, self.thr), cv2.MORPH_OPEN, self.kernel)
        n, lab, st, cen = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        areas = st[1:, cv2.CC_STAT_AREA]
        best = 1 + int(np.argmax(areas))
        area = int(st[best, cv2.CC_STAT_AREA] / (f * f))
        if self.ref_area is not None and area < self.c.min_area_frac * self.ref_area:
            return None
        if self.ref_area is None and area < 200:
            return None
        x, y, w, h = st[best, :4]
        ys, xs = np.nonzero(lab[y:y + h, x:x + w] == best)
        P = np.stack([xs + x, ys + y], 1).astype(np.float64)
        if f != 1:  # centres of the half-resolution pixels in full-resolution pixels
            P = P / f + (1 / f - 1) / 2
            x, y, w, h = int(x / f), int(y / f), int(np.ceil(w / f)), int(np.ceil(h / f))
        head_m = fin_m = None
        if self.use_markers:
            head_m, fin_m = self._markers(crop, (u0, v0))
        # principal axis
        mean = P.mean(axis=0)
        C = np.cov((P - mean).T)
        evals, evecs = np.linalg.eigh(C)
        e = evecs[:, 1]
        s = (P - mean) @ e
        smin, smax = s.min(), s.max()
        L = smax - smin
        if L < 8:
            return None
        # which end is the head: the head marker, else the wider end kept where it was (a fin
        # marker alone does not decide it: one false green blob near the head would flip the body)
        if head_m is not None:
            head_first = (head_m - mean) @ e < 0
        else:
            k = self.c.head_frac * L
            n_lo = int(np.count_nonzero(s < smin + k))
            n_hi = int(np.count_nonzero(s > smax - k))
            head_first = n_lo >= n_hi
            if self.prev is not None:  # keep the head where it was (the ends do not swap)
                prev_nose = self.prev.midline_px[0] - np.array([u0, v0])
                lo_pt = mean + smin * e
                hi_pt = mean + smax * e
                if min(np.linalg.norm(lo_pt - prev_nose), np.linalg.norm(hi_pt - prev_nose)) < 0.25 * L:
                    head_first = np.linalg.norm(lo_pt - prev_nose) < np.linalg.norm(hi_pt - prev_nose)
        if not head_first:
            e = -e
            s = -s
            smin, smax = -smax, -smin
        nvec = np.array([-e[1], e[0]])
        lat = (P - mean) @ nvec
        K = self.c.n_slices
        idx = np.minimum(((s - smin) / L * K).astype(np.int64), K - 1)
        cnt = np.bincount(idx, minlength=K)
        ok = cnt > 0
        sl = np.bincount(idx, weights=s, minlength=K)[ok] / cnt[ok]
        ll = np.bincount(idx, weights=lat, minlength=K)[ok] / cnt[ok]
        pts = mean + np.outer(sl, e) + np.outer(ll, nvec)
        nose = mean + smin * e + ll[0] * nvec
        tail = mean + smax * e + ll[-1] * nvec
        rough = np.vstack([nose, pts, tail])
        if self.c.refine and len(rough) >= 4 and ok.all():
            st_ = self.c.refine_stride
            rough = _refine(P[::st_], idx[::st_], rough, K)
        poly = [rough]
        fin_used = False
        tail = rough[-1]
        if fin_m is not None and (fin_m - tail) @ e > -0.1 * L:
            if (fin_m - tail) @ e > 1.0:
                poly.append(fin_m[None])
            else:
                poly[-1] = np.vstack([rough[:-1], fin_m[None]])
            fin_used = True
        mid = np.vstack(poly) + np.array([u0, v0])
        head = head_m + np.array([u0, v0]) if head_m is not None else np.array([np.nan, np.nan])
        bx = (u0 + x, v0 + y, u0 + x + w, v0 + y + h)
        if fin_used:
            fu, fv = mid[-1]
            bx = (min(bx[0], int(fu)), min(bx[1], int(fv)), max(bx[2], int(fu) + 1), max(bx[3], int(fv) + 1))
        return FrameTrack(mid, head, head_m is not None, fin_used, area, bx)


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
    cand = np.clip(bins[:, None] + np.array([-1, 0, 1, 2])[None], 0, nseg - 1)  # (N, 4)
    rel = P[:, None, :] - Q[cand]  # (N, 4, 2)
    uc = u[cand]
    t = (rel * uc).sum(-1)
    lnc = ln[cand]
    tc = np.clip(t, 0.0, lnc)
    first, last = cand == 0, cand == nseg - 1
    tc = np.where(first, np.minimum(t, lnc), tc)  # before the nose: extend the first segment
    tc = np.where(last, np.maximum(t, 0.0), tc)  # beyond the tail: extend the last
    lat_all = rel[..., 1] * uc[..., 0] - rel[..., 0] * uc[..., 1]
    dist2 = (t - tc) ** 2 + lat_all ** 2
    j = np.argmin(dist2, axis=1)
    r = np.arange(len(P))
    seg = cand[r, j]
    arc = S[seg] + tc[r, j]
    lat = lat_all[r, j]
    a0, a1 = arc.min(), arc.max()
    span = max(a1 - a0, 1e-6)
    idx = np.minimum(((arc - a0) / span * K).astype(np.int64), K - 1)
    cnt = np.bincount(idx, minlength=K)
    ok = cnt > 0
    sa = np.bincount(idx, weights=arc, minlength=K)[ok] / cnt[ok]
    la = np.bincount(idx, weights=lat, minlength=K)[ok] / cnt[ok]

    def at(a, off):
        k = np.clip(np.searchsorted(S, a, side="right") - 1, 0, nseg - 1)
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

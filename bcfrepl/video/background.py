"""A background model learned from the clip itself: which pixels are the swimmer (Sec. 4.2, 5.2).

Nothing is assumed of the water's colour or of the light. From the first frames of a clip
(:data:`LEARN_SECONDS`, at most :data:`LEARN_FRAMES` of them) the model learns:

* a **static background image** ``S``: per pixel, the temporal median of those frames,
  with each frame's swimmer replaced by that frame's *spatial* background (a median filter
  far wider than a body, at 1/8 resolution). Where the swimmer moves across the view, ``S``
  is the floor itself (tile lines, walls, lane ropes, a vignette and static debris all
  vanish from the difference); under a swimmer that holds station (a flow tank) it is the
  spatial estimate, so the body is never taken for background;
* the **method**, from the data:

  - ``chroma``: the distance of a pixel's chromaticity ``(B, G, R) / (B + G + R)`` from the
    background's at that pixel, in units of the background's saturation (its distance from
    grey). Brightness-invariant, so caustics, shadows and auto-exposure leave it alone; used
    when the background is coloured (saturation >= :data:`MIN_SATURATION`: blue or green
    water) and the swimmer stands out more in colour than in brightness (contrast to noise
    in the learning frames), and on a grey background only when nothing stands out in
    brightness (a coloured swimmer as bright as a grey floor);
  - ``luma``: the relative brightness difference ``polarity x (1 - Y / (g_t S_Y))`` against
    the background's brightness, for grey, white, monochrome, back-lit or IR footage and for
    a swimmer of the water's own hue. The **polarity** (a dark swimmer on light water or a
    light one on dark water) is the sign of the largest compact deviation in the learning
    frames;

* the **threshold**: ``chroma`` keeps a fixed fraction of the background's saturation
  (a pixel is the swimmer when its chromaticity is more than ``1 - water_fraction`` of
  the way from the water's towards grey or beyond); ``luma`` starts at half the swimmer's
  contrast in the learning frames (never below ``NOISE_Z`` robust standard deviations of
  the background's) and is then set per frame at half the contrast of the body found in the
  frame before, bounded below by that frame's own noise.

Per frame (:meth:`Background.begin_frame`, on a sparse grid of the frame) the model follows
exposure and white-balance drift: a gain on ``S``'s brightness (the median of ``Y / S_Y``)
and an offset of its chromaticity (the median difference). :meth:`Background.mask` then
returns the swimmer mask (uint8, 255 = swimmer) of any crop of the frame at any of the
tracker's resolutions; a region of interest (``--roi`` polygon, ``--mask`` file) zeroes
everything outside it before any of this.

:meth:`Background.describe` is what ``bcfrepl video analyze --json`` reports under
``segmentation``: the method, the polarity, how ``S`` was learned, the thresholds.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass

import numpy as np

#: frames the background is learned from: those of the first LEARN_SECONDS, at most LEARN_FRAMES
LEARN_SECONDS = 2.0
LEARN_FRAMES = 10
#: the background is learned and kept at about this width (px; a quarter of 1280), then
#: resampled to each of the tracker's resolutions
LEARN_WIDTH_PX = 320
#: exposure and white balance drift slowly: they are re-measured every DRIFT_EVERY frames
DRIFT_EVERY = 3
#: a background is coloured (the chroma method can work) from this chromatic saturation
#: (distance of (B, G, R) / (B + G + R) from grey, 1/3 each): blue pool water is ~0.25, grey 0
MIN_SATURATION = 0.04
#: the luma threshold is never below this many robust standard deviations of the background
NOISE_Z = 5.0
#: the luma threshold is this fraction of the body's contrast (half way from the water to the body)
CONTRAST_FRACTION = 0.5
METHODS = ("auto", "chroma", "luma")
POLARITIES = ("auto", "dark", "light")


@dataclass(frozen=True)
class BackgroundConfig:
    """Choices of the background model (``bcfrepl video analyze --segment/--polarity``)."""

    method: str = "auto"  #: auto | chroma | luma
    polarity: str = "auto"  #: auto | dark | light (luma: the swimmer darker or lighter than the water)
    water_fraction: float = 0.4  #: chroma: a pixel is the swimmer when its saturation along
    #: the water's chromaticity falls below this fraction of the water's


def _gray(bgr: np.ndarray) -> np.ndarray:
    import cv2

    if bgr.ndim == 2:
        return bgr.astype(np.float32)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)


def _chroma_planes(bgr: np.ndarray) -> list:
    """The chromaticity (B + 1, G + 1, R + 1) / (B + G + R + 3) in float32 (grey = 1/3 each) as its
    three planes (B, G, R), each a contiguous float32 image: numpy's float32 numbers of that formula,
    by OpenCV's arithmetic (several times faster than numpy's on interleaved channels)."""
    import cv2

    if bgr.dtype == np.uint8:  # (split before the conversion: the same sums, exact in float32, on a third of the data)
        b, g, r = cv2.split(bgr)
        s = cv2.add(cv2.add(b, g, dtype=cv2.CV_32F), r, dtype=cv2.CV_32F)
        s += 3.0
        return [cv2.divide(cv2.add(c, 1.0, dtype=cv2.CV_32F), s) for c in (b, g, r)]
    b, g, r = cv2.split(bgr if bgr.dtype == np.float32 else bgr.astype(np.float32))
    s = cv2.add(cv2.add(b, g), r)
    s += 3.0
    return [cv2.divide(c + 1.0, s) for c in (b, g, r)]


def _norm_planes(planes) -> np.ndarray:
    """The length sqrt(p0^2 + p1^2 + p2^2) of three planes, per pixel (numpy's numbers of that formula,
    the same order of the sums)."""
    import cv2

    p0, p1, p2 = planes
    return cv2.sqrt(cv2.add(cv2.add(cv2.multiply(p0, p0), cv2.multiply(p1, p1)), cv2.multiply(p2, p2)))


@functools.cache
def _median_network(n: int) -> tuple:
    """The comparators (i, j), i < j (the smaller value to i), that leave the median's one or
    two order statistics of n values on wires n // 2 (and n // 2 - 1): Batcher's odd-even merge
    sort (wires past n hold +inf and drop out), less the comparators neither wire needs."""
    net = []
    p = 1
    while p < n:
        k = p
        while k > 0:
            for j in range(k % p, n - k, 2 * k):
                for i in range(min(k, n - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        net.append((i + j, i + j + k))
            k //= 2
        p *= 2
    need = {n // 2, n // 2 - 1} if n % 2 == 0 else {n // 2}
    keep = []
    for i, j in reversed(net):
        if i in need or j in need:
            keep.append((i, j))
            need |= {i, j}
    return tuple(keep[::-1])


def _median_images(images: list) -> np.ndarray:
    """The per-pixel median (float32) of a few images of one shape: ``np.median`` over
    them stacked, the same numbers, by a selection network of per-pixel minima and maxima
    (:func:`_median_network`; a sort along a short axis of a large array is many times slower)."""
    import cv2

    a = list(images)
    n = len(a)
    for i, j in _median_network(n):
        a[i], a[j] = cv2.min(a[i], a[j]), cv2.max(a[i], a[j])
    mid = a[n // 2].astype(np.float32)
    return mid if n % 2 else (a[n // 2 - 1].astype(np.float32) + mid) / 2


def _resize_area(img: np.ndarray, size_wh) -> np.ndarray:
    """``cv2.resize(img, size_wh, interpolation=cv2.INTER_AREA)``, the same pixels. A uint8 image
    of q x q blocks, q = 4, 8 or 16, by exact halvings instead: OpenCV's area resampling by any
    factor but 2 is a plain loop, its halving vectorised. The pixels times q^2, in 16 bits: each
    halving then averages four multiples of 4 (exact, whatever its rounding), leaving each block's
    sum; divided by q^2 and rounded to the nearest, ties to even (``cv2.convertScaleAbs``, as the
    direct resampling's float mean is)."""
    import cv2

    H, W = img.shape[:2]
    w, h = size_wh
    q = W // w if w > 0 else 0
    if img.dtype != np.uint8 or q not in (4, 8, 16) or (W, H) != (q * w, q * h):
        return cv2.resize(img, size_wh, interpolation=cv2.INTER_AREA)
    x = img.astype(np.uint16)
    x *= q * q  # (at most 255 x 256)
    while x.shape[1] > w:
        x = cv2.resize(x, (x.shape[1] // 2, x.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return cv2.convertScaleAbs(x, alpha=1.0 / (q * q))


def _spatial(bgr: np.ndarray) -> np.ndarray:
    """A frame's spatial background: a median filter far wider than a body, at half of the
    given resolution (a swimmer narrower than a third of the window is removed), back at the
    given size (the frame's dtype)."""
    import cv2

    H, W = bgr.shape[:2]
    h8, w8 = max(H // 2, 8), max(W // 2, 8)
    small = cv2.resize(bgr, (w8, h8), interpolation=cv2.INTER_AREA)
    k = max(5, (min(h8, w8) // 3) | 1)
    med = cv2.medianBlur(small, min(k, 255 if small.dtype == np.uint8 else 5))
    return cv2.resize(med, (W, H), interpolation=cv2.INTER_LINEAR)


def _percentile_top(x: np.ndarray, q: float) -> float:
    """``float(np.percentile(x, q))`` for a high ``q``: the same number (numpy's linear
    interpolation between the two order statistics around ``(n - 1) q / 100``, in the array's
    dtype), found among the array's top values only (a threshold from a sparse sample, checked
    to keep them all) instead of partitioning all of it; numpy's own with NaN or inf."""
    flat = x.ravel()
    n = flat.size
    v = (n - 1) * np.true_divide(q, 100)
    lo = int(np.floor(v))
    if n < 1000 or lo + 1 >= n or not np.isfinite(flat).all():
        return float(np.percentile(x, q))
    k_top = n - lo  # the values at ranks lo ... n - 1
    sample = flat[::16]
    j = max(0, sample.size - 1 - 4 * (k_top // 16 + 1))
    cand = flat[flat >= np.partition(sample, j)[j]]
    if cand.size < k_top:  # the sample's threshold too high: numpy's own
        return float(np.percentile(x, q))
    i = cand.size - k_top  # (every value left out ranks below lo)
    part = np.partition(cand, [i, i + 1])
    a, b = part[i], part[i + 1]
    g = float(v - lo)
    d = b - a
    return float(b - d * (1 - g) if g >= 0.5 else a + d * g)


def _median_inplace(x: np.ndarray):
    """``np.median(x)`` of a 1-D float array of finite values, the same number (the mean of the
    same one or two order statistics, in the array's dtype); ``x`` is reordered. On a large
    array the order statistics are found among the values near them only (bounds from a
    sparse sample, checked to hold them; numpy's own partition otherwise)."""
    n = x.size
    h = n // 2
    lo, hi = (h - 1, h) if n % 2 == 0 else (h, h)
    if n >= 20000:
        sample = x[::16].copy()
        m = sample.size
        r = (m - 1) * h / max(n - 1, 1)
        delta = int(4 * math.sqrt(m)) + 16
        j0, j1 = max(0, int(r) - delta), min(m - 1, int(r) + delta + 1)
        sample.partition([j0, j1])
        v0, v1 = sample[j0], sample[j1]
        below = int(np.count_nonzero(x < v0))
        cand = x[(x >= v0) & (x <= v1)]
        if below <= lo and hi - below < cand.size:
            x = cand
            lo, hi = lo - below, hi - below
    if hi == lo:
        x.partition(lo)
        v = x[lo]  # (np.mean of the one value: itself, in its dtype; a zero through np.mean, its sign)
        return v if v != 0 else np.mean(x[lo : lo + 1])
    x.partition([lo, hi])
    a, b = x[lo], x[hi]
    total = a + b
    # np.mean of the two: their sum halved (exact, or rounded once), in the array's dtype; a
    # zero sum through np.mean itself (the sign of a zero)
    return total / 2 if total != 0 else np.mean(x[lo : hi + 1])


def _median(x: np.ndarray):
    """``np.median(x)``, the same number (see :func:`_median_inplace`; numpy's own with NaN or inf)."""
    flat = np.ravel(x)  # (a copy already of a strided view)
    if flat.size == 0 or not np.isfinite(flat).all():
        return np.median(x)
    return _median_inplace(flat.copy() if np.may_share_memory(flat, x) else flat)


def _row_medians(d: np.ndarray) -> list:
    """``[np.median(row) for row in d]`` of a 2-D float array (each row reordered): the same
    numbers (the mean of the same one or two order statistics, in the array's dtype), every
    row's found by one partition along the rows; numpy's own per row with NaN or inf, or where
    the two middle values sum to zero (the sign of a zero)."""
    n = d.shape[1]
    if n == 0 or n >= 20000 or not np.isfinite(d).all():
        return [_median(row) for row in d]
    h = n // 2
    lo, hi = (h - 1, h) if n % 2 == 0 else (h, h)
    d.partition([lo, hi] if lo != hi else lo, axis=1)
    if lo == hi:
        return [v if v != 0 else np.mean(row[lo : lo + 1]) for v, row in zip(d[:, lo], d)]
    total = d[:, lo] + d[:, hi]
    return [t / 2 if t != 0 else np.mean(row[lo : hi + 1]) for t, row in zip(total, d)]


def _robust_sigma(x: np.ndarray, with_median: bool = False):
    """1.4826 x the median absolute deviation of the finite values of ``x``; with ``with_median``,
    (``np.median(x)``, that) (the one median taken once when all values are finite)."""
    orig = x
    fin = np.isfinite(x)
    every = bool(fin.all())
    x = x.ravel().copy() if every else x[fin]  # (a copy: its medians are taken in place, the same numbers)
    if x.size == 0:
        sig, med = 0.0, None
    else:
        med = _median_inplace(x)
        np.subtract(x, med, out=x)
        sig = float(1.4826 * _median_inplace(np.abs(x, out=x)))
    if not with_median:
        return sig
    return (med if every and med is not None else np.median(orig)), sig


def components(mask: np.ndarray):
    """The 8-connected components of a uint8 mask: (count with the background, labels, each
    label's area in px): the labels, count and areas ``cv2.connectedComponentsWithStats``
    gives, several times faster (OpenCV's labelling with statistics is slow; the boxes and
    centroids, when wanted, from :func:`component_box` and :func:`component_centroids`)."""
    import cv2

    h, w = mask.shape[:2]
    if ((h + 1) // 2) * ((w + 1) // 2) + 1 < 65535:
        # every label (8-connected components lie apart, at most one per 2 x 2 block) fits 16
        # bits: the same labels, counted by OpenCV's histogram (exact integer counts in float32
        # up to 2^24 px), several times faster than np.bincount (which widens the labels to 64 bits)
        n, lab = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_16U)
        return n, lab, cv2.calcHist([lab], [0], None, [n], [0, n]).ravel().astype(np.int64)
    n, lab = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    return n, lab, np.bincount(lab.ravel(), minlength=n)


def component_box(lab: np.ndarray, k: int) -> tuple:
    """(x, y, w, h) of label ``k`` (``cv2.CC_STAT_LEFT`` ... ``HEIGHT``)."""
    import cv2

    return cv2.boundingRect((lab == k).view(np.uint8))


def component_centroids(lab: np.ndarray, n: int, areas: np.ndarray) -> np.ndarray:
    """(n, 2) centroids (u, v) of the labels 1 ... n - 1 (row 0, the background's, is 0): the
    same numbers as ``cv2.connectedComponentsWithStats`` (exact sums of pixel indices over
    the area)."""
    vs, us = np.nonzero(lab)
    k = lab[vs, us]
    a = np.maximum(areas, 1)
    su = np.bincount(k, weights=us.astype(np.float64), minlength=n)
    sv = np.bincount(k, weights=vs.astype(np.float64), minlength=n)
    out = np.stack([su / a, sv / a], 1)
    out[0] = 0.0
    return out


def _largest_blob(x: np.ndarray, thr: float, above: bool = True) -> int:
    """The area (px) of the largest component of ``x > thr`` (``above``) or ``x < thr`` after a
    3 x 3 opening. (The mask by ``cv2.compare``, 255 where true: numpy's comparison of a float32
    image with a Python float, which compares against the float32 number.)"""
    import cv2

    m = cv2.morphologyEx(
        cv2.compare(x, thr, cv2.CMP_GT if above else cv2.CMP_LT), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)
    )
    n, _, areas = components(m)
    return int(areas[1:].max()) if n > 1 else 0


def _blob_size(mask: np.ndarray):
    """(length, width, area) in px of the largest component of a mask (its longer side of the
    smallest rotated rectangle; width = area / length), None when it has fewer than 6 px."""
    import cv2

    n, lab, areas = components(mask)
    if n <= 1:
        return None
    i = 1 + int(np.argmax(areas[1:]))
    area = int(areas[i])
    if area < 6:
        return None
    # (its pixels (u, v) in row order: np.nonzero's, from OpenCV, several times faster)
    pts = cv2.findNonZero((lab == i).view(np.uint8)).reshape(-1, 2).astype(np.float32)
    (_, _), (w, h), _ = cv2.minAreaRect(pts)
    length = max(w, h) + 1.0
    return length, area / length, area


def cv2_resize_nearest(img: np.ndarray, size_wh) -> np.ndarray:
    import cv2

    return cv2.resize(img, size_wh, interpolation=cv2.INTER_NEAREST)


def region_mask(shape_hw, roi=None, mask_file=None) -> np.ndarray | None:
    """The region the swimmer may be in (uint8, 255 inside) from an ``--roi`` polygon
    (``[(u, v), ...]`` in pixels) and/or a ``--mask`` image (non-zero = inside, resized to the
    frame); None when neither is given. ValueError on a bad polygon or mask."""
    import cv2

    if roi is None and mask_file is None:
        return None
    H, W = shape_hw
    out = np.full((H, W), 255, np.uint8)
    if roi is not None:
        pts = np.asarray(roi, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
            raise ValueError("a polygon of at least 3 points u,v;u,v;u,v in pixels")
        poly = np.zeros((H, W), np.uint8)
        cv2.fillPoly(poly, [np.round(pts).astype(np.int32)], 255)
        if not poly.any():
            raise ValueError(f"the polygon lies outside the {W}x{H} frame")
        out &= poly
    if mask_file is not None:
        m = cv2.imread(str(mask_file), cv2.IMREAD_GRAYSCALE)
        if m is None:
            raise ValueError(f"{mask_file}: not an image OpenCV can read")
        if m.shape != (H, W):
            m = cv2.resize(m, (W, H), interpolation=cv2.INTER_NEAREST)
        out &= np.where(m > 0, 255, 0).astype(np.uint8)
    if not out.any():
        raise ValueError("the region of interest is empty")
    return out


class Background:
    """The clip's background model (see the module doc). ``frames``: the learning frames
    (BGR or grey, the clip's first); ``region``: :func:`region_mask` or None."""

    def __init__(self, frames, config: BackgroundConfig = BackgroundConfig(), region=None):
        import cv2

        if config.method not in METHODS:
            raise ValueError(f"segmentation method must be one of {', '.join(METHODS)}, got {config.method!r}")
        if config.polarity not in POLARITIES:
            raise ValueError(f"polarity must be one of {', '.join(POLARITIES)}, got {config.polarity!r}")
        frames = [f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in frames]
        if not frames:
            raise ValueError("no frames to learn the background from")
        self.c = config
        self.H, self.W = frames[0].shape[:2]
        self.region = region
        self.n_learn = len(frames)
        # everything is learned at about LEARN_WIDTH_PX wide
        self.q_learn = q = max(1, int(math.ceil(self.W / LEARN_WIDTH_PX)))
        self.size_learn = (max(self.W // q, 8), max(self.H // q, 8))
        given = frames
        frames = [_resize_area(f, self.size_learn) if q > 1 else f for f in frames]
        #: the learning frames at the learning resolution, by the frame's id (with a weak reference
        #: to the frame itself): tracked next, their drift grid and coarse search read them here
        self._small = {id(f): (weakref.ref(f), s) for f, s in zip(given, frames)} if q > 1 else {}
        # --- the static background: temporal median, each frame's swimmer replaced by its spatial background
        spatial = [_spatial(f) for f in frames]
        chroma_f = [_chroma_planes(f) for f in frames]  # (each frame's B, G, R planes)
        dev, grays = [], []  # (each frame's deviations from its spatial background; its grey image)
        for i, (f, sp, cf) in enumerate(zip(frames, spatial, chroma_f)):
            y, ys = _gray(f), _gray(sp if sp.dtype == np.uint8 else sp.astype(np.uint8))
            grays.append(y)
            rel = 1.0 - y / np.maximum(ys, 1.0)
            sp_ch = _chroma_planes(sp)
            if i == 0:
                sp0_ch = sp_ch
            ch = _norm_planes([c - k for c, k in zip(cf, sp_ch)])
            dev.append((rel, ch))
        sat_sp = float(_median(_norm_planes([c - 1.0 / 3.0 for c in sp0_ch])))
        # a pixel is the swimmer in a learning frame when it deviates from that frame's
        # spatial background by more than 5 robust sigmas in brightness or colour
        fg, sizes = [], []
        for rel, ch in dev:
            med_r, sig_r = _robust_sigma(rel[::3, ::3], with_median=True)
            med_c, sig_c = _robust_sigma(ch[::3, ::3], with_median=True)
            zr = np.abs(rel - med_r) > max(NOISE_Z * sig_r, 0.04)
            zc = ch > max(NOISE_Z * sig_c + med_c, 0.25 * max(sat_sp, MIN_SATURATION))
            m = (zr | zc).astype(np.uint8)
            sizes.append(_blob_size(m))
            fg.append(cv2.dilate(m, np.ones((3, 3), np.uint8)) > 0)
        replaced = [f.copy() for f in frames]  # each frame, its swimmer's pixels from its spatial background
        for r, m, sp in zip(replaced, fg, spatial):
            cv2.copyTo(sp, m.view(np.uint8), r)  # (np.where(m[..., None], sp, f): the same, faster)
        self.S = _median_images(replaced) if len(frames) > 1 else replaced[0].astype(np.float32)
        sizes = np.array([z for z in sizes if z is not None]) if any(z is not None for z in sizes) else None
        #: the swimmer's size learned from the clip (full-resolution px): the largest compact
        #: deviation of each learning frame from its spatial background, the median over frames
        self.swimmer_size_px = (
            None
            if sizes is None
            else {
                "length_px": float(np.median(sizes[:, 0]) * q),
                "width_px": float(np.median(sizes[:, 1]) * q),
                "area_px": float(np.median(sizes[:, 2]) * q * q),
            }
        )
        cover = np.zeros(fg[0].shape, np.float64)  # (np.mean(np.stack(fg), axis=0): the same exact counts / n)
        for m in fg:
            cover += m
        cover /= len(fg)
        self.station_fraction = float(np.mean(cover > 0.8))  # pixels that were the swimmer in (nearly) every frame
        self.S_y = _gray(self.S.astype(np.uint8))
        S_ch = _chroma_planes(self.S)
        self.S_ch = cv2.merge(S_ch)
        sat_map = _norm_planes([c - 1.0 / 3.0 for c in S_ch])
        self.saturation = float(_median(sat_map))
        # --- luma: polarity and noise in the learning frames against S (each frame's exposure
        # gain, the median of Y / S_Y, taken off first)
        # (the frames' stacked, each 1 - (Y / S_Y) / its median, computed in place: the luma
        # deviations below are these, signed, in place)
        s_y1 = np.maximum(self.S_y, 1.0)
        rel = np.empty((len(grays),) + s_y1.shape, np.result_type(grays[0], s_y1))
        for i, y in enumerate(grays):
            r = np.divide(y, s_y1, out=rel[i])
            np.divide(r, max(float(_median(r[::4, ::4])), 1e-6), out=r)
            np.subtract(1.0, r, out=r)
        dark = sum(_largest_blob(r, 0.12) for r in rel)
        light = sum(_largest_blob(r, -0.12, above=False) for r in rel)
        if config.polarity == "auto":
            self.polarity = "dark" if dark >= light else "light"
            self.polarity_reason = (
                f"auto: the largest compact deviation is {'darker' if self.polarity == 'dark' else 'lighter'} "
                f"than the background (summed areas {dark} dark vs {light} light px over {len(frames)} frames)"
            )
        else:
            self.polarity, self.polarity_reason = config.polarity, f"--polarity {config.polarity}"
        self.sign = 1.0 if self.polarity == "dark" else -1.0
        lum = np.multiply(self.sign, rel, out=rel)  # (np.stack of sign x each: the same numbers)
        self.luma_sigma = max(_robust_sigma(lum[:, ::2, ::2].ravel()), 1e-3)
        self.luma_peak = _percentile_top(lum, 99.8)
        # --- chroma: distance from S's chromaticity in units of its saturation (of MIN_SATURATION
        # on grey: a coloured swimmer on a grey floor stands out in colour alone)
        self.chroma_scale = max(self.saturation, MIN_SATURATION)
        colour = all(f.ndim == 3 and np.any(f[::4, ::4, 0] != f[::4, ::4, 2]) for f in frames[:1])
        if colour:
            chd = None
            for i, cf in enumerate(chroma_f):
                d = [c - k for c, k in zip(cf, S_ch)]
                # the frame's white-balance offset: each plane's median over a sparse grid (the
                # three at once)
                for di, med in zip(d, _row_medians(np.stack([di[::4, ::4].ravel() for di in d]))):
                    di -= med
                nd = _norm_planes(d)
                if chd is None:  # (np.stack of each frame's: the same)
                    chd = np.empty((len(chroma_f),) + nd.shape, np.result_type(nd, self.chroma_scale))
                np.divide(nd, self.chroma_scale, out=chd[i])
            self.chroma_sigma = max(_robust_sigma(chd[:, ::2, ::2].ravel()), 1e-3)
            self.chroma_peak = _percentile_top(chd, 99.8)
            # the chroma threshold (fixed, 1 - water_fraction) must clear the noise to be usable
            cnr_c = self.chroma_peak / self.chroma_sigma if self.chroma_peak > 1.0 - config.water_fraction else 0.0
        else:
            self.chroma_sigma, self.chroma_peak, cnr_c = float("nan"), float("nan"), float("nan")
        cnr_l = self.luma_peak / self.luma_sigma
        self.cnr = {"luma": cnr_l, "chroma": cnr_c}
        if config.method != "auto":
            if config.method == "chroma" and not colour:
                raise ValueError("--segment chroma: the clip is monochrome; use --segment luma or auto")
            self.method, self.method_reason = config.method, f"--segment {config.method}"
        elif colour and (
            cnr_c >= cnr_l if self.saturation >= MIN_SATURATION else not self.luma_peak > NOISE_Z * self.luma_sigma
        ):
            self.method = "chroma"
            self.method_reason = (
                f"auto: the swimmer stands out more in colour (contrast/noise {cnr_c:.0f}) than in brightness "
                f"({cnr_l:.0f}); background saturation {self.saturation:.3f}"
            )
        else:
            self.method = "luma"
            self.method_reason = (
                "auto: a monochrome clip"
                if not colour
                else f"auto: the swimmer stands out more in brightness (contrast/noise {cnr_l:.0f}) than in "
                f"colour ({cnr_c:.0f}); background saturation {self.saturation:.3f}"
            )
        if self.method == "luma":
            peak = self.luma_peak
            if not peak > NOISE_Z * self.luma_sigma:
                raise ValueError(
                    f"nothing stands out from the background (brightest {self.polarity} deviation "
                    f"{peak:.3f} <= {NOISE_Z:g} sigma = {NOISE_Z * self.luma_sigma:.3f})"
                )
            self.thr = max(CONTRAST_FRACTION * peak, NOISE_Z * self.luma_sigma)
        else:
            self.thr = 1.0 - config.water_fraction
        self.thr0 = self.thr
        # the tracker's resolutions: 1 (full), 2 (half), 4 (quarter)
        self._pyr = {}
        self.gain = 1.0
        self.ch_offset = np.zeros(3, np.float32)
        self.noise = self.luma_sigma if self.method == "luma" else self.chroma_sigma
        grid = (slice(1, None, 4), slice(1, None, 4))  # of the learning resolution
        self._grid = grid
        self._S_y_grid = self.S_y[grid]
        self._S_y_grid1 = np.maximum(self._S_y_grid, 1.0)
        self._S_ch_grid = self.S_ch[grid]
        self._S_ch_grid_planes = [np.ascontiguousarray(self._S_ch_grid[..., i]) for i in range(3)]
        self._region_grid = (
            None if region is None else cv2.resize(region, self.size_learn, interpolation=cv2.INTER_NEAREST)[grid] > 0
        )
        self.body_contrast = None
        #: the tracker's smoothing of the contrast (a thin swimmer's) scales the noise by this
        self.noise_factor = 1.0
        self._frame = 0

    # --- per frame ----------------------------------------------------------------------------
    def begin_frame(self, bgr: np.ndarray) -> None:
        """Follow exposure and white-balance drift from a sparse grid of the frame."""

        self._frame += 1
        if (self._frame - 1) % DRIFT_EVERY:
            return
        g = self._grid_pixels(bgr)
        if g.ndim == 2:
            g = np.repeat(g[..., None], 3, axis=2)
        keep = self._region_grid
        y = g.astype(np.float32) @ np.array([0.114, 0.587, 0.299], np.float32)
        ratio = y / self._S_y_grid1
        if keep is not None:
            ratio = ratio[keep]
        self.gain = float(_median(ratio)) if ratio.size else 1.0
        if self.method == "chroma":
            # the median over the grid of each channel of (g's chromaticity - S's), as np.median(d, axis=0):
            # the same numbers, plane by plane
            planes = _chroma_planes(g)
            if keep is None:  # (the three planes' medians at once)
                d = np.empty((3, planes[0].size), planes[0].dtype)
                for i, (c, k) in enumerate(zip(planes, self._S_ch_grid_planes)):
                    np.subtract(c, k, out=d[i].reshape(c.shape))
                off = _row_medians(d)
            else:
                off = [_median((c - k)[keep]) for c, k in zip(planes, self._S_ch_grid_planes)]
            self.ch_offset = np.array(off, np.float32)
        else:
            rel = self.sign * (1.0 - ratio / max(self.gain, 1e-6))
            self.noise = max(_robust_sigma(rel), 1e-3)
            if self.body_contrast is not None:
                self.thr = max(CONTRAST_FRACTION * self.body_contrast, NOISE_Z * self.noise * self.noise_factor)

    def _grid_pixels(self, bgr: np.ndarray) -> np.ndarray:
        """The frame at the learning resolution (INTER_AREA), at the grid's pixels only. Where the
        frame divides into the learning resolution's blocks, only the blocks the grid holds are
        gathered (side by side) and averaged (the same numbers, a sixteenth of the work)."""
        q = self.q_learn
        if q == 1:
            return bgr[self._grid]
        small = self._learned_small(bgr)
        if small is not None:
            return small[self._grid]
        H, W = bgr.shape[:2]
        if (W // q, H // q) != self.size_learn or W % q or H % q:
            return _resize_area(bgr, self.size_learn)[self._grid]
        blocks = bgr.reshape(H // q, q, W // q, q, -1)[self._grid[0], :, self._grid[1]]
        hb, wb = blocks.shape[0], blocks.shape[2]
        blocks = np.ascontiguousarray(blocks).reshape((hb * q, wb * q) + bgr.shape[2:])
        return _resize_area(blocks, (wb, hb))

    def _learned_small(self, bgr: np.ndarray):
        """A learning frame at the learning resolution, as learned; None for any other frame."""
        e = self._small.get(id(bgr))
        return e[1] if e is not None and e[0]() is bgr else None

    def downscaled(self, bgr: np.ndarray, size_wh) -> np.ndarray:
        """``cv2.resize(bgr, size_wh, interpolation=cv2.INTER_AREA)`` (not to be written to): a
        learning frame's at the learning resolution as already computed."""
        small = self._learned_small(bgr) if tuple(size_wh) == self.size_learn else None
        return small if small is not None else _resize_area(bgr, tuple(size_wh))

    def note_body(self, contrast: float) -> None:
        """The median contrast of the body just found (luma: sets the next frame's threshold)."""
        if self.method == "luma" and math.isfinite(contrast) and contrast > 0:
            self.body_contrast = contrast if self.body_contrast is None else 0.7 * self.body_contrast + 0.3 * contrast

    def _level(self, q: float):
        """S's brightness, chromaticity and the region at 1/q resolution."""
        import cv2

        if q not in self._pyr:
            w, h = max(int(round(self.W / q)), 1), max(int(round(self.H / q)), 1)
            if (w, h) == self.S_y.shape[::-1]:
                sy, sc = self.S_y, self.S_ch
            else:
                how = cv2.INTER_AREA if w < self.S_y.shape[1] else cv2.INTER_LINEAR
                sy = cv2.resize(self.S_y, (w, h), interpolation=how)
                sc = cv2.resize(self.S_ch, (w, h), interpolation=how)
            rg = None if self.region is None else cv2.resize(self.region, (w, h), interpolation=cv2.INTER_NEAREST)
            self._pyr[q] = (sy, sc, rg, tuple(np.ascontiguousarray(sc[..., i]) for i in range(3)))
        return self._pyr[q]

    def contrast(self, img: np.ndarray, origin_uv=(0, 0), q: float = 1.0) -> np.ndarray:
        """The swimmer's contrast (float32, > the threshold = swimmer) of ``img``, a crop of the
        frame whose top-left pixel is ``origin_uv`` (full-resolution pixels), downscaled by ``q``."""
        import cv2

        sy, sc, _, planes = self._level(q)
        h, w = img.shape[:2]
        v0, u0 = int(round(origin_uv[1] / q)), int(round(origin_uv[0] / q))
        by = sy[v0 : v0 + h, u0 : u0 + w]
        fit = by.shape[:2] == (h, w)
        if not fit:  # a crop at the frame's edge rounded differently
            by = cv2.resize(sy[v0:, u0:] if by.size else sy, (w, h), interpolation=cv2.INTER_LINEAR)
        if self.method == "luma":  # (OpenCV's arithmetic: the same numbers as numpy's, several times faster)
            y = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            ratio = cv2.divide(y, cv2.max(by * np.float32(self.gain), 1.0), dtype=cv2.CV_32F)
            return np.subtract(1.0, ratio, out=ratio) if self.sign > 0 else np.subtract(ratio, 1.0, out=ratio)
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        if fit:
            bgc = [p[v0 : v0 + h, u0 : u0 + w] for p in planes]
        else:
            bc = cv2.resize(sc[v0:, u0:] if sc[v0:, u0:].size else sc, (w, h), interpolation=cv2.INTER_LINEAR)
            bgc = cv2.split(bc)
        chans = cv2.split(img)
        inv = cv2.add(cv2.add(chans[0], chans[1], dtype=cv2.CV_32F), chans[2], dtype=cv2.CV_32F)
        inv += 3.0
        cv2.divide(1.0, inv, dst=inv)
        # (each step into buffers reused across the channels: the same operations, in the same order)
        d, sq, acc = np.empty_like(inv), np.empty_like(inv), None
        for ch, k, o in zip(chans, bgc, self.ch_offset):
            # (c + 1) / (B + G + R + 3) - the background's chromaticity - the frame's offset
            cv2.multiply(ch, inv, dst=d, dtype=cv2.CV_32F)
            cv2.add(d, inv, dst=d)
            cv2.subtract(d, k, dst=d)
            d -= np.float32(o)
            if acc is None:
                acc = cv2.multiply(d, d)
            else:
                cv2.add(acc, cv2.multiply(d, d, dst=sq), dst=acc)
        out = cv2.sqrt(acc, dst=acc)
        out *= np.float32(1.0 / self.chroma_scale)
        return out

    def threshold(self, contrast: np.ndarray, origin_uv=(0, 0), q: float = 1.0) -> np.ndarray:
        """uint8 mask (255 = swimmer) of a :meth:`contrast` image, outside the region zeroed."""
        import cv2

        m = cv2.compare(contrast, float(self.thr), cv2.CMP_GT)
        rg = self._level(q)[2]
        if rg is not None:
            h, w = m.shape
            v0, u0 = int(round(origin_uv[1] / q)), int(round(origin_uv[0] / q))
            r = rg[v0 : v0 + h, u0 : u0 + w]
            if r.shape == m.shape:
                m &= r
            elif r.size == 0:
                m[:] = 0
            else:  # a crop at the frame's edge rounded differently
                m &= cv2_resize_nearest(r, (w, h))
        return m

    def mask(self, img: np.ndarray, origin_uv=(0, 0), q: float = 1.0) -> np.ndarray:
        """uint8 mask (255 = swimmer) of a crop (see :meth:`contrast`), outside the region zeroed."""
        return self.threshold(self.contrast(img, origin_uv, q), origin_uv, q)

    def describe(self) -> dict:
        """What the analysis reports under ``segmentation``."""
        return {
            "method": self.method,
            "method_reason": self.method_reason,
            "polarity": self.polarity if self.method == "luma" else None,
            "polarity_reason": self.polarity_reason if self.method == "luma" else "not used (chroma)",
            "background": (
                f"static image learned from the first {self.n_learn} frames (temporal median, each frame's "
                "swimmer replaced by its spatial median background); per-frame gain and white-balance offset"
            ),
            "background_saturation": round(self.saturation, 4),
            "station_fraction": round(self.station_fraction, 4),
            "contrast_to_noise": {k: (round(v, 1) if math.isfinite(v) else None) for k, v in self.cnr.items()},
            "threshold_initial": round(float(self.thr0), 4),
            "threshold_rule": (
                f"chroma distance > {1 - self.c.water_fraction:g} x the background's saturation"
                if self.method == "chroma"
                else f"contrast > max({CONTRAST_FRACTION:g} x the previous frame's body contrast, "
                f"{NOISE_Z:g} x that frame's noise)"
            ),
            "region": "all of the frame" if self.region is None else f"{int(np.count_nonzero(self.region))} px inside",
            "swimmer_size_learned_px": None
            if self.swimmer_size_px is None
            else {k: round(v, 1) for k, v in self.swimmer_size_px.items()},
        }

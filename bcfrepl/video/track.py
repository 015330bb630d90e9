"""Find the BCFbot against the water in overhead frames: head, fin tip, midline (Sec. 4.2, Fig. 6a - b).

Segmentation is the clip's own background model (:mod:`bcfrepl.video.background`): a
static background learned from the clip's first frames, a method chosen from the data
(chromaticity against coloured water, or brightness with the swimmer's polarity found from
the data against grey, white, back-lit or dark water), per-frame corrections for exposure
and white-balance drift and a per-frame threshold. Nothing assumes blue water. Glints and
thin lines are removed by a morphological opening and by keeping one connected component:
the largest (``pick='largest'``), or, with ``pick=(u, v)``, the one nearest that pixel when
the swimmer is first found and the one nearest its last position whenever it is searched
for again.

Per frame, inside a region of interest around the last detection (the whole frame, at a
quarter of the resolution, when the robot is lost):

* markers, when present: by default a red disc on the head centre and a green one on the
  fin tip; any named colour or HSV window per marker (:func:`parse_markers`, ``--markers
  head=white,tail=yellow``), or bright / dark compact blobs of any hue on the body
  (``--markers blobs``); a marker seen in one frame and not in the next falls back to the
  silhouette for that frame; a head marker off the body's silhouette, or not at the distance
  behind the nose it kept so far, a fin-tip marker farther from the body's axis than
  0.45 of its length, or a blob larger than a tenth of the body's area, is not a marker
  (glints, the body itself);
* the body's principal axis from the silhouette's pixels; the head end is the end with
  the head marker or, without markers, the end whose zone at 10 - 35 % of the length holds
  more silhouette than the zone at 65 - 90 % (the robot's head is three times as wide as its
  links, a fish is widest in its front third; a fan-shaped fin at the very end does not
  count), kept consistent from frame to frame;
* the midline: the silhouette sliced across the axis in ``n_slices`` bins, each slice's
  centre a midline point, the nose and the tail end (fin marker, or the silhouette's far
  end, on the line through the last two slice centres) closing it (``midline_px``, what the
  robot-station mode uses); and the same centre line with its last part redrawn to the
  tail's tip found on the outline (:func:`_far_end`, ``centre_px``: the continuous mode).

Output per frame, pixel coordinates (OpenCV convention): :class:`FrameTrack`, with the
silhouette's width profile along the body (which tells our robot's stepped outline from a
fish's, ``analyze --body auto``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .background import component_box, component_centroids, components
from .markers import BLOB_LAB_DISTANCE, NAMED_HSV, parse_markers  # noqa: F401 (the tracker's names)
from .midline import _far_end, _grow, _mean_rows, _redraw_to, _refine, _trace_thin

#: components at least this share of the swimmer's area compete by nearness to its last place
#: (smaller ones, a part of the body or a smaller second swimmer, never displace the largest)
CONTINUITY_AREA_FRAC = 0.7
#: a component of at least this share of the swimmer's area counts as an object in view
OBJECT_AREA_FRAC = 0.15
#: a swimmer narrower than this (px, as learned from the clip's first frames by the background
#: model) is thin, a larva a few px wide: segmented at full resolution everywhere, without the
#: morphological opening (which would cut a 1 - 2 px tail), its contrast smoothed (a Gaussian
#: of THIN_BLUR_SIGMA_PX) and its silhouette grown from the threshold's pixels into those above
#: half of it (hysteresis: the faint tail stays attached); its first detection needs
#: MIN_AREA_OF_LEARNED of the learned area (a robot's 200 px otherwise)
THIN_WIDTH_PX = 10.0
THIN_BLUR_SIGMA_PX = 0.7
#: the Gaussian's reduction of white noise (its kernel's root sum of squares)
THIN_BLUR_NOISE_FACTOR = 1.0 / (2.0 * math.sqrt(math.pi) * THIN_BLUR_SIGMA_PX)
MIN_AREA_OF_LEARNED = 0.3
#: markers not seen for this many frames are searched for only every MARKER_IDLE_EVERY-th frame
#: (footage without markers; a marker that comes into view is found within that many frames)
MARKER_IDLE_FRAMES = 5
MARKER_IDLE_EVERY = 10


@dataclass(frozen=True)
class TrackConfig:
    """Tuning of the tracker."""

    water_fraction: float = 0.4  #: chroma segmentation: see :class:`~bcfrepl.video.background.BackgroundConfig`
    n_slices: int = 24  #: slices across the body axis -> midline points
    roi_margin: float = 0.12  #: ROI margin around the last detection, x body length
    markers: str = "auto"  #: 'auto' (use when seen), 'off' (silhouette only)
    head_windows: tuple = None  #: HSV windows ((lo, hi), ...) of the head marker; None: red
    tail_windows: tuple = None  #: HSV windows of the fin-tip marker; None: green; () : no tail marker
    blobs: bool = False  #: markers are bright or dark compact blobs of any hue (no colour given)
    min_area_frac: float = 0.35  #: a detection smaller than this x the reference area is rejected
    head_zone: tuple = (0.10, 0.35)  #: fractions of the length compared (and the mirror zone) to find the head
    refine: bool = True  #: second pass: slice across the first midline itself, not the principal axis
    refine_stride: int = 2  #: every n-th silhouette pixel in the second pass
    end_frac: float = 0.12  #: the tail's tip is searched beyond this fraction of the length from the far end
    half_res_from_px: int = 960  #: frames at least this wide are segmented at half resolution (0: never)
    pick: object = "largest"  #: 'largest' | (u, v): the component nearest this pixel (see the module doc)


@dataclass
class FrameTrack:
    """One frame's detection, pixel coordinates (u right, v down)."""

    midline_px: np.ndarray  #: (K, 2) nose -> tail end
    head_px: np.ndarray  #: (2,) head centre (marker) or NaN (from the midline later)
    head_marker: bool
    fin_marker: bool
    area_px: int
    bbox: tuple  #: (u0, v0, u1, v1) of the silhouette
    width_profile: np.ndarray = None  #: (n_slices,) silhouette pixels per slice, nose -> tail, / the max
    blobs: int = 0  #: marker candidates found in this frame
    centre_px: np.ndarray = None  #: (K', 2) the centre line with the far end found as the tail's tip
    #: (:func:`_far_end`); what ``analyze --body continuous`` uses
    centre_marker_px: np.ndarray = None  #: the same redrawn to end at the fin-tip marker, when seen
    #: with :attr:`Tracker.defer_centre`: a function returning (centre_px, centre_marker_px),
    #: the same numbers computed later (then ``centre_px`` is the slice-centre midline meanwhile)
    centre_later: object = None


@dataclass
class _Silhouette:
    """One frame's swimmer component (``Tracker._silhouette``): pixels in the crop's full-resolution coordinates."""

    crop: np.ndarray  #: the frame's region searched
    origin: tuple  #: (u0, v0) of the crop in the frame
    scale: float  #: the segmentation's resolution (``Tracker.sil_scale``)
    P: np.ndarray  #: (N, 2) the component's pixels
    area: int  #: its area in full-resolution pixels
    box: tuple  #: (x, y, w, h) of the component
    seg_corner: tuple  #: (x, y) of its box at the segmentation's resolution
    sub_mask: np.ndarray  #: the component within that box (segmentation resolution)
    contrast: np.ndarray = None  #: a thin swimmer's: the crop's smoothed contrast (the centre line is traced on it)

    @functools.cached_property
    def outline(self) -> np.ndarray | None:
        """Its outer contour (crop pixels, full resolution), or None (found when first asked for)."""
        import cv2

        cnts, _ = cv2.findContours(self.sub_mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not cnts:
            return None
        out = max(cnts, key=len)[:, 0].astype(np.float64) + np.array(self.seg_corner)
        f = self.scale
        return out / f + (1 / f - 1) / 2 if f != 1 else out

    def near_body(self, i: int, j: int) -> bool:
        """Whether pixel (row ``i``, column ``j``) of the component's box (segmentation
        resolution) lies within 2 px of the component, where a marker may lie: the
        component dilated by a 5 x 5 square (``cv2.dilate``, the box's border adding
        nothing) at that pixel, read from the 5 x 5 window around it alone."""
        m = self.sub_mask
        return (
            0 <= i < m.shape[0] and 0 <= j < m.shape[1] and bool(m[max(i - 2, 0) : i + 3, max(j - 2, 0) : j + 3].any())
        )


@dataclass
class _Axis:
    """The silhouette's principal axis: unit vector ``e`` (head -> tail once oriented), the
    pixels' positions ``s`` along it from ``mean``, their extent ``smin`` .. ``smax``, ``L``;
    ``D`` the pixels less ``mean``."""

    mean: np.ndarray
    e: np.ndarray
    s: np.ndarray
    smin: float
    smax: float
    L: float
    D: np.ndarray


class Tracker:
    """Stateful per-clip tracker; call :meth:`track` on consecutive frames."""

    def __init__(self, first_frame: np.ndarray, config: TrackConfig = TrackConfig(), background=None):
        """``background``: a :class:`~bcfrepl.video.background.Background` learned from the
        clip's first frames; None learns one from ``first_frame`` alone. ValueError when nothing
        in the frame stands out from its background."""
        import cv2

        from .background import Background, BackgroundConfig

        self.c = config
        self.H, self.W = first_frame.shape[:2]
        self.bg = background or Background([first_frame], BackgroundConfig(water_fraction=config.water_fraction))
        self.last_centre = None  # the last detection's centre (px), kept while the swimmer is lost
        self.candidates_max = 0  # most components of the swimmer's size seen in one frame's search
        self.kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        self.ref_area = None  # silhouette area of the first good detections
        self.ref_len = None  # body length in pixels (nose to tail end)
        self.prev: FrameTrack | None = None
        self.head_offset = None  # running distance of the head marker behind the nose, px
        self.use_markers = config.markers != "off"
        self.head_w = config.head_windows if config.head_windows is not None else NAMED_HSV["red"]
        self.tail_w = config.tail_windows if config.tail_windows is not None else NAMED_HSV["green"]
        # the silhouette is segmented at half resolution on large frames (each midline point
        # still averages hundreds of pixels); markers are always found at full resolution
        self.sil_scale = 0.5 if (config.half_res_from_px and self.W >= config.half_res_from_px) else 1.0
        # a thin swimmer (a larva, a few px wide): detection sized to it (see THIN_WIDTH_PX)
        size = getattr(self.bg, "swimmer_size_px", None)
        self.thin = bool(size is not None and size["width_px"] < THIN_WIDTH_PX)
        self.min_first_area = 200.0
        self.need_centre = True  #: the continuous centre line (:func:`_far_end`) is wanted
        #: while it is not known whether the centre line is wanted: it is not computed, each
        #: detection carries :attr:`FrameTrack.centre_later` instead (the background's drift
        #: state of its frame kept with it)
        self.defer_centre = False
        self._frames = 0  # frames searched for markers, and the last with one
        self._marker_last = 0
        if self.thin:
            self.sil_scale = 1.0
            self.min_first_area = min(200.0, MIN_AREA_OF_LEARNED * size["area_px"])
            self.bg.noise_factor = THIN_BLUR_NOISE_FACTOR

    # --- segmentation at the swimmer's size -----------------------------------------------
    def _contrast(self, img, origin, q):
        """The background model's contrast, smoothed for a thin swimmer."""
        import cv2

        c = self.bg.contrast(img, origin, q)
        return cv2.GaussianBlur(c, (0, 0), THIN_BLUR_SIGMA_PX) if self.thin else c

    def _mask(self, img, origin, q):
        return self.bg.threshold(self._contrast(img, origin, q), origin, q)

    def _open(self, mask):
        """The morphological opening that removes glints and thin lines (not for a thin swimmer)."""
        import cv2

        return mask if self.thin else cv2.morphologyEx(mask, cv2.MORPH_OPEN, self.kernel)

    # --- search ---------------------------------------------------------------------------
    def _roi(self):
        if self.prev is None or self.ref_len is None:
            return None
        m = int(self.c.roi_margin * self.ref_len) + 8
        u0, v0, u1, v1 = self.prev.bbox
        return max(u0 - m, 0), max(v0 - m, 0), min(u1 + m, self.W), min(v1 + m, self.H)

    def _coarse(self, bgr):
        """Whole frame at 1/4 resolution (1/2 below 1280 px wide, where a slender body would
        vanish in the opening at 1/4): bounding box of the largest non-water blob."""
        import cv2

        q = 1 if self.thin else (4 if self.W >= 1280 else 2)
        small = self.bg.downscaled(bgr, (self.W // q, self.H // q)) if q > 1 else bgr
        mask = self._open(self._mask(small, (0, 0), q))
        n, lab, st, cen = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        areas = st[1:, cv2.CC_STAT_AREA].astype(np.float64)
        i = 1 + int(np.argmax(areas))
        if st[i, cv2.CC_STAT_AREA] < min(48 // q, self.min_first_area):
            return None
        # the swimmer's size: the reference area once known, else the largest component
        size = (self.ref_area / (q * q)) if self.ref_area is not None else float(areas.max())
        big = np.nonzero(areas >= self.c.min_area_frac * size)[0]
        # objects in view: components of at least OBJECT_AREA_FRAC of the swimmer's size
        self.candidates_max = max(self.candidates_max, int(np.count_nonzero(areas >= OBJECT_AREA_FRAC * size)))
        target = None
        if self.last_centre is not None:
            target = self.last_centre / q
        elif not isinstance(self.c.pick, str):  # any object in view may be the one picked
            target = np.asarray(self.c.pick, float) / q
            big = np.nonzero(areas >= OBJECT_AREA_FRAC * size)[0]
        if target is not None and big.size:
            i = 1 + int(big[np.argmin(np.linalg.norm(cen[1 + big] - target, axis=1))])
        elif big.size > 1:
            # the swimmer is in view as a whole: a component cut by the frame's edge (a hand or an
            # arm reaching in, a wall) is not it when one of the swimmer's size lies clear of the edges
            Wq, Hq = mask.shape[1], mask.shape[0]
            x0, y0, ww, hh = st[1 + big, 0], st[1 + big, 1], st[1 + big, 2], st[1 + big, 3]
            clear = big[(x0 > 0) & (y0 > 0) & (x0 + ww < Wq) & (y0 + hh < Hq)]
            if clear.size:
                i = 1 + int(clear[np.argmax(areas[clear])])
        x, y, w, h = st[i, :4]
        pad = max(w, h) // 2 + 4
        return (
            max(q * (x - pad), 0),
            max(q * (y - pad), 0),
            min(q * (x + w + pad), self.W),
            min(q * (y + h + pad), self.H),
        )

    def track(self, bgr: np.ndarray) -> FrameTrack | None:
        """Detect the swimmer in one frame; None when it is not found."""
        if bgr.ndim == 2:
            import cv2

            bgr = cv2.cvtColor(bgr, cv2.COLOR_GRAY2BGR)
        self.bg.begin_frame(bgr)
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
            self.last_centre = np.array([(res.bbox[0] + res.bbox[2]) / 2, (res.bbox[1] + res.bbox[3]) / 2])
            L = float(np.sum(np.linalg.norm(np.diff(res.midline_px, axis=0), axis=1)))
            if self.ref_area is None:
                self.ref_area, self.ref_len = res.area_px, L
            else:  # slow running estimates
                self.ref_area = 0.95 * self.ref_area + 0.05 * res.area_px
                self.ref_len = 0.95 * self.ref_len + 0.05 * L
        return res

    # --- one frame --------------------------------------------------------------------------
    def _markers(self, crop, origin):
        """Centroids (crop pixels) of the head and fin-tip marker blobs (each or None), and the
        number of candidate blobs.

        Each is searched in a window around where it was in the last frame (the whole crop
        when it was not seen)."""
        import cv2

        if self.c.blobs:
            return self._blob_markers(crop, origin)
        u0, v0 = origin
        prev = self.prev
        out = []
        r = int(0.12 * (self.ref_len or 0)) + 16
        for which in ("head", "fin"):
            wins = self.head_w if which == "head" else self.tail_w
            if not wins:
                out.append(None)
                continue
            x0, y0, x1, y1 = 0, 0, crop.shape[1], crop.shape[0]
            if prev is not None and self.ref_len is not None:
                last = (
                    prev.head_px
                    if which == "head" and prev.head_marker
                    else (prev.midline_px[-1] if which == "fin" and prev.fin_marker else None)
                )
                if last is not None:
                    cu, cv = int(last[0]) - u0, int(last[1]) - v0
                    x0, y0 = max(cu - r, 0), max(cv - r, 0)
                    x1, y1 = min(cu + r, crop.shape[1]), min(cv + r, crop.shape[0])
            if x1 - x0 < 3 or y1 - y0 < 3:
                out.append(None)
                continue
            hsv = cv2.cvtColor(crop[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
            m = None
            for lo, hi in wins:
                mi = cv2.inRange(hsv, tuple(int(v) for v in lo), tuple(int(v) for v in hi))
                m = mi if m is None else cv2.bitwise_or(m, mi)
            # the fin-tip marker may have the head marker's colour: a blob where the head marker
            # was found in this frame is not it
            excl = out[0] - np.array([x0, y0]) if which == "fin" and out and out[0] is not None else None
            c = self._compact_blob(m, hsv[..., 1] if max(lo[1] for lo, _ in wins) > 0 else None, excl)
            out.append(None if c is None else c + np.array([x0, y0]))
        return out[0], out[1], int(sum(o is not None for o in out))

    def _compact_blob(self, m, weight=None, exclude=None):
        """Sub-pixel centroid of the largest compact blob of a mask (None if none); a blob
        whose centroid lies within 3 px of ``exclude`` is skipped."""
        import cv2

        n, lab, all_areas = components(m)
        if n <= 1:
            return None
        areas = all_areas[1:].astype(float)
        hm, wm = m.shape[:2]
        if exclude is not None and -3.0 < exclude[0] < wm + 2.0 and -3.0 < exclude[1] < hm + 2.0:
            # (a centroid lies inside the mask: none within 3 px of a point farther outside it)
            cen = component_centroids(lab, n, all_areas)
            areas[np.linalg.norm(cen[1:] - exclude, axis=1) < 3.0] = -1
            if areas.max() < 0:
                return None
        i = 1 + int(np.argmax(areas))
        a = all_areas[i]
        x, y, w, h = component_box(lab, i)
        # a disc is a compact blob; the thin green fringe that 4:2:0 chroma (H.264) leaves
        # where an orange link meets blue water is not, nor is the body itself
        if a < 12 or a < 0.4 * w * h:
            return None
        if self.ref_area is not None and a > 0.1 * self.ref_area:
            return None
        sub = (lab[y : y + h, x : x + w] == i).astype(np.float32)
        if weight is not None:  # saturation-weighted (the disc's antialiased rim counts less)
            sub = sub * weight[y : y + h, x : x + w].astype(np.float32)
        mom = cv2.moments(sub)
        if mom["m00"] <= 0:
            return None
        return np.array([x + mom["m10"] / mom["m00"], y + mom["m01"] / mom["m00"]])

    def _blob_markers(self, crop, origin):
        """Compact blobs of any hue or brightness on the body: non-water pixels whose colour
        is far from the body's median colour (CIE Lab distance > ``BLOB_LAB_DISTANCE``),
        gathered into blobs of at least 12 px, filling at least 40 % of their box, at most
        3:1 (a stripe or the body's rim is not a marker). Which blob is the head's and which
        the fin tip's is decided in ``_assign_blobs``, from where they lie along the body.
        Returns (blob centroids, None, count)."""
        import cv2

        mask = self.bg.mask(crop, origin, 1)
        lab = cv2.cvtColor(crop, cv2.COLOR_BGR2LAB).astype(np.float32)
        body = lab[mask > 0]
        if len(body) < 20:
            return [], None, 0
        med = np.median(body, axis=0)
        dist = np.linalg.norm(lab - med, axis=2)
        inner = cv2.erode(mask, self.kernel)  # the body's rim mixes with the water: not a marker
        far = (dist > BLOB_LAB_DISTANCE) & (inner > 0)
        n, labels, st, cen = cv2.connectedComponentsWithStats(far.astype(np.uint8), connectivity=8)
        found = []
        for i in range(1, n):
            a, w, h = st[i, cv2.CC_STAT_AREA], st[i, 2], st[i, 3]
            if a < 12 or a < 0.4 * w * h or max(w, h) > 3 * min(w, h):
                continue
            if self.ref_area is not None and a > 0.1 * self.ref_area:
                continue
            found.append((float(dist[labels == i].mean()) * math.sqrt(a), cen[i].copy()))
        found.sort(key=lambda t: -t[0])  # most distinct first
        return [c for _, c in found], None, len(found)

    def _tail_full_res(self, crop, Q, L, origin):
        """Silhouette pixels and outline of the tail at full resolution (the part within
        0.3 L of the pivot of :func:`_far_end`), when the body is segmented at half
        resolution: a fan's trailing edge is a few half-resolution pixels long."""
        import cv2

        seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        S = np.concatenate([[0.0], np.cumsum(seg)])
        a = S[-1] * (1 - self.c.end_frac)
        piv = np.array([np.interp(a, S, Q[:, 0]), np.interp(a, S, Q[:, 1])])
        r = 0.3 * L + 4
        x0, y0 = max(int(piv[0] - r), 0), max(int(piv[1] - r), 0)
        x1, y1 = min(int(piv[0] + r) + 1, crop.shape[1]), min(int(piv[1] + r) + 1, crop.shape[0])
        if x1 - x0 < 4 or y1 - y0 < 4:
            return None, None
        m = self._open(self._mask(crop[y0:y1, x0:x1], (origin[0] + x0, origin[1] + y0), 1))
        # the component nearest the centre line's far end: the one under it, else the one of
        # the mask's pixel nearest it (the first in row order of equally near ones), filled
        # from there (8-connected: the component labelling would give, its pixels only visited)
        end = np.round(Q[-1] - [x0, y0]).astype(int)
        if 0 <= end[1] < m.shape[0] and 0 <= end[0] < m.shape[1] and m[end[1], end[0]] > 0:
            seed = (int(end[0]), int(end[1]))
        else:
            ys, xs = np.nonzero(m)
            if xs.size == 0:
                return None, None
            j = int(np.argmin((xs - end[0]) ** 2 + (ys - end[1]) ** 2))
            seed = (int(xs[j]), int(ys[j]))
        _, _, _, (bx, by, bw, bh) = cv2.floodFill(m, None, seed, 128, flags=8)
        lab, k = m, 128
        # within its box (and a pixel around it, inside the window): the same pixels and outline
        bx0, by0 = max(bx - 1, 0), max(by - 1, 0)
        sub = (lab[by0 : by + bh + 1, bx0 : bx + bw + 1] == k).astype(np.uint8)
        cnts, _ = cv2.findContours(sub, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not cnts:
            return None, None
        out = max(cnts, key=len)[:, 0].astype(np.float64) + [x0 + bx0, y0 + by0]
        # its pixels (u, v) in row order (np.nonzero's, from OpenCV, several times faster)
        pts = cv2.findNonZero(sub).reshape(-1, 2) + np.array([x0 + bx0, y0 + by0], np.int32)
        return pts.astype(np.float64), out

    def _detect(self, bgr, roi) -> FrameTrack | None:
        """One frame's detection inside ``roi``, in steps: :meth:`_silhouette` (the swimmer's
        component), :meth:`_frame_markers`, :meth:`_axis` (the principal axis), :meth:`_orient`
        (which end is the head), :meth:`_assign_blobs` (``--markers blobs``),
        :meth:`_check_head_marker`, :meth:`_slice_midline`, :meth:`_centre_line` (the tail's
        tip, :func:`_far_end`) and :meth:`_attach_fin_marker`."""
        sil = self._silhouette(bgr, roi)
        if sil is None:
            return None
        head_m, fin_m, n_blobs, blob_list = self._frame_markers(sil)
        ax = self._axis(sil.P)
        if ax is None:
            return None
        head_m = self._orient(ax, head_m, sil.origin)
        if blob_list:
            head_m, fin_m = self._assign_blobs(ax, blob_list, head_m, fin_m)
        head_m = self._check_head_marker(ax, head_m)
        rough, profile, idx = self._slice_midline(sil.P, ax)
        traced = None if sil.contrast is None else _trace_thin(sil.contrast, sil.P, 0.5 * self.bg.thr, self.ref_len)
        if traced is not None:  # a thin swimmer: its centre line traced from the head
            rough = traced
        later = None
        if traced is not None or not self.need_centre:
            centre = rough
        elif self.defer_centre:
            centre, later = rough, self._centre_later(sil, rough, ax, fin_m)
        else:
            centre = self._centre_line(sil, rough, ax.L)
        mid, fin_used, centre_m = self._attach_fin_marker(ax, rough, centre, fin_m)
        origin = np.array(sil.origin)
        mid = mid + origin
        centre = centre + origin
        centre_m = centre_m + origin if centre_m is not None else None
        head = head_m + origin if head_m is not None else np.array([np.nan, np.nan])
        u0, v0 = sil.origin
        x, y, w, h = sil.box
        bx = (u0 + x, v0 + y, u0 + x + w, v0 + y + h)
        if fin_used:
            fu, fv = mid[-1]
            bx = (min(bx[0], int(fu)), min(bx[1], int(fv)), max(bx[2], int(fu) + 1), max(bx[3], int(fv) + 1))
        return FrameTrack(
            mid, head, head_m is not None, fin_used, sil.area, bx, profile, n_blobs, centre, centre_m, later
        )

    def _centre_later(self, sil: _Silhouette, rough: np.ndarray, ax: _Axis, fin_m):
        """A function computing this frame's (centre line, centre line to the fin marker or
        None) in frame pixels later, as :meth:`_detect` would now: the background's drift state
        (gain, white-balance offset, threshold) of this frame restored meanwhile."""
        bg = self.bg
        state = (bg.gain, bg.ch_offset, bg.thr)

        def later():
            now = (bg.gain, bg.ch_offset, bg.thr)
            bg.gain, bg.ch_offset, bg.thr = state
            try:
                centre = self._centre_line(sil, rough, ax.L)
            finally:
                bg.gain, bg.ch_offset, bg.thr = now
            centre_m = self._attach_fin_marker(ax, rough, centre, fin_m)[2]
            origin = np.array(sil.origin)
            return centre + origin, (centre_m + origin if centre_m is not None else None)

        return later

    def _silhouette(self, bgr, roi) -> _Silhouette | None:
        """The swimmer's connected component inside ``roi`` (segmented at ``sil_scale``): the
        largest, or of those of its size the one nearest where it was; None when there is none
        of a swimmer's size."""
        import cv2

        f = self.sil_scale
        u0, v0, u1, v1 = roi
        if f == 0.5:  # the region on the half-resolution grid: each pixel there the mean of 2 x 2
            # (the pixel centres below), on the background's half-resolution level (and
            # OpenCV's fast exact halving: an odd size takes its general area resampling)
            u0, v0 = u0 - u0 % 2, v0 - v0 % 2
            u1, v1 = min(u1 + u1 % 2, self.W - self.W % 2), min(v1 + v1 % 2, self.H - self.H % 2)
        crop = bgr[v0:v1, u0:u1]
        if crop.size == 0:
            return None
        small = (
            crop
            if f == 1
            else cv2.resize(crop, (max((u1 - u0) // 2, 1), max((v1 - v0) // 2, 1)), interpolation=cv2.INTER_AREA)
        )
        contrast = self._contrast(small, (u0, v0), 1 / f)
        mask = self._open(self.bg.threshold(contrast, (u0, v0), 1 / f))
        n, lab, all_areas = components(mask)
        if n <= 1:
            return None
        areas = all_areas[1:]
        best = 1 + int(np.argmax(areas))
        if self.prev is not None and self.ref_area is not None and n > 2:
            # continuity: of the components of the swimmer's size, the one nearest where it was
            # (a hand or a second swimmer entering the region is not followed)
            big = np.nonzero(areas >= CONTINUITY_AREA_FRAC * self.ref_area * f * f)[0]
            if big.size > 1:
                pb = self.prev.bbox
                pc = (np.array([(pb[0] + pb[2]) / 2, (pb[1] + pb[3]) / 2]) - [u0, v0]) * f
                cen = component_centroids(lab, n, all_areas)
                best = 1 + int(big[np.argmin(np.linalg.norm(cen[1 + big] - pc, axis=1))])
        area = int(all_areas[best] / (f * f))
        if self.ref_area is not None and area < self.c.min_area_frac * self.ref_area:
            return None
        if self.ref_area is None and area < self.min_first_area:
            return None
        body = lab == best
        # its pixels (u, v) in row order (np.nonzero's, from OpenCV, several times faster) and their box
        pts = cv2.findNonZero(body.view(np.uint8)).reshape(-1, 2)
        x, y, w, h = cv2.boundingRect(pts)
        sub_mask = body[y : y + h, x : x + w]
        if self.thin:  # hysteresis: grown into the pixels above half the threshold
            x, y, w, h, sub_mask = _grow(contrast, body, 0.5 * self.bg.thr)
            area = int(np.count_nonzero(sub_mask))
            pts = cv2.findNonZero(sub_mask.view(np.uint8)).reshape(-1, 2) + np.array([x, y], np.int32)
        if self.bg.method == "luma":  # (only the luma threshold follows the body's contrast)
            self.bg.note_body(float(np.median(contrast[y : y + h, x : x + w][sub_mask])))
        P = pts.astype(np.float64)
        seg_corner = (x, y)  # the body's box at the segmentation's resolution
        if f != 1:  # centres of the half-resolution pixels in full-resolution pixels
            P = P / f + (1 / f - 1) / 2
            x, y, w, h = int(x / f), int(y / f), int(np.ceil(w / f)), int(np.ceil(h / f))
        return _Silhouette(
            crop, (u0, v0), f, P, area, (x, y, w, h), seg_corner, sub_mask, contrast if self.thin else None
        )

    def _on_body(self, sil: _Silhouette, pt):
        """``pt`` when it lies on the body's silhouette (a marker is part of it, a glint on the
        water nearby is not), else None."""
        if pt is None:
            return None
        f = sil.scale
        i, j = int(round(pt[1] * f)) - sil.seg_corner[1], int(round(pt[0] * f)) - sil.seg_corner[0]
        return pt if sil.near_body(i, j) else None

    def _frame_markers(self, sil: _Silhouette):
        """The markers found on this frame's body: (head, fin tip, candidates found, the blobs
        on the body with ``--markers blobs`` or None)."""
        head_m = fin_m = None
        n_blobs = 0
        blob_list = None
        self._frames += 1
        idle = self._frames - self._marker_last > MARKER_IDLE_FRAMES
        if self.use_markers and (not idle or self._frames % MARKER_IDLE_EVERY == 0):
            head_m, fin_m, n_blobs = self._markers(sil.crop, sil.origin)
            if head_m is not None and (not isinstance(head_m, list) or head_m) or fin_m is not None:
                self._marker_last = self._frames
            if self.c.blobs:
                blob_list, head_m = [b for b in head_m if self._on_body(sil, b) is not None], None
            else:  # (the fin-tip marker may float beyond the silhouette: our robot's edge-on fin)
                head_m = self._on_body(sil, head_m)
        return head_m, fin_m, n_blobs, blob_list

    @staticmethod
    def _axis(P: np.ndarray) -> _Axis | None:
        """The principal axis of the silhouette's pixels; None for a body shorter than 8 px."""
        mean = _mean_rows(P)
        D = P - mean
        # np.cov(D.T), its steps written out (the same numbers, less overhead)
        X = np.array(D.T, dtype=np.float64)
        X -= X.mean(axis=1)[:, None]
        C = np.dot(X, X.T)
        C *= np.true_divide(1, len(P) - 1)
        evals, evecs = np.linalg.eigh(C)
        e = evecs[:, 1]
        s = D @ e
        smin, smax = s.min(), s.max()
        L = smax - smin
        if L < 8:
            return None
        return _Axis(mean, e, s, smin, smax, L, D)

    def _orient(self, ax: _Axis, head_m, origin):
        """Turn ``ax`` to point from the head to the tail: the head marker decides, else the
        wider end kept where it was (a fin marker alone does not decide it: one false green
        blob near the head would flip the body). Returns the head marker, None when it jumped
        to where the tail was."""
        u0, v0 = origin
        mean, e, s, smin, smax, L = ax.mean, ax.e, ax.s, ax.smin, ax.smax, ax.L
        if head_m is not None and self.prev is not None:
            # the head marker cannot jump to where the tail was (a blob of its colour on the fin)
            pn, pt = self.prev.midline_px[0] - [u0, v0], self.prev.midline_px[-1] - [u0, v0]
            if np.linalg.norm(head_m - pt) < np.linalg.norm(head_m - pn):
                head_m = None
        if head_m is not None:
            head_first = (head_m - mean) @ e < 0
        else:
            z0, z1 = self.c.head_zone
            n_lo = int(np.count_nonzero((s > smin + z0 * L) & (s < smin + z1 * L)))
            n_hi = int(np.count_nonzero((s < smax - z0 * L) & (s > smax - z1 * L)))
            head_first = n_lo >= n_hi
            if self.prev is not None:  # keep the head where it was (the ends do not swap)
                prev_nose = self.prev.midline_px[0] - np.array([u0, v0])
                lo_pt = mean + smin * e
                hi_pt = mean + smax * e
                if min(np.linalg.norm(lo_pt - prev_nose), np.linalg.norm(hi_pt - prev_nose)) < 0.25 * L:
                    head_first = np.linalg.norm(lo_pt - prev_nose) < np.linalg.norm(hi_pt - prev_nose)
        if not head_first:
            ax.e, ax.s, ax.smin, ax.smax = -e, -s, -smax, -smin
        return head_m

    @staticmethod
    def _assign_blobs(ax: _Axis, blob_list, head_m, fin_m):
        """``--markers blobs``: blobs do not decide which end is the head (a glint or a dark fin
        would flip the body): the silhouette did; the head marker is the blob in the front
        quarter most distinct, the fin-tip marker one within 7 % of the tail end."""
        mean, e, smin, L = ax.mean, ax.e, ax.smin, ax.L
        nv = np.array([-e[1], e[0]])
        pos = np.array([((b - mean) @ e - smin) / L for b in blob_list])
        off = np.array([abs((b - mean) @ nv) for b in blob_list]) / L
        front = np.nonzero((pos < 0.25) & (off < 0.1))[0]
        if front.size:  # the most distinct (the list is sorted so)
            head_m = blob_list[int(front[0])]
        back = np.nonzero((pos > 0.93) & (off < 0.15))[0]
        if back.size:
            fin_m = blob_list[int(back[0])]
        return head_m, fin_m

    def _check_head_marker(self, ax: _Axis, head_m):
        """The head marker, or None when it is not on the body's axis or does not ride with the
        body (updates the running distance behind the nose it keeps)."""
        mean, e, smin, L = ax.mean, ax.e, ax.smin, ax.L
        if head_m is not None and self.ref_len is not None:
            # a marker is on the body: not farther from its axis than a fifth of the length
            if abs((head_m - mean) @ np.array([-e[1], e[0]])) > 0.2 * L:
                head_m = None
        if head_m is not None:
            # and it rides with the body: its distance behind the nose stays what it was (a
            # glint the body swims past does not)
            d_nose = float((head_m - mean) @ e - smin)
            if self.head_offset is not None and abs(d_nose - self.head_offset) > 0.06 * L:
                head_m = None
            else:
                self.head_offset = d_nose if self.head_offset is None else 0.9 * self.head_offset + 0.1 * d_nose
        return head_m

    def _slice_midline(self, P: np.ndarray, ax: _Axis):
        """The midline: the silhouette sliced across the axis in ``n_slices`` bins, each slice's
        centre a point, the nose and the tail end on the line closing it; refined by slicing
        across that first midline. Returns (midline, width profile, each pixel's slice)."""
        mean, e, s, smin, smax, L = ax.mean, ax.e, ax.s, ax.smin, ax.smax, ax.L
        nvec = np.array([-e[1], e[0]])
        lat = ax.D @ nvec
        K = self.c.n_slices
        idx = np.minimum(((s - smin) / L * K).astype(np.int64), K - 1)
        cnt = np.bincount(idx, minlength=K)
        ok = cnt > 0
        profile = cnt / max(cnt.max(), 1)
        sl = np.bincount(idx, weights=s, minlength=K)[ok] / cnt[ok]
        ll = np.bincount(idx, weights=lat, minlength=K)[ok] / cnt[ok]
        pts = mean + np.outer(sl, e) + np.outer(ll, nvec)
        nose = mean + smin * e + ll[0] * nvec
        tail = mean + smax * e + ll[-1] * nvec
        rough = np.vstack([nose, pts, tail])
        if self.c.refine and len(rough) >= 4 and ok.all():
            st_ = self.c.refine_stride
            rough = _refine(P[::st_], idx[::st_], rough, K)
        return rough, profile, idx

    def _centre_line(self, sil: _Silhouette, rough: np.ndarray, L: float) -> np.ndarray:
        """The centre line with its last part redrawn to the tail's tip found on the outline
        (:func:`_far_end`; at full resolution when segmented at half); ``rough`` itself when
        the outline is too short."""
        centre = rough
        if len(rough) >= 4 and sil.outline is not None and len(sil.outline) >= 12:
            tp, to = (sil.P, sil.outline) if sil.scale == 1 else self._tail_full_res(sil.crop, rough, L, sil.origin)
            if tp is not None:
                centre = _far_end(tp, rough, self.c.end_frac, to)
        return centre

    @staticmethod
    def _attach_fin_marker(ax: _Axis, rough: np.ndarray, centre: np.ndarray, fin_m):
        """The midline ending at the fin-tip marker when it is beside the body
        and not ahead of the tail end; returns (midline, marker used, the continuous centre
        line redrawn to it or None), in crop pixels."""
        mean, e, L = ax.mean, ax.e, ax.L
        nvec = np.array([-e[1], e[0]])
        poly = [rough]
        fin_used = False
        centre_m = None
        tail = rough[-1]
        if fin_m is not None and abs((fin_m - mean) @ nvec) > 0.45 * L:
            fin_m = None  # not beside the body (a glint)
        if fin_m is not None and (fin_m - tail) @ e > -0.1 * L:
            if (fin_m - tail) @ e > 1.0:
                poly.append(fin_m[None])
            else:
                poly[-1] = np.vstack([rough[:-1], fin_m[None]])
            fin_used = True
            # the continuous centre line: the one redrawn to the tail's tip, its tip moved to
            # the marker (the slice-centre line hooks into a bent fan's corner)
            centre_m = _redraw_to(centre, fin_m) if centre is not rough else np.vstack(poly)
        return np.vstack(poly), fin_used, centre_m

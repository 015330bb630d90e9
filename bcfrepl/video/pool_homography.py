"""Pixel -> pool-frame centimetres for overhead footage (paper Sec. 4.2: the pool, 2.5 m x 4 m).

A :class:`Calibration` is a plane homography from image pixels (OpenCV convention: the
centre of the top-left pixel is (0, 0), v grows downwards) to the pool frame in cm
(x, y on the water surface, y to the left of x, seen from above). Four ways to get one:

``Calibration.from_scale(cm_per_px)``
    a known scale for a camera looking straight down; pool x = image right, pool y =
    image up, origin at the top-left pixel.
``Calibration.from_points(image_px, pool_cm)``
    four (or more) points of known position on the water plane, e.g. the pool's corners
    measured with a tape (``{"image_px": [[u, v], ...], "pool_cm": [[x, y], ...]}``);
    corrects perspective.
``Calibration.from_checkerboard(frames, inner_corners, square_cm)``
    a checkerboard floating on the water in the first frames; its first inner corner is
    the pool origin, its rows the pool x axis.
``Calibration.from_aruco(frames, dictionary, marker_cm)``
    one ArUco marker lying on the water in the first frames; its centre is the origin, its
    top edge's direction the pool x axis.

A calibration file is JSON with one of the keys ``cm_per_px``, ``image_px`` + ``pool_cm``,
``checkerboard`` (``{"inner_corners": [nx, ny], "square_cm": s}``) or ``aruco``
(``{"dictionary": "DICT_4X4_50", "marker_cm": s}``), either at the top level or under
``"calibration"`` (so the ground-truth file written by ``bcfrepl video synth`` is itself a
calibration file).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError, read_json_file


@dataclass
class Calibration:
    """Plane homography pixel -> pool cm; ``source`` says how it was obtained."""

    H_px_to_cm: np.ndarray
    source: str = "homography"

    def __post_init__(self):
        self.H_px_to_cm = np.asarray(self.H_px_to_cm, float).reshape(3, 3)
        if not np.all(np.isfinite(self.H_px_to_cm)) or abs(np.linalg.det(self.H_px_to_cm)) < 1e-15:
            raise UsageError("calibration: the homography is degenerate (are the points collinear?)")
        self.H_cm_to_px = np.linalg.inv(self.H_px_to_cm)

    # --- constructors -----------------------------------------------------------------
    @classmethod
    def from_scale(cls, cm_per_px: float) -> Calibration:
        if not (np.isfinite(cm_per_px) and cm_per_px > 0):
            raise UsageError(f"--scale: must be a number of cm per pixel > 0, got {cm_per_px}")
        s = float(cm_per_px)
        return cls(np.array([[s, 0, 0], [0, -s, 0], [0, 0, 1.0]]), f"scale {s:g} cm/px")

    @classmethod
    def from_points(cls, image_px, pool_cm, source: str = "points") -> Calibration:
        import cv2

        src = np.asarray(image_px, np.float64).reshape(-1, 2)
        dst = np.asarray(pool_cm, np.float64).reshape(-1, 2)
        if len(src) < 4 or len(src) != len(dst):
            raise UsageError(f"calibration: need >= 4 matching image_px / pool_cm points, got {len(src)} / {len(dst)}")
        H, _ = cv2.findHomography(src, dst, 0)
        if H is None:
            raise UsageError("calibration: no homography fits these points (collinear?)")
        return cls(H, f"{source} ({len(src)} points)")

    @classmethod
    def from_checkerboard(cls, frames, inner_corners, square_cm: float) -> Calibration:
        """Find a checkerboard with ``inner_corners`` = (nx, ny) in the first of ``frames``."""
        import cv2

        nx, ny = (int(v) for v in inner_corners)
        for frame in frames:
            gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            ok, corners = cv2.findChessboardCorners(gray, (nx, ny), cv2.CALIB_CB_ADAPTIVE_THRESH)
            if not ok:
                continue
            corners = cv2.cornerSubPix(
                gray, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
            )
            gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
            pool = np.stack([gx.ravel(), -gy.ravel()], 1) * float(square_cm)
            return cls.from_points(corners.reshape(-1, 2), pool, source=f"checkerboard {nx}x{ny}")
        raise UsageError(f"calibration: no {nx}x{ny} checkerboard found in the first {len(frames)} frames")

    @classmethod
    def from_aruco(cls, frames, dictionary: str, marker_cm: float) -> Calibration:
        import cv2

        if not hasattr(cv2.aruco, dictionary):
            raise UsageError(f"calibration: unknown ArUco dictionary {dictionary!r}")
        det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)))
        h = float(marker_cm) / 2
        for frame in frames:
            corners, ids, _ = det.detectMarkers(frame)
            if ids is not None and len(ids):
                # corner order: top-left, top-right, bottom-right, bottom-left (marker frame)
                pool = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
                return cls.from_points(corners[0].reshape(4, 2), pool, source=f"aruco {dictionary}")
        raise UsageError(f"calibration: no ArUco marker ({dictionary}) found in the first {len(frames)} frames")

    @classmethod
    def from_dict(cls, doc: dict, frames=None, where: str = "calibration") -> Calibration:
        doc = doc.get("calibration", doc) if isinstance(doc, dict) else doc
        if not isinstance(doc, dict):
            raise UsageError(f"{where}: expected a JSON object")
        if "cm_per_px" in doc:
            return cls.from_scale(float(doc["cm_per_px"]))
        if "H_px_to_cm" in doc:
            return cls(np.asarray(doc["H_px_to_cm"], float), doc.get("source", "homography"))
        if "image_px" in doc and "pool_cm" in doc:
            return cls.from_points(doc["image_px"], doc["pool_cm"], source=doc.get("source", "points"))
        if "checkerboard" in doc or "aruco" in doc:
            if frames is None:
                raise UsageError(f"{where}: a board calibration needs the video's first frames")
            if "checkerboard" in doc:
                cb = doc["checkerboard"]
                return cls.from_checkerboard(frames, cb["inner_corners"], cb["square_cm"])
            ar = doc["aruco"]
            return cls.from_aruco(frames, ar.get("dictionary", "DICT_4X4_50"), ar["marker_cm"])
        raise UsageError(f"{where}: needs one of cm_per_px, image_px+pool_cm, checkerboard, aruco")

    @classmethod
    def load(cls, path, frames=None) -> Calibration:
        p = Path(path)
        doc = read_json_file(p, "--calib")
        try:
            return cls.from_dict(doc, frames, where=f"--calib {p.name}")
        except (KeyError, TypeError, ValueError) as e:
            raise UsageError(f"--calib {p.name}: malformed ({e})") from None

    # --- mapping ------------------------------------------------------------------------
    def to_cm(self, px: np.ndarray) -> np.ndarray:
        """(..., 2) pixel coordinates -> (..., 2) pool cm."""
        return _apply(self.H_px_to_cm, px)

    def to_px(self, cm: np.ndarray) -> np.ndarray:
        return _apply(self.H_cm_to_px, cm)

    def to_dict(self) -> dict:
        return {"H_px_to_cm": self.H_px_to_cm.tolist(), "source": self.source}


def _apply(H: np.ndarray, pts) -> np.ndarray:
    pts = np.asarray(pts, float)
    flat = pts.reshape(-1, 2)
    hom = flat @ H[:, :2].T + H[:, 2]
    return (hom[:, :2] / hom[:, 2:3]).reshape(pts.shape)

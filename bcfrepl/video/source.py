"""Frames of a clip and when each was taken: one-line errors for files that are not usable footage.

:class:`VideoSource` reads any container OpenCV's FFmpeg reads, at any frame rate a camera
records (up to :data:`MAX_FPS`; ``--fps`` overrides a container that stores a high-speed
capture at a playback rate), and gives each frame's time (:meth:`VideoSource.times_s`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

# FFmpeg's own log lines (e.g. "[mjpeg @ 0x...] overread 8" on a cut file) would break the
# one-line error contract; our messages say what went wrong instead.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from ..errors import UsageError  # noqa: E402

#: the highest frame rate accepted (high-speed cameras film fish at 500 - 5000 fps)
MAX_FPS = 10_000.0


class VideoSource:
    """Frames of a clip with one-line errors for files that are not usable footage."""

    def __init__(self, path, fps: float | None = None):
        import cv2

        self.path = p = Path(path)
        if not p.exists():
            raise UsageError(f"{p}: no such file")
        if p.is_dir():
            raise UsageError(f"{p}: is a directory, not a video")
        if p.stat().st_size == 0:
            raise UsageError(f"{p}: empty file (0 bytes), no frames")
        from .containers import mp4_has_index

        # FFmpeg's decoding threads: as many as the cores this process may run on (FFmpeg's own
        # count ignores the process's CPU affinity; extra threads on one core only cost)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        cap = cv2.VideoCapture(str(p), cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, max(1, cores)])
        if not cap.isOpened():
            if mp4_has_index(p) is False:
                raise UsageError(
                    f"{p}: truncated mp4/mov without its index: the writer puts the index (moov box) at "
                    "the end and the file was cut before it, so no frame can be located; repair it "
                    "with untrunc and an intact clip from the same camera, and record fragmented "
                    "MP4 or MKV to survive a cut (see bcfrepl/video/README.md)"
                )
            raise UsageError(f"{p}: not a video (OpenCV/FFmpeg cannot decode it)")
        ok, first = cap.read()
        if not ok or first is None:
            cap.release()
            raise UsageError(f"{p}: a video container with no readable frames")
        self.cap = cap
        self.first = first
        self.pts_ms = [float(cap.get(cv2.CAP_PROP_POS_MSEC))]  # presentation times, one per frame read
        self.fps_given = fps is not None
        self.height, self.width = first.shape[:2]
        self.declared_frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        f = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if fps is not None:
            f = float(fps)
            if not (math.isfinite(f) and 0 < f <= MAX_FPS):
                cap.release()
                raise UsageError(f"--fps: must be a frame rate in fps, > 0 and <= {MAX_FPS:g}, got {fps!r}")
        elif not (math.isfinite(f) and f > 0):
            cap.release()
            raise UsageError(f"{p}: the container does not say its frame rate; give --fps")
        elif f > MAX_FPS:
            cap.release()
            raise UsageError(
                f"{p}: the container's frame rate ({f:g} fps) is above {MAX_FPS:g} fps, beyond any camera's "
                "(a time base, not a rate); give --fps"
            )
        self.fps = f

    def frames(self, hold: int = 0):
        """Yield (index, frame) from the first frame on. ``hold``: the frames 1 ... hold - 1 are
        decoded into the slots of one array allocated for them (the caller keeps them together,
        as the background's learning frames are; one large allocation backed by huge pages
        where the system gives them, instead of a fresh 2.7 MB per 1280x720 frame, each
        touched page by page, which costs as much as decoding the frame); the same pixels."""
        import cv2

        yield 0, self.first
        store = np.empty((hold - 1,) + self.first.shape, self.first.dtype) if hold > 1 else None
        i = 1
        while True:
            ok, fr = self.cap.read() if store is None or i >= hold else self.cap.read(store[i - 1])
            if not ok or fr is None:
                break
            self.pts_ms.append(float(self.cap.get(cv2.CAP_PROP_POS_MSEC)))
            yield i, fr
            i += 1
        self.frames_read = i

    def times_s(self, n: int) -> tuple[np.ndarray, str]:
        """Times of the first ``n`` frames and where they come from: ``--fps`` when given (a
        high-speed file whose container rate is wrong), else the container's presentation
        times when they exist and increase (a variable frame rate), else index / frame rate."""
        idx = np.arange(n, dtype=np.float64)
        if self.fps_given:
            return idx / self.fps, f"frame index / --fps {self.fps:g}"
        pts = np.asarray(self.pts_ms[:n], float) / 1000.0
        if pts.size == n and n >= 2 and np.all(np.isfinite(pts)) and np.all(np.diff(pts) > 0):
            pts = pts - pts[0]
            regular = np.allclose(pts, idx / self.fps, rtol=0, atol=0.25 / self.fps)
            how = "the container's presentation times" + (
                f" (constant rate, {self.fps:g} fps)" if regular else " (a variable frame rate)"
            )
            return pts, how
        return idx / self.fps, f"frame index / the container's rate {self.fps:g} fps (no usable presentation times)"

    def close(self):
        self.cap.release()

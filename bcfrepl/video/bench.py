"""Throughput benchmark of the video analysis (``make bench`` calls :func:`bench`; issue 5:
at least 4 x real time on 1280x720, 30 fps footage on one core)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .analyze import analyze_video


def bench(seconds: float = 4.0, repeats: int = 3, clip=None) -> dict:
    """Throughput of :func:`analyze_video` on 1280x720, 30 fps footage, one thread (OpenCV
    single-threaded, the process pinned to one core for the duration). Uses the sample clip
    in ``data/video`` (or renders one). Reports the median over ``repeats`` of the real-time
    factor (clip length / wall time), and the decode-only factor measured side by side."""
    import tempfile
    import time

    import cv2

    from .. import paths
    cv2.setNumThreads(1)
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if affinity:  # one core, restored afterwards
        os.sched_setaffinity(0, {min(affinity)})
    if clip is None:
        clip = paths.DATA / "video" / "sample_swim.mp4"
        if not Path(clip).is_file():
            from ..gaits import Gait
            from .synth import SynthConfig, synthesize
            clip = Path(tempfile.mkdtemp()) / "bench.mp4"
            synthesize(Gait.make(1.0), "default", SynthConfig(duration_s=seconds), out=clip, progress=False)
    full, dec = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        r = analyze_video(clip, progress=False)
        full.append(time.perf_counter() - t)
        cap = cv2.VideoCapture(str(clip))
        t = time.perf_counter()
        while cap.read()[0]:
            pass
        dec.append(time.perf_counter() - t)
        cap.release()
    if affinity:
        os.sched_setaffinity(0, affinity)
    dur = r["frames_read"] / r["fps"]
    out = {"clip": str(clip), "size": f"{r['width_px']}x{r['height_px']}", "fps": r["fps"], "clip_s": dur,
           "analyze_x_realtime_median": float(dur / np.median(full)),
           "decode_only_x_realtime_median": float(dur / np.median(dec)),
           "analyze_ms_per_frame_median": float(np.median(full) / r["frames_read"] * 1000),
           "target_x_realtime": 4.0}
    print("video analyze: {analyze_x_realtime_median:.1f} x real time on {size} @ {fps:g} fps "
          "({analyze_ms_per_frame_median:.1f} ms/frame; decoding alone {decode_only_x_realtime_median:.1f} x; "
          "target 4 x)".format(**out))
    return out

"""Writing clips that survive truncation, and telling where a truncated clip was cut.

Our writer (``bcfrepl video synth``, the ``--overlay`` of ``analyze``) uses PyAV, the
FFmpeg bindings whose wheels ship their own FFmpeg:

* ``.mp4`` / ``.mov``: H.264 (libx264, yuv420p, ``tune=fastdecode``: no CABAC and no
  deblocking filter, which decodes about 1.7 x faster than x264's defaults, close to
  MPEG-4 part 2; a camera's H.264 costs the reader more) in a *fragmented* MP4: an empty index
  (``moov``) first, then one self-describing fragment (``moof`` + ``mdat``) per keyframe
  interval (``gop_frames``, half a second by default). A file cut anywhere (a full disk,
  a crash, a partial copy) still opens, and every fragment before the cut decodes.
* ``.avi`` / ``.mkv``: Motion-JPEG. AVI keeps its frame index (``idx1``) at the end, but
  FFmpeg reads an AVI without it frame by frame, so a cut AVI also opens.

The reader (:class:`bcfrepl.video.analyze.VideoSource`, OpenCV's FFmpeg) decodes up to
the last whole frame of a cut file; :func:`container_cut` says *that* the file was cut and
where, from the container's own structure (ISO-BMFF box sizes, the RIFF size of an AVI),
so the warning does not depend on a frame count the container may not declare (a
fragmented MP4 declares only the fragments that are there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsageError

#: codec per container of our writer
CODECS = {".mp4": "libx264", ".mov": "libx264", ".avi": "mjpeg", ".mkv": "mjpeg"}
#: fragmented MP4: the (empty) index first, a fragment per keyframe
FRAGMENTED = "frag_keyframe+empty_moov+default_base_moof"


class ClipWriter:
    """BGR uint8 frames -> a clip that survives truncation (see the module doc)."""

    def __init__(self, path, fps: float, size_wh: tuple[int, int], crf: int = 20, gop_frames: int | None = None):
        from fractions import Fraction

        import av

        self.path = Path(path)
        ext = self.path.suffix.lower()
        if ext not in CODECS:
            raise UsageError(f"{self.path}: unsupported container {ext!r}; use one of {sorted(CODECS)}")
        w, h = int(size_wh[0]), int(size_wh[1])
        codec = CODECS[ext]
        if codec == "libx264" and (w % 2 or h % 2):
            raise UsageError(f"{self.path}: H.264 needs an even width and height, got {w}x{h}")
        opts = {"movflags": FRAGMENTED} if ext in (".mp4", ".mov") else {}
        try:
            self.c = av.open(str(self.path), "w", options=opts)
        except Exception as e:  # noqa: BLE001 - PyAV raises OSError subclasses with FFmpeg's text
            raise UsageError(f"{self.path}: cannot write ({e})") from None
        rate = Fraction(fps).limit_denominator(1001)
        s = self.c.add_stream(
            codec,
            rate=rate,
            options={"crf": str(crf), "preset": "veryfast", "tune": "fastdecode"} if codec == "libx264" else {},
        )
        s.width, s.height = w, h
        s.pix_fmt = "yuv420p" if codec == "libx264" else "yuvj420p"
        if codec == "mjpeg":
            s.codec_context.qmin = s.codec_context.qmax = 3  # quality fixed (about OpenCV's MJPG default)
        s.codec_context.gop_size = gop_frames or max(int(round(fps / 2)), 1)
        s.thread_count = 1
        self.s = s
        self.n = 0

    def write(self, bgr: np.ndarray) -> None:
        import av

        fr = av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
        for pk in self.s.encode(fr):
            self.c.mux(pk)
        self.n += 1

    def close(self) -> None:
        if self.c is None:
            return
        for pk in self.s.encode():
            self.c.mux(pk)
        self.c.close()
        self.c = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass(frozen=True)
class Cut:
    """Where a container ends short of what it declares."""

    file_bytes: int
    declared_bytes: int  #: where the box (mp4/mov) or the RIFF data (avi) that was cut would end
    where: str  #: e.g. "inside its 'mdat' box, which runs to byte 150502"


def iso_boxes(path: Path) -> list[tuple[str, int, int]] | None:
    """Top-level ISO-BMFF boxes (type, offset, size) of an mp4/mov; None if not such a file.
    The size of the last box may run past the end of the file (a cut)."""
    size_total = path.stat().st_size
    out = []
    with open(path, "rb") as f:
        head = f.read(12)
        if len(head) < 8 or head[4:8] not in (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip"):
            return None
        pos = 0
        while pos + 8 <= size_total:
            f.seek(pos)
            hdr = f.read(16)
            size = int.from_bytes(hdr[:4], "big")
            kind = hdr[4:8].decode("latin-1")
            if size == 1 and len(hdr) >= 16:
                size = int.from_bytes(hdr[8:16], "big")
            elif size == 0:  # "to the end of the file"
                size = size_total - pos
            if size < 8:
                out.append((kind, pos, size_total - pos))
                break
            out.append((kind, pos, size))
            pos += size
    return out


def mp4_has_index(path: Path) -> bool | None:
    """For an mp4/mov: is the index ('moov' box) there? None if not such a file."""
    boxes = iso_boxes(Path(path))
    if boxes is None:
        return None
    return any(k == "moov" for k, _, _ in boxes)


def container_cut(path) -> Cut | None:
    """How a truncated mp4/mov/avi was cut; None when it is whole (or of another kind)."""
    p = Path(path)
    n = p.stat().st_size
    boxes = iso_boxes(p)
    if boxes is not None:
        if not boxes:
            return None
        kind, off, size = boxes[-1]
        if off + size > n:
            return Cut(n, off + size, f"inside its '{kind}' box, which runs to byte {off + size}")
        return None
    with open(p, "rb") as f:
        h = f.read(12)
    if len(h) == 12 and h[:4] == b"RIFF" and h[8:12] == b"AVI ":
        declared = int.from_bytes(h[4:8], "little") + 8
        if declared > n:
            return Cut(n, declared, f"inside the AVI's data, which runs to byte {declared}")
    return None

"""Throughput benchmark of the video analysis (``make bench`` calls :func:`bench`; target: at
least 4 x real time on 1280x720, 30 fps footage on one core, and at least the reference
version's speed on the same clips in the same run), and the older MuJoCo-only accuracy table
(Sec. 5.2, Fig. 6).

``python -m bcfrepl.video.bench --write`` runs :func:`bench` alone, saves its record
(``data/video/bench.json``) and fills the ``video-bench`` block of ``bcfrepl/video/README.md``
(:func:`render_block`; ``tests/test_video_fishgen.py`` checks the block is the saved record's).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from ..errors import UsageError
from .analyze import analyze_video

#: the reference version of the video analysis (stations only, before the continuous body
#: mode, markers and cycle confidence were added): ``bench`` times it
#: side by side with the current code, loaded from git into ``bcfrepl._video_ref``
REFERENCE_COMMIT = "792c23de6c2e1766049e9cdfc85b1aa38f6733c0"


def reference_analyze(commit: str = REFERENCE_COMMIT):
    """``analyze_video`` of the video package at ``commit`` (read with ``git show`` from the
    repository this package lives in), importable beside the current one; None without git."""
    import importlib
    import importlib.util
    import subprocess
    import sys
    import tempfile

    name = "bcfrepl._video_ref" + ("" if commit == REFERENCE_COMMIT else "_" + commit[:10])
    if name + ".analyze" in sys.modules:
        return sys.modules[name + ".analyze"].analyze_video
    root = Path(__file__).resolve().parents[2]
    d = Path(tempfile.mkdtemp(prefix="video_ref_"))
    for mod in ("analyze", "track", "calib", "io", "background"):  # the module names at that commit
        try:
            r = subprocess.run(
                ["git", "-C", str(root), "show", f"{commit}:bcfrepl/video/{mod}.py"], capture_output=True
            )
        except OSError:
            return None
        if r.returncode != 0:
            if mod in ("analyze", "track"):
                return None
            continue  # a module that did not exist at that commit
        (d / f"{mod}.py").write_bytes(r.stdout)
    (d / "__init__.py").write_text('"""The video analysis at an earlier commit (bcfrepl.video.bench)."""\n')
    spec = importlib.util.spec_from_file_location(name, d / "__init__.py", submodule_search_locations=[str(d)])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    return importlib.import_module(name + ".analyze").analyze_video


def bench(seconds: float = 4.0, repeats: int = 3, clip=None) -> dict:
    """Throughput of :func:`analyze_video` on 1280x720, 30 fps footage, one thread (OpenCV
    single-threaded, the process pinned to one core for the duration), side by side with the
    reference version (:data:`REFERENCE_COMMIT`), interleaved in every repeat: on the
    shipped robot sample (``data/video``; the new code picks the robot's stations there) and
    on a clip of the independent generator (``fishgen``, a 45 cm swimmer; the new code's
    continuous centre line). Medians over ``repeats`` of the real-time factor (clip length /
    wall time; and clip length / CPU time, which the machine's other jobs inflate less), and the
    decode-only factor of the sample. The new code also runs a second time in every repeat (an
    A/A control, ``new/again``): the ratio identical code shows is the noise of the new / old
    ratio; the codes' order turns every repeat, and each ratio's quartiles over the repeats are kept."""
    import tempfile
    import time

    import cv2

    from .. import paths
    from ..params import load_params
    from .fishgen import Scene, Swimmer, render

    cv2.setNumThreads(1)
    params = load_params("default")  # a benchmark main: the set is resolved here, once
    if clip is None:
        clip = paths.DATA / "video" / "sample_swim.mp4"
        if not Path(clip).is_file():
            from ..gaits import Gait
            from .synth import SynthConfig, synthesize

            clip = Path(tempfile.mkdtemp()) / "bench.mp4"
            synthesize(Gait.make(1.0), params, SynthConfig(duration_s=seconds), out=clip, progress=False)
    fish = Path(tempfile.mkdtemp()) / "fish.mp4"
    render(
        Swimmer(body_length_cm=45, wavelength_cm=30, speed_cm_s=20, freq_hz=1.0, heading_deg=20, tail_amp_cm=3.5),
        Scene(width_px=1280, height_px=720, duration_s=seconds, seed=0),
        fish,
    )
    grey = Path(tempfile.mkdtemp()) / "fish_grey.mp4"
    render(
        Swimmer(body_length_cm=45, wavelength_cm=30, speed_cm_s=20, freq_hz=1.0, heading_deg=20, tail_amp_cm=3.5),
        Scene(width_px=1280, height_px=720, duration_s=seconds, seed=0, floor="grey"),
        grey,
    )
    old = reference_analyze()
    # "again": the new code a second time, interleaved like the rest (an A/A control): the
    # ratio identical code shows in the same run is the noise a new / old ratio is read against
    codes = (
        {"new": functools.partial(analyze_video, params=params)}
        | ({"old": old} if old is not None else {})
        | {"again": functools.partial(analyze_video, params=params)}
    )
    clips = {"robot sample": Path(clip), "fishgen": fish, "fishgen grey floor": grey}
    blue_only = {"fishgen grey floor"}  # the reference analysis refuses water that is not blue
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if affinity:  # one core, restored afterwards
        os.sched_setaffinity(0, {min(affinity)})
    times = {(c, k): [] for c in codes for k in clips}
    cpu = {(c, k): [] for c in codes for k in clips}  # CPU seconds: what the machine's other jobs do not inflate
    frames = {}
    dec = []
    try:
        for fn in codes.values():  # warm-up (imports, caches: a whole clip, so every lazy import is done), not timed
            fn(clip, progress=False)
        names = list(codes)
        for rep in range(repeats):
            # the codes' order turned by one every repeat (none always runs first, or after another)
            order = names[rep % len(names) :] + names[: rep % len(names)]
            for k, f in clips.items():
                for c in order:
                    fn = codes[c]
                    if c in ("old", "again") and k in blue_only:
                        continue
                    t, tc = time.perf_counter(), time.process_time()
                    try:
                        r = fn(f, progress=False)
                    except UsageError:  # the old code stops on some footage after reading it all
                        r = None
                    times[(c, k)].append(time.perf_counter() - t)
                    cpu[(c, k)].append(time.process_time() - tc)
                    if r is not None and c == "new":
                        frames[k] = (r["frames_read"], r["fps"])
            cap = cv2.VideoCapture(str(clip))
            t = time.perf_counter()
            while cap.read()[0]:
                pass
            dec.append(time.perf_counter() - t)
            cap.release()
    finally:
        if affinity:
            os.sched_setaffinity(0, affinity)
    out = {"size": "1280x720", "fps": 30.0, "target_x_realtime": 4.0, "reference_commit": REFERENCE_COMMIT[:10]}
    for (c, k), ts in times.items():
        if not ts:
            continue
        n, fps = frames[k]
        out[f"{c} {k} x_realtime_median"] = float(n / fps / np.median(ts))
        out[f"{c} {k} x_realtime_cpu_median"] = float(n / fps / np.median(cpu[(c, k)]))
    for c in ("old", "again"):
        if c not in codes:
            continue
        for k in clips.keys() - blue_only:
            # per repeat, how much faster the new code ran than ``c`` (the same repeat's two runs)
            r_wall = [o / n for o, n in zip(times[(c, k)], times[("new", k)])]
            r_cpu = [o / n for o, n in zip(cpu[(c, k)], cpu[("new", k)])]
            out[f"new/{c} {k} median ratio"] = float(np.median(r_wall))
            out[f"new/{c} {k} cpu median ratio"] = float(np.median(r_cpu))
            out[f"new/{c} {k} ratio quartiles"] = [float(np.percentile(r_wall, 25)), float(np.percentile(r_wall, 75))]
    n, fps = frames["robot sample"]
    out["decode_only_x_realtime_median"] = float(n / fps / np.median(dec))
    out["analyze_x_realtime_median"] = out["new robot sample x_realtime_median"]
    for k in clips:
        line = f"video analyze, {k}: new {out[f'new {k} x_realtime_median']:.1f} x real time"
        if "old" in codes and k not in blue_only:
            line += (
                f", old ({REFERENCE_COMMIT[:7]}) {out[f'old {k} x_realtime_median']:.1f} x, new/old speed "
                f"{out[f'new/old {k} median ratio']:.2f} (by CPU time {out[f'new/old {k} cpu median ratio']:.2f})"
            )
        if k not in blue_only:
            line += f", new against itself {out[f'new/again {k} median ratio']:.2f}"
        print(line + " (1280x720 @ 30 fps, one core; target 4 x)")
    print(f"decoding alone {out['decode_only_x_realtime_median']:.1f} x")
    fish.unlink(missing_ok=True)
    grey.unlink(missing_ok=True)
    return out


def accuracy_table(
    seconds: float = 3.0, seed: int = 1, bare_seeds=(1, 2), bare_lags=(0.3, 0.6, 1.0), heads=("big", "small")
) -> list[str]:
    """The README's accuracy tables (1280x720, 30 fps, every nuisance on), video / truth:

    1. footage with markers: psi 1.0 and 0.3 rendered here (``seed``) plus the shipped sample
       (psi 0.6), each analysed with the markers and silhouette-only (``--markers off``), and
       the fin-track wavelength ratios between the three gaits;
    2. footage without markers (nothing but the robot's own silhouette): every lag of
       ``bare_lags`` x head of ``heads`` x seed of ``bare_seeds``.
    """
    import json
    import tempfile

    from tqdm.auto import tqdm

    from .. import paths
    from ..gaits import Gait
    from ..params import load_params
    from .synth import SynthConfig, synthesize

    params = load_params("default")  # a benchmark main: the set is resolved here, once
    d = Path(tempfile.mkdtemp())
    keys = ["tail_beat_hz", "track_wavelength_cm", "body_wavelength_cm", "speed_cm_s", "amplitude_cm"]

    def cells(r, t):
        return " | ".join(f"{r[k]:.2f} / {t[k]:.2f} ({100 * (r[k] - t[k]) / abs(t[k]):+.1f} %)" for k in keys)

    clips = []
    for psi in (1.0, 0.3):
        f = d / f"psi{psi}.mp4"
        doc = synthesize(
            Gait.make(psi), params, SynthConfig(duration_s=seconds, settle_s=3.0, seed=seed), out=f, progress=False
        )
        clips.append((psi, f, doc["truth"]))
    sample = paths.DATA / "video" / "sample_swim.mp4"
    clips.append((0.6, sample, json.loads(sample.with_suffix(".json").read_text())["truth"]))
    rows, lam = ["footage with markers: | psi (rad) | mode | " + " | ".join(keys) + " |"], {}
    for mk in ("auto", "off"):
        for psi, f, t in clips:
            r = analyze_video(f, params=params, markers=mk, progress=False)
            lam[(mk, psi)] = (r["track_wavelength_cm"], t["track_wavelength_cm"])
            rows.append(f"| {psi} | {'markers' if mk == 'auto' else 'silhouette'} | " + cells(r, t) + " |")
    for mk in ("auto", "off"):
        for a, b in ((1.0, 0.6), (0.6, 0.3), (1.0, 0.3)):
            rv, rt = lam[(mk, a)][0] / lam[(mk, b)][0], lam[(mk, a)][1] / lam[(mk, b)][1]
            rows.append(f"ratio {mk} psi {a}/{b}: video {rv:.3f} truth {rt:.3f} ({100 * (rv - rt) / rt:+.1f} %)")
    rows.append("footage without markers: | psi (rad) | head | seed | " + " | ".join(keys) + " |")
    cases = [(psi, h, s) for psi in bare_lags for h in heads for s in bare_seeds]
    for psi, h, s in tqdm(cases, desc="bare clips", unit="clip"):
        f = d / f"bare_{psi}_{h}_{s}.mp4"
        doc = synthesize(
            Gait.make(psi, head=h),
            params,
            SynthConfig(duration_s=seconds, settle_s=3.0, seed=s, markers=False),
            out=f,
            progress=False,
        )
        hl = 200 * params.replace(head=h).head_semi_axes_m[0]
        r = analyze_video(f, params=params, head_length_cm=hl, progress=False)
        rows.append(f"| {psi} | {h} | {s} | " + cells(r, doc["truth"]) + " |")
        lam[("bare", psi, h, s)] = (r["track_wavelength_cm"], doc["truth"]["track_wavelength_cm"])
        f.unlink()
    for h in heads:
        for s in bare_seeds:
            for a, b in zip(sorted(bare_lags, reverse=True)[:-1], sorted(bare_lags, reverse=True)[1:]):
                va, vb = lam[("bare", a, h, s)], lam[("bare", b, h, s)]
                rv, rt = va[0] / vb[0], va[1] / vb[1]
                rows.append(
                    f"ratio bare {h} seed {s} psi {a}/{b}: video {rv:.3f} truth {rt:.3f} "
                    f"({100 * (rv - rt) / rt:+.1f} %)"
                )
    print("\n".join(rows))
    return rows


def bench_codecs(repeats: int = 3, clip=None) -> dict:
    """Throughput by codec, side by side: the sample as shipped (H.264, x264 ``fastdecode``,
    fragmented MP4: :mod:`bcfrepl.video.containers`), and its frames re-encoded with x264's defaults
    (CABAC and the deblocking filter, as a camera's H.264) and as MPEG-4 part 2 (OpenCV's
    ``mp4v``, the writer before PyAV). One core, OpenCV single-threaded; the clips are timed
    in turn in every repeat, and the medians reported."""
    import tempfile
    import time

    import av
    import cv2

    from .. import paths
    from ..params import load_params

    cv2.setNumThreads(1)
    clip = Path(clip) if clip is not None else paths.DATA / "video" / "sample_swim.mp4"
    d = Path(tempfile.mkdtemp())
    cap = cv2.VideoCapture(str(clip))
    frames = []
    while True:
        ok, fr = cap.read()
        if not ok:
            break
        frames.append(fr)
    fps = cap.get(cv2.CAP_PROP_FPS)
    cap.release()
    h, w = frames[0].shape[:2]
    clips = {"shipped (x264 fastdecode)": clip}
    for name, codec, opts in (
        ("x264 defaults (CABAC, deblocking)", "libx264", {"crf": "20", "preset": "veryfast"}),
        ("MPEG-4 part 2 (OpenCV mp4v)", "mpeg4", {}),
    ):
        f = d / f"{codec}.mp4"
        with av.open(str(f), "w") as c:
            s = c.add_stream(codec, rate=int(round(fps)), options=opts)
            s.width, s.height, s.pix_fmt = w, h, "yuv420p"
            if codec == "mpeg4":
                s.codec_context.bit_rate = 4_000_000  # about the old OpenCV-written sample's 4 Mbit/s
            for fr in frames:
                for pk in s.encode(av.VideoFrame.from_ndarray(fr, format="bgr24")):
                    c.mux(pk)
            for pk in s.encode():
                c.mux(pk)
        f.with_suffix(".json").write_bytes(clip.with_suffix(".json").read_bytes())
        clips[name] = f
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if affinity:
        os.sched_setaffinity(0, {min(affinity)})
    t_an = {k: [] for k in clips}
    t_dec = {k: [] for k in clips}
    params = load_params("default")  # a benchmark main: the set is resolved here, once
    analyze_video(clip, params=params, progress=False, max_frames=10)  # warm-up (imports, caches), not timed
    try:
        for _ in range(repeats):
            for k, f in clips.items():
                t = time.perf_counter()
                r = analyze_video(f, params=params, progress=False)
                t_an[k].append(time.perf_counter() - t)
                cap = cv2.VideoCapture(str(f))
                t = time.perf_counter()
                while cap.read()[0]:
                    pass
                t_dec[k].append(time.perf_counter() - t)
                cap.release()
    finally:
        if affinity:
            os.sched_setaffinity(0, affinity)
    dur = r["frames_read"] / r["fps"]
    out = {}
    for k in clips:
        out[k] = {
            "analyze_x_realtime_median": float(dur / np.median(t_an[k])),
            "decode_only_x_realtime_median": float(dur / np.median(t_dec[k])),
            "bytes": Path(clips[k]).stat().st_size,
        }
        print(
            f"{k}: analyze {out[k]['analyze_x_realtime_median']:.1f} x real time, decoding alone "
            f"{out[k]['decode_only_x_realtime_median']:.1f} x ({out[k]['bytes'] / 1e6:.2f} MB)"
        )
    return out


BLOCK = "video-bench"
BENCH_JSON = "bench.json"


def render_block(doc: dict) -> str:
    """The docs' block from a saved record of :func:`bench`."""
    r = doc["record"]
    lines = [
        f"(generated by `python -m bcfrepl.video.bench --write` on {doc['date']}, {doc['repeats']} interleaved "
        f"repeats, medians, one core of a machine that may run other jobs: absolute rates are lower than on an idle "
        f"machine, and a ratio is read against the new code's ratio to itself in the same run; rows in "
        f"`data/video/bench.json`)",
        "",
        f"| clip ({r['size']}, {r['fps']:g} fps) | new x real time | old ({r['reference_commit'][:7]}) x real time "
        "| new / old (quartiles) | by CPU time: new x, new / old | new / itself (quartiles) | target |",
        "|---|---|---|---|---|---|---|",
    ]

    def ratio_cell(key, k):
        v, q = r.get(f"{key} {k} median ratio"), r.get(f"{key} {k} ratio quartiles")
        return "-" if v is None else f"{v:.2f}" + ("" if q is None else f" ({q[0]:.2f} - {q[1]:.2f})")

    for k in ("robot sample", "fishgen", "fishgen grey floor"):
        new = r.get(f"new {k} x_realtime_median")
        if new is None:
            continue
        old = r.get(f"old {k} x_realtime_median")
        new_cpu, ratio_cpu = r.get(f"new {k} x_realtime_cpu_median"), r.get(f"new/old {k} cpu median ratio")
        by_cpu = "-" if new_cpu is None else f"{new_cpu:.2f}" + ("" if ratio_cpu is None else f", {ratio_cpu:.2f}")
        lines.append(
            f"| {k} | {new:.2f} | {'-' if old is None else f'{old:.2f}'} | {ratio_cell('new/old', k)} | {by_cpu} | "
            f"{ratio_cell('new/again', k)} | >= {r['target_x_realtime']:g} x, new / old >= 1 |"
        )
    load = doc.get("load_average")
    lines += [
        "",
        "New / itself: the new code timed a second time in every repeat, as a control: identical code's "
        "ratio, the noise a new / old ratio is read against (quartiles: of the per-repeat ratios).",
        "",
        f"Decoding alone: {r['decode_only_x_realtime_median']:.1f} x real time (the robot sample)."
        + ("" if load is None else f" Load average (1 min) at the end: {load:.2f} on {doc.get('cores', '?')} cores."),
    ]
    return "\n".join(lines)


def summary_line(doc: dict) -> str:
    """One line of a saved record of :func:`bench` (``docs/benchmarks.md``'s bench block)."""
    r = doc["record"]
    parts = []
    for k in ("robot sample", "fishgen", "fishgen grey floor"):
        new = r.get(f"new {k} x_realtime_median")
        if new is None:
            continue
        part = f"{k} new {new:.2f} x real time"
        if r.get(f"old {k} x_realtime_median") is not None:
            part += f", old {r[f'old {k} x_realtime_median']:.2f} x, new/old {r[f'new/old {k} median ratio']:.2f}"
            if r.get(f"new/old {k} cpu median ratio") is not None:
                part += f" (by CPU time {r[f'new/old {k} cpu median ratio']:.2f})"
            if r.get(f"new/again {k} median ratio") is not None:
                part += f", new against itself {r[f'new/again {k} median ratio']:.2f}"
        parts.append(part)
    return (
        f"{doc['date']}, `python -m bcfrepl.video.bench --write` (`data/video/bench.json`; {r['size']}, "
        f"{r['fps']:g} fps, one core, medians of {doc['repeats']} interleaved repeats, old = "
        f"{r['reference_commit'][:7]}): " + "; ".join(parts) + f"; decoding alone "
        f"{r['decode_only_x_realtime_median']:.1f} x (target >= {r['target_x_realtime']:g} x, new/old >= 1)"
        + (f"; load average {doc['load_average']:.2f}" if doc.get("load_average") is not None else "")
    )


def main(argv=None) -> int:
    import argparse
    import json
    import time

    from .. import blocks, paths

    ap = argparse.ArgumentParser(prog="python -m bcfrepl.video.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="interleaved repeats (default 5)")
    ap.add_argument("--write", action="store_true", help="save data/video/bench.json and fill the docs' block")
    a = ap.parse_args(argv)
    rec = bench(repeats=a.repeats)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None  # the machine's other work, beside the rates
    doc = {
        "date": time.strftime("%Y-%m-%d"),
        "repeats": a.repeats,
        "load_average": load,
        "cores": os.cpu_count(),
        "record": rec,
    }
    print(render_block(doc))
    if a.write:
        (paths.DATA / "video" / BENCH_JSON).write_text(json.dumps(doc, indent=1))
        page = Path(__file__).with_name("README.md")
        page.write_text(blocks.fill(page.read_text(), {BLOCK: render_block(doc)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

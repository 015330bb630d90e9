"""``bcfrepl video analyze | compare | synth``: overhead footage on the command line (Sec. 5.1 - 5.2).

analyze FILE [--scale CM_PER_PX | --calib FILE] [--body auto|continuous|stations]
        [--body-length-cm CM] [--head-length-cm CM] [--fin-length-cm CM]
        [--markers auto|off|blobs|head=COLOUR,tail=COLOUR] [--fps FPS]
        [--segment auto|chroma|luma] [--polarity auto|dark|light]
        [--roi U,V;U,V;U,V...] [--mask FILE] [--pick largest|U,V]
        [--flow-speed-cm-s V] [--overlay OUT.mp4] [--json]
        [--tail-angle-csv OUT.csv]
    track a clip and print tail-beat frequency, speed, heading, fin-track and body
    wavelengths and amplitude, each with its spread over the cycles and in body lengths,
    the body mode, geometry, segmentation and markers used, and the bouts (rest vs swimming:
    per bout start, end, frequency, amplitude, distance, speed) and bends (C-starts, turns:
    maximal tail angle, its time, duration, heading change); the JSON holds the tail angle
    per frame, --tail-angle-csv writes it as CSV. A quantity that cannot be measured is null
    with a reason. Without --scale, --calib or a sidecar every length is in pixels.
compare A B C ...
    analyse several clips and print the fin-track wavelength ratios between consecutive
    ones (lambda1/lambda2, lambda2/lambda3, ...), beside the paper's simulated (Sec. 5.1) and
    hardware (Sec. 5.2) ratios from :mod:`bcfrepl.paper`. A ``.json`` written by ``analyze --json``
    may stand in for a clip.
synth --gait LAGS --out clip.mp4
    render a clip of the simulated robot with a pool's nuisances and its ground truth
    (clip.json, also a calibration file for the clip).
scenes [--seed S] [--size 800x450] [--no-write]
    the accuracy on the independent generator's scenes without blue water (grey, white, green,
    turbid, back-lit and dark floors, drift, walls, hands, a second swimmer, station holding),
    written to data/video/scenes_accuracy.json and the docs' generated block.
real [CLIP ...] [--write] [--json]
    analyse the real clips of data/video/real/sources.json that are here (fetched by
    scripts/fetch_real_clips.py) and print ours beside the numbers their authors published.
accuracy [--clips 40] [--size 1280x720] [--no-mujoco] [--no-write]
    the accuracy table of the analysis on both generators of footage with known truth (the
    independent OpenCV generator's held-out set and our MuJoCo renders), written to
    data/video/accuracy.json and the docs' generated block.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UsageError, read_json_file


def _calibration(args):
    from .pool_homography import Calibration

    if args.scale is not None and args.calib is not None:
        raise UsageError("give --scale or --calib, not both")
    if args.scale is not None:
        return Calibration.from_scale(args.scale)
    return args.calib  # a path (loaded with the clip's first frames) or None (sidecar)


def _one_thread():
    import cv2

    cv2.setNumThreads(1)


def _default_params():
    """The parameter set whose robot the analysis's stations mode uses: the 'default' set,
    resolved here, at the entry, once per command."""
    from ..cli_args import resolve_params

    return resolve_params("default")


def _analyze(path, args, params) -> dict:
    from .analyze import AnalyzeOptions, analyze_video, public

    if str(path).lower().endswith(".json"):
        p = Path(path)
        doc = read_json_file(p, "FILE")
        if "track_wavelength_cm" not in doc:
            raise UsageError(f"{p}: not a result of 'bcfrepl video analyze --json' (no track_wavelength_cm)")
        return doc
    opts = AnalyzeOptions(
        body=args.body,
        body_length_cm=args.body_length_cm,
        head_length_cm=args.head_length_cm,
        fin_length_cm=args.fin_length_cm,
        markers=args.markers,
        overlay=getattr(args, "overlay", None),
        fps=args.fps,
        progress=None,
        segment=args.segment,
        polarity=args.polarity,
        roi=_polygon(args.roi),
        mask=args.mask,
        pick=_pick(args.pick),
        flow_speed_cm_s=args.flow_speed_cm_s,
    )
    return public(analyze_video(path, _calibration(args), params=params, options=opts))


def _polygon(text):
    """``--roi U,V;U,V;U,V`` -> [(u, v), ...] (pixels)."""
    if text is None:
        return None
    try:
        pts = [tuple(float(x) for x in p.split(",")) for p in text.replace(" ", "").split(";") if p]
        if len(pts) < 3 or any(len(p) != 2 for p in pts):
            raise ValueError
    except ValueError:
        raise UsageError(f"--roi: a polygon of at least 3 pixels U,V;U,V;U,V, got {text!r}") from None
    return pts


def _pick(text):
    if text is None or text == "largest":
        return "largest"
    try:
        u, v = (float(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"--pick: 'largest' or a pixel U,V, got {text!r}") from None
    return (u, v)


def write_tail_angle_csv(path, out: dict) -> None:
    """The tail angle per frame as CSV (frame, time_s, tail_angle_deg), to lay beside
    ZebraZoom's or stytra's; a one-line error when the file cannot be written."""
    import csv

    frames = out.get("tail_angle_frame") or [None] * len(out["tail_angle_deg"])
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "time_s", "tail_angle_deg"])
            for i, t, a in zip(frames, out["tail_angle_time_s"], out["tail_angle_deg"]):
                w.writerow(["" if i is None else i, f"{t:.6f}", f"{a:.3f}"])
    except OSError as e:
        raise UsageError(f"--tail-angle-csv: cannot write {path}: {e.strerror}") from None


def _print_bouts(out: dict, u: str) -> None:
    s = out.get("bout_summary") or {}
    print(
        f"{'bouts':22s} {s.get('bouts', 0)} swimming, {s.get('bends', 0)} bends; in bouts "
        f"{100 * (s.get('active_share') or 0):.0f} % of the clip"
        + ("" if out.get("swims_throughout") else " (not throughout: the whole-clip numbers are null)")
    )
    for b in out.get("bouts") or []:
        print(
            f"  bout {b['start_s']:.4f} - {b['end_s']:.4f} s: {b['tail_beat_hz']:.1f} Hz, "
            f"{b['beats']:g} beats, tail angle +- {b['tail_angle_amplitude_deg']:.1f} deg, "
            f"amplitude {b[f'amplitude_{u}']:.3g} {u}, distance {b[f'distance_{u}']:.3g} {u}, "
            f"speed {b[f'speed_{u}_s']:.3g} {u}/s"
        )
    for b in out.get("bends") or []:
        print(
            f"  bend {b['start_s']:.4f} - {b['end_s']:.4f} s: max tail angle {b['max_tail_angle_deg']:.1f} deg "
            f"at {b['time_of_max_s']:.4f} s, heading change {b['heading_change_deg']:.1f} deg"
        )


def cmd_analyze(args) -> int:
    _one_thread()
    out = _analyze(args.file, args, _default_params())
    if getattr(args, "tail_angle_csv", None):
        write_tail_angle_csv(args.tail_angle_csv, out)
    if args.json:
        print(json.dumps(out, allow_nan=False, default=str))
        return 0
    u = out.get("length_unit", "cm")
    rows = [
        ("tail-beat frequency", "tail_beat_hz", "Hz", None),
        ("speed", f"speed_{u}_s", f"{u}/s", "speed_L_s"),
        ("heading", "heading_deg", "deg", None),
        ("fin-track wavelength", f"track_wavelength_{u}", u, "track_wavelength_L"),
        ("body wavelength", f"body_wavelength_{u}", u, "body_wavelength_L"),
        ("tail-beat amplitude", f"amplitude_{u}", u, "amplitude_L"),
    ]
    why = out.get("null_reasons") or {}
    for label, k, unit, kl in rows:
        v, sd = out.get(k), out.get(k + "_std") if k != "heading_deg" else None
        vs = "n/a" if v is None else f"{v:.3f}"
        sds = "" if sd is None else f" +- {sd:.3f}"
        in_L = "" if kl is None or out.get(kl) is None else f"  ({out[kl]:.3f} L{'/s' if kl.endswith('_s') else ''})"
        print(f"{label:22s} {vs}{sds} {unit}{in_L}" + (f"   ({why[k]})" if k in why else ""))
    print(
        f"{'body':22s} {out['body_mode']} ({out['body_mode_reason']}); length {out[f'body_length_{u}']:.1f} {u} "
        f"({out['body_length_source']}), head {out[f'head_length_{u}']:.1f} {u} ({out['head_length_source']})"
    )
    seg = out.get("segmentation") or {}
    if seg:
        pol = f", polarity {seg['polarity']}" if seg.get("polarity") else ""
        print(f"{'segmentation':22s} {seg['method']}{pol} ({seg['method_reason']}); {seg['pick']}")
    print(
        f"{'frames tracked':22s} {out['frames_tracked']} of {out['frames_read']}"
        + (f" (lost: {', '.join(f'{a}-{b}' for a, b in out['lost_frames'])})" if out.get("lost_frames") else "")
        + f"; times: {out['time_source']}"
    )
    print(
        f"{'markers':22s} {out['markers']}: head seen in {out['head_marker_frames']}, fin tip in "
        f"{out['fin_marker_frames']} of {out['frames_read']} frames; cycle confidence {out['cycle_confidence']:.2f}"
    )
    print(
        f"{'frames used':22s} {out['frames_used']} of {out['frames_read']} ({out['cycles']} cycles"
        f"{', on the mount' if out['on_mount'] else ''}; tail point: {out['tail_point']})"
    )
    _print_bouts(out, u)
    print(f"{'calibration':22s} {out['calibration']}")
    return 0


def cmd_compare(args) -> int:
    from .analyze import PAPER_RATIOS

    _one_thread()
    if len(args.files) < 2:
        raise UsageError("compare needs at least two recordings")
    params = _default_params()
    results = [_analyze(f, args, params) for f in args.files]
    lam = [r.get("track_wavelength_cm") for r in results]
    for f, la in zip(args.files, lam):
        if la is None:
            raise UsageError(f"{f}: no fin-track wavelength (on the mount, or fewer than two tail beats)")
    ratios = [lam[i] / lam[i + 1] for i in range(len(lam) - 1)]
    if args.json:
        print(
            json.dumps(
                {
                    "files": args.files,
                    "track_wavelength_cm": lam,
                    "track_wavelength_cm_std": [r.get("track_wavelength_cm_std") for r in results],
                    "ratios": ratios,
                    "paper_ratios_sim": PAPER_RATIOS["sim"],
                    "paper_ratios_hardware": PAPER_RATIOS["hardware"],
                }
            )
        )
        return 0
    for i, (f, r) in enumerate(zip(args.files, results)):
        sd = r.get("track_wavelength_cm_std")
        print(f"lambda{i + 1} = {lam[i]:7.2f} cm" + (f" +- {sd:.2f}" if sd is not None else "") + f"   {f}")
    for i, q in enumerate(ratios):
        paper = ""
        if i < 2:
            paper = f"   (paper: {PAPER_RATIOS['sim'][i]} sim, {PAPER_RATIOS['hardware'][i]} hardware)"
        print(f"lambda{i + 1}/lambda{i + 2} = {q:.3f}{paper}")
    return 0


def cmd_synth(args) -> int:
    from ..cli_args import floats as _floats
    from ..cli_args import resolve_params as _params
    from ..gaits import Gait
    from .synth import SynthConfig, synthesize

    params = _params(args.params, args.fluid, args.set)  # UsageError naming --params, --fluid or --set
    psi = _floats(args.gait, "gait")
    n = params.n_joints
    if len(psi) not in (1, n - 1):
        raise UsageError(f"--gait: give one lag or {n - 1} comma-separated lags (rad), got {len(psi)}")
    freq = _floats(args.freq, "freq")
    amp = _floats(args.amp, "amp")
    offsets = _floats(args.offsets, "offsets")
    try:
        gait = Gait.make(psi, freq[0], amp, offsets, None, n_joints=n)
        gait.validate(params)
    except ValueError as e:
        raise UsageError(f"--{str(e).split(':')[0]}: {str(e).split(':', 1)[-1].strip()}") from None
    w, h = _size(args.size)
    cfg = SynthConfig(
        width_px=w,
        height_px=h,
        fps=args.fps,
        duration_s=args.duration,
        settle_s=args.settle,
        mount=args.mount,
        markers=not args.no_markers,
        seed=args.seed,
        **(
            {}
            if not args.clean
            else dict(
                ripple_px=0,
                caustics=0,
                glints=0,
                blur_subframes=1,
                uneven_light=0,
                noise_sigma=0,
                tilt_deg=0,
                yaw_deg=0,
            )
        ),
    )
    doc = synthesize(gait, params, cfg, out=args.out, progress=True)
    t = doc["truth"]
    print(f"wrote {args.out} and {Path(args.out).with_suffix('.json')} ({doc['n_frames']} frames)")
    for k in ("tail_beat_hz", "speed_cm_s", "track_wavelength_cm", "body_wavelength_cm", "amplitude_cm"):
        v = t[k]
        print(f"  truth {k:22s} {v:.3f}" if isinstance(v, float) and math.isfinite(v) else f"  truth {k:22s} n/a")
    return 0


def _size(text: str) -> tuple[int, int]:
    """``--size WIDTHxHEIGHT`` -> (width, height) in pixels."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 16 or h < 16:
            raise ValueError
    except ValueError:
        raise UsageError(f"--size: expected WIDTHxHEIGHT (each at least 16 px), e.g. 1280x720, got {text!r}") from None
    return w, h


def cmd_accuracy(args) -> int:
    from .accuracy import failures, run

    _one_thread()
    w, h = _size(args.size)
    if args.clips < 2:
        raise UsageError(f"--clips: at least 2, got {args.clips}")
    cmd = (
        "bcfrepl video accuracy"
        + (f" --clips {args.clips}" if args.clips != 40 else "")
        + (f" --size {args.size}" if args.size != "1280x720" else "")
        + (" --no-mujoco" if args.no_mujoco else "")
    )
    doc = run(
        n_fishgen=args.clips,
        seed=args.seed,
        size=(w, h),
        mujoco=not args.no_mujoco,
        write=not args.no_write,
        command=cmd,
        params=_default_params(),
    )
    from .accuracy import summary_markdown

    print(summary_markdown(doc["results"]))
    for gen, res in doc["results"].items():
        bad = failures(res["rows"], res["ratios"])
        print(f"\n{gen}: {len(bad)} target(s) missed" + ("".join(f"\n  {b}" for b in bad)))
    return 0


def cmd_scenes(args) -> int:
    from .accuracy import failures, run_scenes, scenes_markdown

    _one_thread()
    doc = run_scenes(args.seed, _size(args.size), write=not args.no_write, params=_default_params())
    print(scenes_markdown(doc))
    bad = failures(doc["results"]["scenes"]["rows"], [])
    print(f"\n{len(bad)} target(s) missed")
    return 0


def cmd_real(args) -> int:
    from . import real

    _one_thread()
    doc = real.run(args.clips or None, write=args.write, params=_default_params())
    if args.json:
        print(json.dumps(doc, allow_nan=False))
        return 0
    if doc["results"]:
        print(real.markdown(doc["results"]))
    for m in doc["missing"]:
        print(f"{m}: not here (scripts/fetch_real_clips.py fetches it)")
    if not doc["results"]:
        raise UsageError("no real clip is here: fetch them with scripts/fetch_real_clips.py")
    return 0


def register(sub) -> None:
    v = sub.add_parser(
        "video",
        help="overhead footage: analyze, compare, synth, accuracy (Sec. 5.1 - 5.2)",
        description=__doc__.splitlines()[0],
    )
    vs = v.add_subparsers(dest="video_cmd", required=True)

    def common(p):
        p.add_argument("--scale", type=float, default=None, help="known scale, cm per pixel (camera straight down)")
        p.add_argument(
            "--calib", default=None, help="calibration JSON: cm_per_px | image_px+pool_cm | checkerboard | aruco"
        )
        p.add_argument(
            "--markers",
            default="auto",
            help="auto (red head, green fin tip, when seen) | off | blobs (bright or dark blobs of any "
            "hue) | head=COLOUR,tail=COLOUR (red, orange, yellow, green, cyan, blue, magenta, white, "
            "black, none, or hsv:H0-H1/S0-S1/V0-V1)",
        )
        p.add_argument(
            "--body",
            default="auto",
            help="continuous: the silhouette's centre line, nothing assumed of the body; stations: our "
            "robot's nose, joints and fin tip; auto (default): stations when the outline has the "
            "robot's stepped head",
        )
        p.add_argument(
            "--body-length-cm",
            type=float,
            default=None,
            help="nose to fin tip (default: measured from the silhouette, or the robot's in stations mode)",
        )
        p.add_argument(
            "--head-length-cm",
            type=float,
            default=None,
            help="head length (default: stations, the robot's; continuous, 0.2 of the body length)",
        )
        p.add_argument(
            "--fin-length-cm",
            type=float,
            default=None,
            help="stations mode without a fin marker: the fin beyond the silhouette (default: the robot's 7 cm)",
        )
        p.add_argument(
            "--fps",
            type=float,
            default=None,
            help="the capture's frame rate (any, to 10,000 fps), overriding the container's rate and "
            "presentation times (a high-speed file stored at a playback rate)",
        )
        p.add_argument(
            "--segment",
            default="auto",
            help="auto (from the clip) | chroma (a coloured swimmer or coloured water) | luma (grey, white, "
            "back-lit, dark or monochrome footage)",
        )
        p.add_argument("--polarity", default="auto", help="luma: auto | dark (swimmer darker) | light")
        p.add_argument("--roi", default=None, help="search the swimmer inside this polygon only: U,V;U,V;U,V (px)")
        p.add_argument("--mask", default=None, help="search the swimmer where this image is non-zero only")
        p.add_argument(
            "--pick",
            default="largest",
            help="with several objects in view: largest (default) | U,V (the one nearest this pixel)",
        )
        p.add_argument(
            "--flow-speed-cm-s",
            type=float,
            default=None,
            help="a flow tank's flow speed: speed through the water and the fin track in the water's frame",
        )
        p.add_argument("--json", action="store_true", help="print one JSON object")

    a = vs.add_parser(
        "analyze",
        help="track one clip: frequency, speed, heading, wavelengths, amplitude, tail angle, bouts, bends",
        description="Track one clip. Besides the whole-clip numbers, the result holds the tail angle per "
        "frame (the tail's last tenth against the head's axis, deg), the bouts (rest told from swimming; "
        "per bout start, end, tail-beat frequency, amplitude, distance, speed) and the bends (a C-start or a "
        "turn: maximal tail angle, its time, duration, heading change). Where the swimmer does not swim "
        "throughout, the whole-clip tail-beat numbers are null with the reason. Any frame rate to 10,000 fps "
        "(--fps for a high-speed file stored at a playback rate).",
    )
    a.add_argument("file")
    common(a)
    a.add_argument("--overlay", default=None, help="write a video with the detected midline, head and fin track")
    a.add_argument(
        "--tail-angle-csv",
        default=None,
        metavar="OUT.csv",
        help="write the tail angle per frame (frame, time_s, tail_angle_deg: the tail's last tenth against "
        "the head's axis, counterclockwise positive) to lay beside ZebraZoom's or stytra's",
    )
    a.set_defaults(func=cmd_analyze)

    c = vs.add_parser("compare", help="fin-track wavelength ratios between recordings (Sec. 5.2)")
    c.add_argument("files", nargs="+")
    common(c)
    c.set_defaults(func=cmd_compare)

    s = vs.add_parser("synth", help="render synthetic overhead footage of a gait, with its ground truth")
    s.add_argument("--gait", required=True, help="neighbour lag(s) psi in rad: one for all, or a comma list")
    s.add_argument("--freq", default="1.0", help="tail-beat frequency in Hz (default 1.0)")
    s.add_argument("--amp", default="0.3", help="CPG amplitude U in rad (default 0.3)")
    s.add_argument("--offsets", default="0", help="CPG offsets D in rad (default 0)")
    from ..cli_args import add_params_args

    add_params_args(s)
    s.add_argument("--out", required=True, help="clip.mp4 | clip.avi | clip.mov (truth: clip.json)")
    s.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT in pixels (default 1280x720)")
    s.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    s.add_argument("--duration", type=float, default=4.0, help="clip length in s (default 4)")
    s.add_argument("--settle", type=float, default=4.0, help="swimming before the clip starts, s (default 4)")
    s.add_argument("--mount", default="swim", help="swim | thrust (head on the mount, Fig. 6a)")
    s.add_argument("--no-markers", action="store_true", help="no coloured head / fin-tip markers")
    s.add_argument("--clean", action="store_true", help="no nuisances (straight-down camera, no ripples, noise...)")
    s.add_argument("--seed", type=int, default=0, help="seed of the nuisances (default 0)")
    s.set_defaults(func=cmd_synth)

    q = vs.add_parser("accuracy", help="accuracy on both generators of footage with known truth (docs table)")
    q.add_argument("--clips", type=int, default=40, help="clips of the independent generator (default 40)")
    q.add_argument("--seed", type=int, default=None, help="its clip set's seed (default: the held-out TEST_SEED)")
    q.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT (default 1280x720)")
    q.add_argument("--no-mujoco", action="store_true", help="the independent generator only")
    q.add_argument("--no-write", action="store_true", help="print only; leave data/video/accuracy.json and the docs")
    q.set_defaults(func=cmd_accuracy)

    sc = vs.add_parser("scenes", help="accuracy on the generator's scenes without blue water (docs table)")
    sc.add_argument("--seed", type=int, default=None, help="the scene set's seed (default: the held-out one)")
    sc.add_argument("--size", default="800x450", help="WIDTHxHEIGHT (default 800x450)")
    sc.add_argument("--no-write", action="store_true", help="print only; leave data/video and the docs")
    sc.set_defaults(func=cmd_scenes)

    r = vs.add_parser("real", help="real footage (data/video/real/sources.json): ours beside the published numbers")
    r.add_argument("clips", nargs="*", help="clip file names (default: every clip that is here)")
    r.add_argument("--write", action="store_true", help="save data/video/real/measured.json and the docs' block")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.set_defaults(func=cmd_real)

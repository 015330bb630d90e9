"""``bcfrepl rig run | gaits | analyze | fit | fit-study | keys | calibrate | estop | emulate``: the paper's hardware
experiments (Sec. 5.2, 6) on a backend, and the physical rig's set-up (Sec. 4.1 - 4.2, hardware/).

The hardware commands import the sibling ``hardware`` package inside their handlers only.
"""

from __future__ import annotations

import math
import sys

from ..cli_args import add_params_args, emit, resolve_params
from ..errors import UsageError


def cmd_run(args) -> int:
    if args.backend == "hardware":
        _hardware()  # registers the rig's hardware backend (hardware.laptop)
    from .devices import DeviceFault, HardwareNotImplemented
    from .trials import TrialSpec, default_out, run_trial

    spec = TrialSpec(
        kind=args.kind,
        gait=args.gait or "",
        freq_hz=args.freq,
        seconds=args.seconds,
        control_hz=args.control_hz,
        seed=args.seed,
        params=resolve_params(args.params, args.fluid, args.set),
        switch_to=args.switch_to or "",
        switch_at_s=args.switch_at if args.switch_at is not None else math.inf,
        realtime=args.realtime,
        hardware_config=args.config or "",
        control=args.control,
    )
    if args.config and args.backend != "hardware":
        raise UsageError("--config: only for --backend hardware")
    if args.switch_to and args.switch_at is None:
        raise UsageError("--switch-to needs --switch-at SECONDS")
    out = args.out or str(default_out(spec))
    try:
        res = run_trial(spec, out, backend=args.backend, progress=not args.quiet)
    except HardwareNotImplemented as e:
        raise UsageError(f"--backend {args.backend}: unavailable: {e}") from None
    except DeviceFault as e:  # the rig could not be brought up (daemon down, key refused, mocap silent ...)
        print(f"bcfrepl rig: {e}", file=sys.stderr)
        return 1
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(
        f"{res.path}: {res.stop_reason}, {res.duration_s:.2f} s of trial in {res.wall_s:.2f} s, "
        f"{sum(res.counts.values())} messages",
        file=sys.stderr,
    )
    if res.stop_reason == "interrupted":
        return 130
    return 0 if res.ok else 1


def _fit_search_args(f) -> None:
    from .fit import AGREE_FRACTION, FitConfig

    d = FitConfig()
    f.add_argument(
        "--screen", type=int, default=d.screen, help=f"Sobol points scored over the bounds first (default {d.screen})"
    )
    f.add_argument(
        "--starts", type=int, default=d.starts, help=f"local searches from the screen's best (default {d.starts})"
    )
    f.add_argument(
        "--max-iter",
        type=int,
        default=d.max_iter,
        help=f"Levenberg-Marquardt trial steps per local search (default {d.max_iter})",
    )
    f.add_argument(
        "--max-starts",
        type=int,
        default=d.max_starts,
        help="local searches at most: after --starts, more from the next-best screen points until two end "
        f"within {AGREE_FRACTION:g} of the best end (default {d.max_starts})",
    )
    f.add_argument(
        "--hops",
        type=int,
        default=d.hops,
        help="then up to this many rounds from the best end along the sloppiest directions, local searches from "
        f"the best moved points (default {d.hops}; 0: none)",
    )


def cmd_fit_study(args) -> int:
    from pathlib import Path

    from . import fit as F
    from . import fit_study as S

    if args.sets < 1 or args.starts < 1 or args.max_iter < 1 or args.screen < 0 or args.first < 0 or args.hops < 0:
        raise UsageError("--sets, --starts, --max-iter: must be >= 1; --screen, --first, --hops: >= 0")
    root = Path(args.dir) if args.dir else S.SETS_DIR
    out = Path(args.out) if args.out else S.STUDY_JSON
    if (args.confirmation or args.validation or args.larger_budget or args.hop_runs or args.neighbourhood) and not (
        args.merge
    ):
        raise UsageError(
            "--confirmation, --validation, --larger-budget, --hop-runs, --neighbourhood: with --merge only"
        )
    if args.merge:
        given = args.merge + (args.confirmation or []) + (args.validation or []) + (args.larger_budget or [])
        given += args.hop_runs or []
        missing = [m for m in given if not Path(m).is_file()]
        if missing:
            raise UsageError(f"--merge: {missing[0]} does not exist")
        no_dir = [m for m in args.neighbourhood or [] if not Path(m).is_dir()]
        if no_dir:
            raise UsageError(f"--neighbourhood: {no_dir[0]} is not a directory")
        try:
            doc = S.merge(
                args.merge,
                out,
                root if args.dir else None,
                confirmation=args.confirmation,
                validation=args.validation,
                larger_budget_runs=args.larger_budget,
                neighbourhood_dirs=args.neighbourhood,
                hop_runs=args.hop_runs,
            )
        except ValueError as e:
            raise UsageError(str(e)) from None
        print(S.format_summary(doc))
        print(f"wrote {out}")
        return 0
    if args.record:
        if args.seed is None:
            raise UsageError("--record: needs --seed (the hidden sets are drawn from it)")
        hidden = S.draw_hidden(args.sets, args.seed)
        S.write_record_info(root, args.seed, args.sets)
        import time

        t0 = time.time()
        for k, h in enumerate(hidden):
            logs = S.record_set(h, root / f"set{k:02d}", seed=k)
            per = (time.time() - t0) / (k + 1)
            print(
                f"set {k + 1} of {len(hidden)}: {len(logs)} logs recorded ({per:.0f} s a set, "
                f"~{per * (len(hidden) - k - 1) / 60:.0f} min of recording left)",
                flush=True,
            )
    cfg = F.FitConfig(
        screen=args.screen,
        starts=args.starts,
        max_iter=args.max_iter,
        max_starts=max(args.starts, args.max_starts),
        hops=args.hops,
    )
    try:
        doc = S.study(root, args.sets, cfg, out=out, first=args.first)
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(S.format_summary(doc))
    print(f"wrote {out}")
    return 0


def cmd_fit(args) -> int:
    from pathlib import Path

    from . import fit as F

    for f in args.logs:  # bad input ends here, before any simulation
        if not Path(f).is_file():
            raise UsageError(f"LOGS: {f} does not exist")
    from bcfrepl.selection.design import FAMILIES

    if args.family not in FAMILIES:
        raise UsageError(f"--family: one of {', '.join(FAMILIES)}, got {args.family!r}")
    only = tuple(x for x in args.only.split(",") if x) if args.only else ()
    keys = [f.key for f in FAMILIES[args.family].free]
    bad = [k for k in only if k not in keys]
    if bad:
        raise UsageError(f"--only: {bad[0]!r} is not a free parameter of {args.family} ({', '.join(keys)})")
    if args.starts < 1 or args.max_iter < 1 or args.screen < 0 or args.hops < 0:
        raise UsageError("--starts and --max-iter: must be >= 1; --screen, --hops: >= 0")
    try:
        if args.out:
            F.preset_path(args.out)
        F.check_rule(args.held_out)
        trials = [F.load_trial(f) for f in args.logs]
        F.split(trials, args.held_out)
    except ValueError as e:
        raise UsageError(str(e)) from None
    cfg = F.FitConfig(
        family=args.family,
        held_out=args.held_out,
        screen=args.screen,
        starts=args.starts,
        max_iter=args.max_iter,
        max_starts=max(args.starts, args.max_starts),
        hops=args.hops,
        seed=args.seed,
        only=only,
    )
    try:
        rep = F.fit(trials, cfg)
    except ValueError as e:
        raise UsageError(str(e)) from None
    out = None
    if args.out:
        out = F.write_preset(rep, args.out)
    doc = F._jsonable({k: v for k, v in rep.items() if k != "params"})
    if out is not None:
        doc["preset"] = str(out)
    if args.report:
        import json

        Path(args.report).write_text(json.dumps(doc, indent=1) + "\n")
    if args.json:
        import json

        print(json.dumps(doc))
        return 0
    print(F.format_report(rep))
    if out is not None:
        name = out.stem if out.parent == F.FITTED_DIR else str(out)
        print(f"preset written: {out} (use --params {name})")
    return 0


def _hardware():
    """The sibling package hardware/, imported statically (importing its laptop side registers the
    rig's hardware backend with bcfrepl.rig.registry); the set-up commands use modules of both sides."""
    import types

    from .. import paths

    if str(paths.ROOT) not in sys.path:
        sys.path.insert(0, str(paths.ROOT))
    try:
        import hardware.laptop  # noqa: F401  (registers the backend)
        from hardware.laptop import emulators
        from hardware.robot import keys, rig_calibration
    except ImportError as e:
        raise UsageError(f"the hardware package does not import ({e})") from None
    return types.SimpleNamespace(emulators=emulators, keys=keys, rig_calibration=rig_calibration)


def cmd_keys(args) -> int:
    out = _hardware().keys.generate_keys(args.dir, force=args.force, client_name=args.name)
    print(
        f"daemon: server_secret_key = {out['server_secret']}, authorized_keys = {out['authorized']}\n"
        f"laptop: server_public_key = {out['server_public']}, client_secret_key = {out['client_secret']}"
    )
    return 0


def cmd_calibrate_servos(args) -> int:
    cal = _hardware().rig_calibration
    try:
        path = cal.calibrate_servos(args.config, args.out, args.limit)
    except (ValueError, RuntimeError) as e:
        raise UsageError(f"calibrate servos: {e}") from None
    print(f"wrote {path}")
    return 0


def cmd_calibrate_load_cell(args) -> int:
    from ..cli_args import floats as _floats

    cal = _hardware().rig_calibration
    w = _floats(args.weights, "weights")
    try:
        path = cal.calibrate_load_cell(args.config, args.out, w, args.seconds)
    except (ValueError, RuntimeError) as e:
        raise UsageError(f"calibrate load-cell: {e}") from None
    print(f"wrote {path}")
    return 0


def cmd_estop(args) -> int:
    cal = _hardware().rig_calibration
    try:
        r = cal.send_estop(args.config, release=args.release)
    except (ValueError, RuntimeError) as e:
        raise UsageError(f"estop: {e}") from None
    print(("released" if args.release else "e-stop sent") + f": {'ok' if r.get('ok') else r.get('error')}")
    return 0 if r.get("ok") else 1


def cmd_emulate(args) -> int:
    import time

    emu = _hardware().emulators
    site = emu.EmulatedSite(args.dir, mount=args.mount)
    cfg = site.start()
    print(f"emulated rig running; use: bcfrepl rig run {args.mount} --backend hardware --config {cfg}", flush=True)
    try:
        t_end = time.monotonic() + args.seconds
        while time.monotonic() < t_end:
            time.sleep(min(0.5, max(0.0, t_end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        site.stop()
    return 0


def cmd_gaits(args) -> int:
    from .named_gaits import NAMES, load_gait, regenerate

    if args.regenerate:
        regenerate(resolve_params(args.params), progress=not args.quiet)
    for n in NAMES:
        try:
            ng = load_gait(n)
        except ValueError as e:
            raise UsageError(str(e)) from None
        pv = ng.provenance
        print(
            f"{n:16s} psi {ng.gait.psi_rad[0]:+.3f} rad  head {ng.gait.head:5s}  target {pv.get('target_force_N')} N, "
            f"reached {pv.get('reached_force_N', float('nan')):+.3f} N  ({pv.get('params')} {pv.get('params_digest')}, "
            f"{pv.get('date')})" + ("" if pv.get("within_5_percent", True) else "  [target out of reach]")
        )
    return 0


def cmd_analyze(args) -> int:
    from .analyze import summarize

    named = None if args.params is None else resolve_params(args.params)
    try:
        s = summarize(args.file, params=named)
    except ValueError as e:
        raise UsageError(str(e)) from None
    emit(s, args.json, width=26)
    return 0


def register(sub) -> None:
    p = sub.add_parser("rig", help="run the paper's hardware trials (thrust, swim, turn, backward) on a backend")
    s = p.add_subparsers(dest="rig_cmd", required=True)
    r = s.add_parser("run", help="run one trial and write its MCAP log")
    r.add_argument("kind", choices=("thrust", "swim", "turn", "backward"))
    r.add_argument("--backend", default="sim", help="sim (the MuJoCo twin) | hardware (the physical rig, see --config)")
    r.add_argument(
        "--gait",
        default=None,
        help="anguilliform | sub-carangiform | carangiform | backward | FILE.json "
        "(default: sub-carangiform; backward for 'backward')",
    )
    r.add_argument("--freq", type=float, default=1.0, help="tail-beat frequency in Hz (default 1.0)")
    r.add_argument("--seconds", type=float, default=10.0, help="trial duration in s (default 10)")
    r.add_argument("--control-hz", type=float, default=100.0, help="control rate in Hz (default 100)")
    r.add_argument("--seed", type=int, default=0, help="seed of the twin's sensor noise (default 0)")
    add_params_args(r)
    r.add_argument("--switch-to", default=None, help="switch to this gait mid-trial ...")
    r.add_argument("--switch-at", type=float, default=None, help="... at this many seconds after the start")
    r.add_argument("--realtime", action="store_true", help="pace the twin at wall-clock speed")
    r.add_argument(
        "--control",
        default="auto",
        help="where the CPG runs: auto (on the robot where its daemon runs it: the hardware backend; "
        "else on the laptop) | robot | laptop (joint targets streamed every tick, the low-level mode)",
    )
    r.add_argument("--out", default=None, help="output .mcap (default KIND_GAIT_FREQhz_seedN.mcap)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--config",
        default=None,
        help="hardware backend: the laptop's rig TOML (default hardware/laptop/EMULATED.toml: every device emulated)",
    )
    r.set_defaults(func=cmd_run)
    f = s.add_parser("fit", help="fit the twin's declared free parameters to trial logs (thrust, swim)")
    f.add_argument(
        "logs", nargs="+", metavar="LOGS", help="trial logs (MCAP) of bcfrepl rig run, from the twin or a rig"
    )
    f.add_argument("--family", default="ebt", help="the model family whose free parameters are fitted (default ebt)")
    f.add_argument("--out", default=None, help="write the fitted set: a preset NAME (--params NAME) or a FILE.json")
    f.add_argument("--held-out", default="auto", help="auto | none | every:K (default auto: free-swim logs held out)")
    f.add_argument("--only", default="", help="fit only these free parameters (comma-separated keys)")
    _fit_search_args(f)
    f.add_argument("--seed", type=int, default=0, help="seed of the screen and the bootstrap (default 0)")
    f.add_argument("--report", default=None, help="also write the fit's report as JSON here")
    f.add_argument("--json", action="store_true")
    f.set_defaults(func=cmd_fit)
    fs = s.add_parser(
        "fit-study",
        help="the fit's validation: hidden robots drawn from the bounds, recorded on the emulated rig, fitted blind",
    )
    fs.add_argument("--record", action="store_true", help="record the sets first (real time on the emulated rig)")
    fs.add_argument("--sets", type=int, default=10, help="how many hidden sets (default 10)")
    fs.add_argument("--seed", type=int, default=None, help="the hidden sets' seed (with --record; required there)")
    fs.add_argument(
        "--confirmation",
        nargs="+",
        metavar="STUDY",
        default=None,
        help="with --merge: the JSONs of runs over hidden sets of a fresh seed (held out from every choice), "
        "kept beside the study as its confirmation; with it the intervals are calibrated",
    )
    fs.add_argument(
        "--validation",
        nargs="+",
        metavar="STUDY",
        default=None,
        help="with --merge and --confirmation: the JSONs of runs over hidden sets of a third seed, fitted after "
        "the calibration was fixed: the intervals bcfrepl rig fit reports are scored on them",
    )
    fs.add_argument(
        "--larger-budget",
        nargs="+",
        metavar="RUN",
        default=None,
        help="with --merge: the JSONs of runs refitting sets the fit missed with a larger --max-starts (one set "
        "each: --first K --sets 1; runs of several budgets: a group each); the block reports how often each "
        "budget reaches the truth's objective",
    )
    fs.add_argument(
        "--hop-runs",
        nargs="+",
        metavar="RUN",
        default=None,
        help="with --merge: the JSONs of runs refitting sets the fit missed with --hops H (one set each: --first K "
        "--sets 1); the block reports how often the hops reach the truth's objective",
    )
    fs.add_argument(
        "--neighbourhood",
        nargs="+",
        metavar="DIR",
        default=None,
        help="with --merge: recording directories (of the merged seeds) whose every set is replayed at the truth and "
        "at small random moves from it: how narrow the truth's minimum is (the block reports it)",
    )
    fs.add_argument(
        "--first",
        type=int,
        default=0,
        help="fit the recorded sets from this one (0-based; with --sets, how many): runs side by side over "
        "disjoint sets, joined by --merge",
    )
    fs.add_argument("--dir", default=None, help="where the sets are (default build/fit_study)")
    fs.add_argument(
        "--merge",
        nargs="+",
        default=None,
        metavar="STUDY",
        help="combine the JSONs of runs over disjoint sets of one recording into --out (no fitting; with --dir, "
        "the periodicity measured afresh on its sets)",
    )
    fs.add_argument(
        "--out",
        default=None,
        help="the study's JSON (default data/rig/fit_study.json, which make readme turns into the docs' block)",
    )
    _fit_search_args(fs)
    fs.set_defaults(func=cmd_fit_study)
    k = s.add_parser("keys", help="generate the CURVE key pairs of the laptop <-> robot link")
    k.add_argument("--dir", default="keys", help="output directory (default ./keys)")
    k.add_argument("--name", default="client", help="the client's key name (default client)")
    k.add_argument("--force", action="store_true", help="replace existing keys")
    k.set_defaults(func=cmd_keys)
    c = s.add_parser(
        "calibrate", help="guided calibration: servo zero offsets and directions, load cell from known weights"
    )
    cs = c.add_subparsers(dest="what", required=True)
    c1 = cs.add_parser(
        "servos", help="per joint: straight pose, direction, limits -> a calibration TOML (run on the Pi)"
    )
    c1.add_argument("--config", required=True, help="the daemon's TOML (its [servos] table; stop the daemon first)")
    c1.add_argument("--out", required=True, help="calibration TOML to write")
    c1.add_argument("--limit", type=float, default=0.6, help="joint limit in rad, both sides (default 0.6)")
    c1.set_defaults(func=cmd_calibrate_servos)
    c2 = cs.add_parser("load-cell", help="zero and N per unit per axis from known weights -> a calibration TOML")
    c2.add_argument("--config", required=True, help="the laptop's rig TOML (its [load_cell] table)")
    c2.add_argument("--out", required=True, help="calibration TOML to write")
    c2.add_argument("--weights", required=True, help="known masses in kg, comma separated (e.g. 0,0.1,0.2,0.5)")
    c2.add_argument("--seconds", type=float, default=2.0, help="averaging per weight in s (default 2)")
    c2.set_defaults(func=cmd_calibrate_load_cell)
    e = s.add_parser("estop", help="send the emergency stop to the robot daemon (latched until --release)")
    e.add_argument("--config", required=True, help="the laptop's rig TOML ([link])")
    e.add_argument("--release", action="store_true", help="clear a latched e-stop or fault instead")
    e.set_defaults(func=cmd_estop)
    m = s.add_parser("emulate", help="start every emulated device and the daemon; prints the rig TOML to use")
    m.add_argument("--dir", required=True, help="working directory (keys, configs)")
    m.add_argument("--mount", default="thrust", choices=("thrust", "swim"))
    m.add_argument("--seconds", type=float, default=math.inf, help="stop after this long (default: Ctrl-C)")
    m.set_defaults(func=cmd_emulate)
    g = s.add_parser("gaits", help="the named gaits' set points and provenance (data/gaits/)")
    g.add_argument("--regenerate", action="store_true", help="redo the gait-map search and rewrite data/gaits/")
    g.add_argument("--params", default="default")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(func=cmd_gaits)
    a = s.add_parser("analyze", help="the paper's numbers from one trial log")
    a.add_argument("file")
    a.add_argument(
        "--params",
        default=None,
        help="the parameter set of the trial's twin (default: the one the log records; another is refused)",
    )
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_analyze)

"""``bcfrepl rig run | gaits | analyze``: the paper's hardware experiments (Sec. 5.2, 6) on a backend."""
from __future__ import annotations

import math
import sys

from ..cli import add_params_args, emit, params_spec
from ..errors import UsageError


def cmd_run(args) -> int:
    from .devices import HardwareNotImplemented
    from .trials import TrialSpec, default_out, run_trial
    spec = TrialSpec(kind=args.kind, gait=args.gait or "", freq_hz=args.freq, seconds=args.seconds,
                     control_hz=args.control_hz, seed=args.seed, params=params_spec(args),
                     switch_to=args.switch_to or "", switch_at_s=args.switch_at if args.switch_at is not None else math.inf,
                     realtime=args.realtime)
    if args.switch_to and args.switch_at is None:
        raise UsageError("--switch-to needs --switch-at SECONDS")
    out = args.out or str(default_out(spec))
    try:
        res = run_trial(spec, out, backend=args.backend, progress=not args.quiet)
    except HardwareNotImplemented as e:
        raise UsageError(f"--backend {args.backend}: not implemented yet: {e}") from None
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(f"{res.path}: {res.stop_reason}, {res.duration_s:.2f} s of trial in {res.wall_s:.2f} s, "
          f"{sum(res.counts.values())} messages", file=sys.stderr)
    if res.stop_reason == "interrupted":
        return 130
    return 0 if res.ok else 1


def cmd_gaits(args) -> int:
    from .named_gaits import NAMES, load_gait, regenerate
    if args.regenerate:
        try:
            regenerate(args.params, progress=not args.quiet)
        except ValueError as e:
            raise UsageError(f"--params: {e}") from None
    for n in NAMES:
        try:
            ng = load_gait(n)
        except ValueError as e:
            raise UsageError(str(e)) from None
        pv = ng.provenance
        print(f"{n:16s} psi {ng.gait.psi_rad[0]:+.3f} rad  head {ng.gait.head:5s}  target {pv.get('target_force_N')} N, "
              f"reached {pv.get('reached_force_N', float('nan')):+.3f} N  ({pv.get('params')} {pv.get('params_digest')}, "
              f"{pv.get('date')})" + ("" if pv.get("within_5_percent", True) else "  [target out of reach]"))
    return 0


def cmd_analyze(args) -> int:
    from .analyze import summarize
    try:
        s = summarize(args.file)
    except ValueError as e:
        raise UsageError(str(e)) from None
    emit(s, args.json, width=26)
    return 0


def register(sub) -> None:
    p = sub.add_parser("rig", help="run the paper's hardware trials (thrust, swim, turn, backward) on a backend")
    s = p.add_subparsers(dest="rig_cmd", required=True)
    r = s.add_parser("run", help="run one trial and write its MCAP log")
    r.add_argument("kind", choices=("thrust", "swim", "turn", "backward"))
    r.add_argument("--backend", default="sim", help="sim (the MuJoCo twin) | hardware (the physical rig)")
    r.add_argument("--gait", default=None,
                   help="anguilliform | sub-carangiform | carangiform | backward | FILE.json "
                        "(default: sub-carangiform; backward for 'backward')")
    r.add_argument("--freq", type=float, default=1.0, help="tail-beat frequency in Hz (default 1.0)")
    r.add_argument("--seconds", type=float, default=10.0, help="trial duration in s (default 10)")
    r.add_argument("--control-hz", type=float, default=100.0, help="control rate in Hz (default 100)")
    r.add_argument("--seed", type=int, default=0, help="seed of the twin's sensor noise (default 0)")
    add_params_args(r)
    r.add_argument("--switch-to", default=None, help="switch to this gait mid-trial ...")
    r.add_argument("--switch-at", type=float, default=None, help="... at this many seconds after the start")
    r.add_argument("--realtime", action="store_true", help="pace the twin at wall-clock speed")
    r.add_argument("--out", default=None, help="output .mcap (default KIND_GAIT_FREQhz_seedN.mcap)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)
    g = s.add_parser("gaits", help="the named gaits' set points and provenance (data/gaits/)")
    g.add_argument("--regenerate", action="store_true", help="redo the gait-map search and rewrite data/gaits/")
    g.add_argument("--params", default="default")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(func=cmd_gaits)
    a = s.add_parser("analyze", help="the paper's numbers from one trial log")
    a.add_argument("file")
    a.add_argument("--json", action="store_true")
    a.set_defaults(func=cmd_analyze)

"""``bcfrepl train | eval | sweep | baseline``: the DRL side of the suite on the command line (Sec. 3.4, 5.1, 6).

Every argument is checked before anything is built; a bad one is one line and exit code 2.
torch and TorchRL are imported inside the handlers, so ``bcfrepl --help`` stays fast.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from ..cli_args import add_params_args, emit, resolve_params
from ..errors import UsageError
from .run_files import CHECKPOINT


def _target(text: str, what: str = "target") -> tuple:
    """'1.8' -> (1.8, 1.8); '1.5:4.5' -> (1.5, 4.5) (a goal-conditioned range)."""
    try:
        parts = [float(x) for x in str(text).split(":")]
    except ValueError:
        raise UsageError(f"--{what}: expected a force in N or a range LOW:HIGH, got {text!r}") from None
    if len(parts) not in (1, 2) or not all(math.isfinite(v) for v in parts):
        raise UsageError(f"--{what}: expected a force in N or a range LOW:HIGH, got {text!r}")
    lo, hi = (parts[0], parts[0]) if len(parts) == 1 else parts
    if hi < lo:
        raise UsageError(f"--{what}: range LOW:HIGH needs LOW <= HIGH, got {text!r}")
    if lo == 0 or hi == 0 or (lo < 0 < hi):
        raise UsageError(f"--{what}: a target must be non-zero and not change sign, got {text!r}")
    return lo, hi


def _list(text: str, what: str, conv=float) -> list:
    try:
        vals = [conv(x) for x in str(text).split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--{what}: expected a comma-separated list, got {text!r}") from None
    if not vals:
        raise UsageError(f"--{what}: empty list")
    return vals


def cmd_train(args) -> int:
    if args.profile not in ("smoke", "quick", "full"):
        raise UsageError(f"--profile: one of smoke|quick|full, got {args.profile!r}")
    if args.n_lags not in (1, 3):
        raise UsageError(f"--n-lags: 1 (shared lag) or 3, got {args.n_lags}")
    if args.plateau_patience is not None and args.plateau_patience < 0:
        raise UsageError(f"--plateau-patience: iterations >= 0 (0: off), got {args.plateau_patience}")
    if args.resume:
        run = Path(args.resume)
        if not (run / CHECKPOINT).exists():
            raise UsageError(f"--resume: no {CHECKPOINT} in {run}")
    elif args.target is None:
        raise UsageError("--target: required (a force in N, or LOW:HIGH for one goal-conditioned policy)")
    else:
        _target(args.target)  # checked before torch is imported: a bad value ends at once
    from .train import TrainConfig, config_for, train  # torch, TorchRL: seconds to import

    if args.resume:
        named = _named_params(args)
        try:
            config = TrainConfig.from_dict(json.loads((run / "config.json").read_text()), named, f"run {run}")
        except ValueError as e:
            raise UsageError(f"--resume: {e}") from None
        s = train(config, run, resume=True, progress=not args.no_progress)
    else:
        if args.target is None:
            raise UsageError("--target: required (a force in N, or LOW:HIGH for one goal-conditioned policy)")
        target = _target(args.target)
        extra = {} if args.plateau_patience is None else {"plateau_patience_iters": args.plateau_patience}
        p = resolve_params(args.params or "default", args.fluid, args.set)
        config = config_for(target, args.profile, args.seed, args.n_lags, p, **extra)
        tag = f"{target[0]:g}" if target[0] == target[1] else f"{target[0]:g}-{target[1]:g}"
        out = (
            Path(args.out)
            if args.out
            else Path("runs") / f"thrust__{tag}N__{args.profile}__seed{args.seed}__{time.strftime('%Y%m%d-%H%M%S')}"
        )
        if (out / CHECKPOINT).exists():
            raise UsageError(f"--out: {out} already holds a run; use --resume {out} or another --out")
        s = train(config, out, progress=not args.no_progress)
        run = out
    s.pop("actor", None)
    s["run_dir"] = str(run)
    emit(s, args.json, width=24)
    return 0


def _named_params(args):
    """The set --params (with --fluid / --set) names, or None when none was given: a saved run is
    then loaded on the set it stored."""
    if args.params is None and args.fluid is None and not args.set:
        return None
    return resolve_params(args.params or "default", args.fluid, args.set)


def cmd_eval(args) -> int:
    run = Path(args.run_dir)
    if not (run / CHECKPOINT).exists():
        raise UsageError(f"DIR: no {CHECKPOINT} in {run} (train first: bcfrepl train --target F_N --out DIR)")
    target = None if args.target is None else _target(args.target)[0]
    if args.freq is not None and not (args.freq > 0 and math.isfinite(args.freq)):
        raise UsageError(f"--freq: must be > 0 Hz, got {args.freq}")
    named = _named_params(args)
    from .evaluate import eval_run

    try:
        res = eval_run(run, target, args.freq, iso_force=not args.no_iso_force, params=named)
    except ValueError as e:
        raise UsageError(str(e)) from None
    print(json.dumps(res, allow_nan=True) if args.json else "\n".join(f"{k:24s} {v}" for k, v in res.items()))
    return 0


def cmd_sweep(args) -> int:
    targets = _list(args.targets, "targets")
    seeds = _list(args.seeds, "seeds", int)
    freqs = _list(args.freqs, "freqs")
    if any(f <= 0 for f in freqs):
        raise UsageError("--freqs: every frequency must be > 0 Hz")
    for t in targets:
        _target(str(t), "targets")
    if args.profile not in ("smoke", "quick", "full"):
        raise UsageError(f"--profile: one of smoke|quick|full, got {args.profile!r}")
    from .sweep import sweep

    rows = sweep(
        targets,
        seeds,
        freqs,
        profile=args.profile,
        out_dir=args.out,
        address=args.address,
        n_lags=args.n_lags,
        progress=not args.no_progress,
        cpus_per_job=args.cpus_per_job,
        params=resolve_params(args.params, args.fluid, args.set),
    )
    if args.json:
        print(json.dumps(rows, allow_nan=True))
    else:
        cols = ("target_N", "seed", "freq_hz", "mean_force_N", "rel_error", "psi", "speed_cm_s", "train_wall_s")
        print("  ".join(f"{c:>13s}" for c in cols))
        for r in rows:
            print("  ".join(f"{str(r.get(c))[:13]:>13s}" for c in cols))
    return 0


def cmd_baseline(args) -> int:
    if args.profile not in ("smoke", "quick", "full"):
        raise UsageError(f"--profile: one of smoke|quick|full, got {args.profile!r}")
    targets = _list(args.targets, "targets")
    from .baseline import run_baseline

    res = run_baseline(targets, profile=args.profile, seed=args.seed, out_dir=args.out, progress=not args.no_progress)
    print(
        json.dumps(res, allow_nan=True, default=str) if args.json else "\n".join(f"{k:24s} {v}" for k, v in res.items())
    )
    return 0


def register(sub) -> None:
    t = sub.add_parser("train", help="train a gait with TRPO on the thrust mount (DRL + CPG)")
    t.add_argument("--target", help="F_d in N (negative: backward), or LOW:HIGH for a goal-conditioned policy")
    t.add_argument("--profile", default="quick", help="smoke | quick (stop at 5 %%) | full (stop at 1 %%)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--n-lags", type=int, default=1, help="1: one lag shared by the joint pairs; 3: one each")
    t.add_argument(
        "--plateau-patience",
        type=int,
        metavar="ITERS",
        help="stop when every target is reached or its best |F_d - F_a| stopped improving for ITERS iterations "
        "(default: the profile's; 0: off)",
    )
    add_params_args(t)
    t.set_defaults(params=None)  # None: 'default' for a new run; with --resume, the set the run stored
    t.add_argument("--out", help="run directory (default runs/thrust__...)")
    t.add_argument(
        "--resume",
        metavar="DIR",
        help="continue a killed run from its last checkpoint, on the parameter set it stored "
        "(a --params naming another set is refused)",
    )
    t.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("eval", help="evaluate a trained run: force, lags, wavelengths, speed")
    e.add_argument("run_dir", metavar="DIR")
    e.add_argument("--target", help="F_d in N (default: the training target)")
    e.add_argument("--freq", type=float, help="tail-beat frequency in Hz; the learned set point is held")
    e.add_argument("--no-iso-force", action="store_true", help="skip the distance to the iso-force set")
    add_params_args(e)
    e.set_defaults(params=None)  # None: the set the run stored (a name for another set is refused)
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=cmd_eval)

    s = sub.add_parser("sweep", help="train and evaluate over targets x seeds x frequencies (local or Ray)")
    s.add_argument("--targets", default="1.8,2.5", help="comma list of F_d in N")
    s.add_argument("--seeds", default="0", help="comma list of seeds")
    s.add_argument("--freqs", default="1.0", help="comma list of evaluation frequencies in Hz")
    s.add_argument("--profile", default="quick")
    s.add_argument("--n-lags", type=int, default=1)
    s.add_argument("--out", default="runs/sweep", help="folder for the runs and sweep.json")
    s.add_argument("--address", help="Ray cluster address ('auto', 'local' or HOST:PORT); default: run locally")
    s.add_argument("--cpus-per-job", type=int, default=1, help="with --address: CPUs (MuJoCo threads) per Ray task")
    add_params_args(s)
    s.add_argument("--json", action="store_true")
    s.add_argument("--no-progress", action="store_true")
    s.set_defaults(func=cmd_sweep)

    b = sub.add_parser("baseline", help="the DRL-only baseline: joint angles commanded directly, no CPG")
    b.add_argument("--targets", default="1.8,2.5", help="comma list of F_d in N")
    b.add_argument("--profile", default="quick")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--out", default="runs/baseline")
    b.add_argument("--json", action="store_true")
    b.add_argument("--no-progress", action="store_true")
    b.set_defaults(func=cmd_baseline)

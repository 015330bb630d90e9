"""``python -m bcfrepl.selection`` (``make calibrate``): the model-selection study's command line.

The package's only command line. Without a subcommand it runs the study (or, with
``--assess-only``, reassesses the stored search; with ``--paper-sim``, runs the third fit set) and
then fills docs/model_selection.md from the stored result; with ``--multi-seed``, the paper-simulation
fit set searched with several seeds per family (robot families allowed) on Ray or local processes
(:func:`bcfrepl.selection.search.multi_seed_study`, stored in ``data/physics/``); ``fluid-fit`` runs
the two-coefficient quasi-steady fit (``data/params/calibrated.json``, :mod:`bcfrepl.selection.fluid_fit`).
"""

from __future__ import annotations

import json

from . import fluid_fit
from .design import FAMILIES
from .docs import DOCS_PATH, candidate_table, paper_sim_table, write_docs
from .search import ROBOT_FAMILIES, multi_seed_study, write_multi_seed
from .study import (
    ARCHIVE_PATH,
    SELECTED_DIR,
    SELECTION_PATH,
    SIM_ARCHIVE_PATH,
    SelectionConfig,
    load_archive,
    load_selection,
    run,
    run_paper_sim,
)


def _write_docs() -> None:
    """Fill the docs page's generated blocks from the study just stored (when the page exists)."""
    if DOCS_PATH.exists():
        write_docs(load_selection())


def fluid_fit_main(args) -> int:
    """``python -m bcfrepl.selection fluid-fit``: fit, write data/params/calibrated.json and the report."""
    cal = fluid_fit.Calibration(restarts=args.restarts, seed=args.seed)
    result = fluid_fit.fit(cal)
    p = fluid_fit.write_calibrated(result, cal)
    print(
        json.dumps(
            {
                k: result[k]
                for k in ("free", "best_x", "best_rel_residuals", "best_at_bound", "spread_of_solutions", "wall_time_s")
            },
            indent=1,
        )
    )
    print(f"wrote {fluid_fit.CALIBRATED_PATH} ({p.digest()})")
    return 0


def main(argv=None) -> int:
    """``python -m bcfrepl.selection`` (``make calibrate``): the model-selection study; ``fluid-fit``:
    the two-coefficient fit."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m bcfrepl.selection", description=main.__doc__)
    ap.add_argument("--families", default=",".join(FAMILIES), help="comma-separated: " + ", ".join(FAMILIES))
    ap.add_argument(
        "--seeds",
        default=",".join(str(s) for s in SelectionConfig.seeds),
        help="NSGA-II seeds (one run each), e.g. 0,1,2",
    )
    ap.add_argument("--pop", type=int, default=SelectionConfig.pop_size, help="population size")
    ap.add_argument("--generations", type=int, default=SelectionConfig.generations)
    ap.add_argument(
        "--polish",
        type=int,
        default=SelectionConfig.polish_evals,
        help="CMA-ES evaluations per fit set after the search",
    )
    ap.add_argument("--workers", type=int, default=2, help="evaluator processes")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument(
        "--paper-sim",
        action="store_true",
        help="run only the third fit set, the paper's simulation (Sec. 5.1 in full), and store it beside the study",
    )
    ap.add_argument(
        "--assess-only",
        action="store_true",
        help="reuse the stored search archive; rerun the held-out studies, checks and the choice",
    )
    ap.add_argument(
        "--multi-seed",
        action="store_true",
        help="the paper-simulation fit set with every seed per family (>= 3 seeds; the robot families "
        + ", ".join(ROBOT_FAMILIES)
        + " among them), no polish; prints a time estimate first; stored in data/physics/",
    )
    ap.add_argument(
        "--from-multi-seed",
        action="store_true",
        help="--paper-sim: take each family's search from the stored --multi-seed study (data/physics/; the same "
        "points, to the stored 6 digits, when it ran at the paper-simulation fit set's size) instead of "
        "searching again",
    )
    ap.add_argument("--backend", choices=("ray", "process"), default="ray", help="the search's evaluators' pool")
    ap.add_argument("--address", default=None, help="a Ray cluster for the search (HOST:PORT or auto); default local")
    sub = ap.add_subparsers(dest="command", metavar="{fluid-fit}")
    fit_ap = sub.add_parser("fluid-fit", help="the two-coefficient quasi-steady fit: data/params/calibrated.json")
    fit_ap.add_argument("--restarts", type=int, default=4)
    fit_ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.command == "fluid-fit":
        return fluid_fit_main(args)
    fams = tuple(f.strip() for f in args.families.split(",") if f.strip())
    known = list(FAMILIES)
    bad = [f for f in fams if f not in known]
    if bad or not fams:
        ap.error(f"--families: unknown {', '.join(bad) or '(none given)'}; choose from {', '.join(known)}")
    try:
        seeds = tuple(int(s) for s in args.seeds.split(","))
    except ValueError:
        ap.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
    if args.pop < 4 or args.generations < 1 or args.workers < 1 or args.polish < 8:
        ap.error("--pop must be >= 4, --polish >= 8, --generations and --workers >= 1")
    if args.address is not None and args.backend != "ray":
        ap.error("--address: only on the ray backend")
    if args.multi_seed:
        if len(set(seeds)) < 3:
            ap.error(f"--multi-seed: needs at least 3 distinct seeds (a verdict across seeds), got {args.seeds!r}")
        r = multi_seed_study(
            fams,
            seeds,
            args.pop,
            args.generations,
            args.workers,
            args.backend,
            args.address,
            progress=not args.no_progress,
        )
        js, arch = write_multi_seed(r)
        for fam, x in r["families"].items():
            print(f"{fam}: {x['verdict']['verdict']} ({x['verdict']['why']})")
        print(f"wrote {js}, {arch} in {r['wall_s']:.0f} s")
        return 0
    if args.paper_sim:
        if not SELECTION_PATH.exists():
            ap.error(f"--paper-sim: no stored study {SELECTION_PATH}; run without it first")
        searched = None
        if args.from_multi_seed:
            import pandas as pd

            from .search import multi_seed_paths

            js, arch = multi_seed_paths()
            if not arch.exists():
                ap.error(f"--from-multi-seed: no stored study {arch}; run --multi-seed first")
            searched = pd.read_csv(arch)
            missing = [f for f in fams if f not in set(searched["family"])]
            if missing:
                ap.error(f"--from-multi-seed: the stored study has no {', '.join(missing)}")
        try:
            r = run_paper_sim(fams, args.workers, progress=not args.no_progress, searched=searched)
        except ValueError as e:
            ap.error(f"--from-multi-seed: {e}")
        _write_docs()
        print(paper_sim_table(load_selection()).to_string(index=False))
        print(f"wrote {SELECTION_PATH} (paper_sim), {SIM_ARCHIVE_PATH} in {sum(r['timings_s'].values()):.0f} s")
        return 0
    archive = None
    if args.assess_only:
        if not ARCHIVE_PATH.exists():
            ap.error(f"--assess-only: no stored archive {ARCHIVE_PATH}; run without it first")
        archive = load_archive()
        missing = [f for f in fams if f not in set(archive["family"])]
        if missing:
            ap.error(f"--assess-only: the stored archive has no {', '.join(missing)}")
    res = run(
        SelectionConfig(fams, seeds, args.pop, args.generations, args.polish, args.workers, args.backend, args.address),
        progress=not args.no_progress,
        archive=archive,
    )
    _write_docs()
    print(candidate_table(res).to_string(index=False))
    print(f"default: {res['default']['name']} ({res['default']['reason']})")
    archive_note = "" if args.assess_only else f", {ARCHIVE_PATH}"
    print(f"wrote {SELECTION_PATH}{archive_note} and {SELECTED_DIR}/; study time {res['timings_s']['total_s']:.0f} s")
    return 0

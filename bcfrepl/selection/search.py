"""The model-selection study's search: the fit objectives, NSGA-II over a family's free parameters, CMA-ES polish.

:func:`fit_point` evaluates one parameter set on the fitted claims (F_a at the posture lags, the
sub-carangiform's free speed, or all three speeds for the paper-simulation fit set);
:func:`search` runs NSGA-II (``pymoo``) on (force residual, speed residual) per seed and keeps every
evaluated point (the archive); :func:`polish` runs CMA-ES (``cma``) on one fit set's objective from
a search's optimum. Reading an archive: :func:`pareto_front`, :func:`fit_optimum`,
:func:`leave_one_out`, :func:`paper_sim_verdict`, and over several seeds :func:`seed_spread` and
:func:`stable_verdict` (a verdict of "not within the bounds" only when every seed's best agrees).

The evaluations run on a pool: ``backend='process'`` (spawned processes on this machine) or
``backend='ray'`` (a local Ray instance, or a user's cluster at ``address``); every evaluation is a
deterministic function of its point, and the points of a generation come from the seeded
optimiser, so both give the same archive for the same seeds. :func:`seconds_per_evaluation` times a
few evaluations and :func:`estimate_s` turns that into a time estimate, printed before a long run.
:data:`ROBOT_FAMILIES` are the fluid families with the robot's physics freed beside them (the servo's
torque-speed line and update rate, the surface's depth and wave drag, the fin's foil lift; bounds
from :meth:`bcfrepl.params.RobotParams.declared_bounds`), part of the study's protocol
(:data:`bcfrepl.selection.design.FAMILIES`) like the three fluid families.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import paper
from ..claims import FORCE_TARGETS_N, SPEED_TARGET, VERDICT_TOLERANCE
from ..gaits import EvalConfig, Gait, evaluate
from ..params import RobotParams
from .design import (
    FAMILIES,
    FIT_CONFIG,
    FREQ_HZ,
    OBJECTIVE,
    PAPER_FIT_TARGETS,
    PAPER_SIM,
    POSTURE_LAGS_RAD,
    Family,
)


def fit_point(p: RobotParams, config: EvalConfig = FIT_CONFIG, targets: dict | None = None) -> dict:
    """The fitted quantities of one parameter set: F_a at the posture lags, the sub-carangiform's
    speed at its posture lag; residuals against ``targets`` (default: the paper's,
    :data:`PAPER_FIT_TARGETS`) and the two objectives."""
    targets = PAPER_FIT_TARGETS if targets is None else targets
    gaits = [Gait.make(POSTURE_LAGS_RAD[g], FREQ_HZ) for g in FORCE_TARGETS_N]
    if "speeds_cm_s" in targets:  # every gait swims (Sec. 5.1 in full): speed residual over the three
        return _fit_point_all_speeds(p, gaits, config, targets)
    mount = evaluate(gaits, p, config, swim=False)
    sub = evaluate([Gait.make(POSTURE_LAGS_RAD[SPEED_TARGET[0]], FREQ_HZ)], p, config)[0]
    forces = [r["mean_force_N"] for r in mount]
    rel = [(f - targets["forces_N"][g]) / targets["forces_N"][g] for f, g in zip(forces, FORCE_TARGETS_N)]
    v = sub["speed_cm_s"]
    s_rel = (v - targets["speed_cm_s"]) / targets["speed_cm_s"]
    ok = all(np.isfinite(rel)) and np.isfinite(s_rel)
    out = {f"force_{g}_N": f for g, f in zip(FORCE_TARGETS_N, forces)}
    out.update(
        {
            "speed_sub_cm_s": v,
            "force_residual": float(np.sqrt(np.mean(np.square(rel)))) if ok else 10.0,
            "speed_residual": float(abs(s_rel)) if ok else 10.0,
        }
    )
    out["all_residual"] = float(np.sqrt((3 * out["force_residual"] ** 2 + out["speed_residual"] ** 2) / 4))
    return out


def _fit_point_all_speeds(p: RobotParams, gaits, config: EvalConfig, targets: dict) -> dict:
    """:func:`fit_point` with the three gaits' speeds: the speed residual is the rms over the three."""
    res = evaluate(gaits, p, config)
    names = list(FORCE_TARGETS_N)
    f_rel = [(r["mean_force_N"] - targets["forces_N"][g]) / targets["forces_N"][g] for r, g in zip(res, names)]
    v_rel = [(r["speed_cm_s"] - targets["speeds_cm_s"][g]) / targets["speeds_cm_s"][g] for r, g in zip(res, names)]
    ok = all(np.isfinite(f_rel + v_rel))
    out = {f"force_{g}_N": r["mean_force_N"] for g, r in zip(names, res)}
    out.update({f"speed_{g}_cm_s": r["speed_cm_s"] for g, r in zip(names, res)})
    out["speed_sub_cm_s"] = out["speed_sub-carangiform_cm_s"]
    out["force_residual"] = float(np.sqrt(np.mean(np.square(f_rel)))) if ok else 10.0
    out["speed_residual"] = float(np.sqrt(np.mean(np.square(v_rel)))) if ok else 10.0
    out["max_claim_error"] = float(np.max(np.abs(f_rel + v_rel))) if ok else 10.0
    out["all_residual"] = float(np.sqrt((out["force_residual"] ** 2 + out["speed_residual"] ** 2) / 2))
    return out


def _family(family: str | Family) -> Family:
    if isinstance(family, Family):
        return family
    if family in FAMILIES:
        return FAMILIES[family]
    raise ValueError(f"unknown family {family!r}: one of {', '.join(FAMILIES)}")


def _worker_eval(args):
    family, x, targets = (tuple(args) + (None,))[:3]
    fam = _family(family)
    try:
        return fit_point(fam.apply(x), targets=targets)
    except Exception as e:  # an invalid or unstable set scores worst, never silently best
        return {"force_residual": 10.0, "speed_residual": 10.0, "all_residual": 10.0, "error": str(e)[:200]}


class _Pool:
    """A process pool of single-threaded evaluators (two cores: two MuJoCo models at a time)."""

    def __init__(self, workers: int):
        self.workers = workers
        self.pool = None
        if workers > 1:
            import multiprocessing as mp

            self.pool = mp.get_context("spawn").Pool(workers)

    def map(self, fn, items):
        return list(self.pool.map(fn, items, chunksize=1)) if self.pool else [fn(i) for i in items]

    def close(self):
        if self.pool:
            self.pool.close()
            self.pool.join()


class _RayPool:
    """The same map on Ray: a local instance of ``workers`` CPUs (default), or the cluster at ``address``
    (``HOST:PORT`` or ``auto``), whose CPUs then run the evaluations. Results come back in input order.
    An instance already running in this process (a notebook's) is used and left running."""

    def __init__(self, workers: int, address: str | None = None):
        import tempfile

        import ray

        self.ray, self.owned, self.tmp = ray, False, None
        if not ray.is_initialized():
            self.owned = True
            quiet = {"log_to_driver": False, "logging_level": "ERROR"}
            if address in (None, "local"):
                import os

                # Ray nices its workers by 15 on top of the driver's: on a shared machine the search would
                # then wait for every other job; a local instance's workers run at the driver's priority
                os.environ.setdefault("RAY_worker_niceness", "0")
                for attempt in range(3):  # a loaded machine can time a raylet's start-up out: start afresh
                    self.tmp = tempfile.mkdtemp(prefix="bcfray-")  # short: Ray's socket paths must fit in 107 bytes
                    try:
                        ray.init(
                            num_cpus=max(1, int(workers)),
                            include_dashboard=False,
                            _temp_dir=self.tmp,
                            object_store_memory=100 * 1024**2,
                            **quiet,
                        )
                        break
                    except Exception:
                        import shutil

                        ray.shutdown()
                        shutil.rmtree(self.tmp, ignore_errors=True)
                        self.tmp = None
                        if attempt == 2:
                            raise
            else:
                ray.init(address=address, **quiet)
        self._task = ray.remote(num_cpus=1, max_retries=0)(_worker_eval)

    def map(self, fn, items):
        assert fn is _worker_eval, "the Ray pool runs the search's evaluator"
        return self.ray.get([self._task.remote(i) for i in items])

    def close(self):
        if self.owned:
            import shutil

            self.ray.shutdown()
            if self.tmp:
                shutil.rmtree(self.tmp, ignore_errors=True)


def make_pool(workers: int, backend: str = "process", address: str | None = None):
    """A pool for :func:`search` and :func:`polish`: 'process' (workers <= 1: in this process) or 'ray'."""
    if backend == "ray":
        return _RayPool(workers, address)
    if backend != "process":
        raise ValueError(f"backend must be 'process' or 'ray', got {backend!r}")
    if address is not None:
        raise ValueError("a cluster address needs backend='ray'")
    return _Pool(workers)


def seconds_per_evaluation(family: str | Family, n: int = 2, targets: dict | None = None, seed: int = 0) -> float:
    """Wall seconds of one evaluation here and now (median of ``n`` at random points of the family's
    box, one thread, after one untimed evaluation for imports and the plugin's build)."""
    import time

    fam = _family(family)
    rng = np.random.default_rng(seed)
    X = fam.lower + rng.random((n + 1, len(fam.free))) * (fam.upper - fam.lower)
    _worker_eval((fam, X[0], targets))
    ts = []
    for x in X[1:]:
        t0 = time.perf_counter()
        _worker_eval((fam, x, targets))
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def estimate_s(n_evals: int, s_per_eval: float, workers: int) -> float:
    """Wall seconds of ``n_evals`` evaluations on ``workers`` parallel workers (no overlap lost)."""
    return float(n_evals * s_per_eval / max(1, workers))


#: the families with the robot's physics freed beside the fluid family's (:data:`bcfrepl.selection.design.FAMILIES`)
ROBOT_FAMILIES = {k: v for k, v in FAMILIES.items() if k.endswith("+robot")}


def search(
    family: str | Family,
    seeds=(0, 1),
    pop_size: int = 32,
    generations: int = 14,
    workers: int = 2,
    progress: bool = True,
    targets: dict | None = None,
    backend: str = "process",
    address: str | None = None,
) -> pd.DataFrame:
    """NSGA-II over the family's free parameters (normalised to [0, 1]) on (force residual,
    speed residual), one run per seed; returns the archive of every evaluated point.
    ``targets``: as :func:`fit_point` (default: the paper's); ``backend``, ``address``: the pool
    (:func:`make_pool`)."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    fam = _family(family)
    lo, hi = fam.lower, fam.upper
    problem = Problem(n_var=len(fam.free), n_obj=2, xl=0.0, xu=1.0)
    pool = make_pool(workers, backend, address)
    rows = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(seeds) * pop_size * generations, desc=f"search {fam.name}", unit="set")
    try:
        for seed in seeds:
            algo = NSGA2(pop_size=pop_size)
            algo.setup(problem, seed=int(seed), termination=("n_gen", generations), verbose=False)
            gen = 0
            while algo.has_next():
                pop = algo.ask()
                U = pop.get("X")
                X = lo + U * (hi - lo)
                res = pool.map(_worker_eval, [(fam, x, targets) for x in X])
                F = np.array([[r["force_residual"], r["speed_residual"]] for r in res])
                Evaluator().eval(StaticProblem(problem, F=F), pop)
                algo.tell(infills=pop)
                for x, r in zip(X, res):
                    rows.append(
                        {
                            "family": fam.name,
                            "seed": int(seed),
                            "generation": gen,
                            **{f.key: float(v) for f, v in zip(fam.free, x)},
                            **r,
                        }
                    )
                gen += 1
                if bar is not None:
                    bar.update(len(X))
    finally:
        pool.close()
        if bar is not None:
            bar.close()
    return pd.DataFrame(rows)


def polish(
    family: str | Family,
    x0,
    fit_set: str,
    seed: int = 0,
    max_evals: int = 48,
    workers: int = 2,
    targets: dict | None = None,
    sigma0: float = 0.1,
    backend: str = "process",
    address: str | None = None,
) -> pd.DataFrame:
    """CMA-ES (``cma``) on one fit set's objective from ``x0`` (a search's optimum), in the
    normalised box [0, 1]^n with sigma0 of the box: NSGA-II spreads its effort along the front,
    a local evolution strategy then converges on one point of it. Returns its archive."""
    import cma

    fam = _family(family)
    lo, hi = fam.lower, fam.upper
    u0 = np.clip((np.asarray(x0, float) - lo) / (hi - lo), 1e-3, 1 - 1e-3)
    es = cma.CMAEvolutionStrategy(
        u0.tolist(),
        sigma0,
        {"bounds": [0.0, 1.0], "popsize": 8, "seed": int(seed) + 1, "maxfevals": int(max_evals), "verbose": -9},
    )
    pool = make_pool(workers, backend, address)
    rows, it = [], 0
    try:
        while not es.stop() and len(rows) < max_evals:
            U = np.clip(np.array(es.ask()), 0.0, 1.0)
            X = lo + U * (hi - lo)
            res = pool.map(_worker_eval, [(fam, x, targets) for x in X])
            es.tell(U.tolist(), [r[OBJECTIVE[fit_set]] for r in res])
            for x, r in zip(X, res):
                rows.append(
                    {
                        "family": fam.name,
                        "seed": int(seed),
                        "generation": -1 - it,
                        "polish": fit_set,
                        **{f.key: float(v) for f, v in zip(fam.free, x)},
                        **r,
                    }
                )
            it += 1
    finally:
        pool.close()
    return pd.DataFrame(rows)


def pareto_front(df: pd.DataFrame, objectives=("force_residual", "speed_residual")) -> pd.DataFrame:
    """The non-dominated rows of an archive (both objectives minimised), sorted by the first."""
    F = df[list(objectives)].to_numpy()
    keep = np.ones(len(F), bool)
    for i in range(len(F)):
        if keep[i]:
            dominated = np.all(F[i] <= F, axis=1) & np.any(F[i] < F, axis=1)
            keep &= ~dominated
    return df[keep].sort_values(objectives[0]).drop_duplicates(subset=list(objectives))


def fit_optimum(df: pd.DataFrame, fit_set: str) -> pd.Series:
    """The archive point that fits ``fit_set`` best (ties: the first evaluated)."""
    return df.loc[df[OBJECTIVE[fit_set]].idxmin()]


def leave_one_out(df: pd.DataFrame, fit_set: str) -> list[dict]:
    """For each fitted claim: the archive point fitting the *other* claims best, and its error on
    the one left out (no new simulations: a check that the fit is not held up by one claim)."""
    claims = [(g, f"force_{g}_N", t) for g, t in FORCE_TARGETS_N.items()]
    if fit_set == "forces+speed":
        claims.append((SPEED_TARGET[0] + " speed", "speed_sub_cm_s", SPEED_TARGET[1]))
    rel = np.stack([(df[c].to_numpy() - t) / t for _, c, t in claims], 1)
    out = []
    for k, (name, _, _) in enumerate(claims):
        others = np.delete(rel, k, axis=1)
        score = np.sqrt(np.nanmean(others**2, axis=1))
        i = int(np.nanargmin(score))
        out.append({"left_out": name, "others_rms": float(score[i]), "left_out_rel_error": float(rel[i, k])})
    return out


def paper_sim_verdict(df: pd.DataFrame, tol: float = VERDICT_TOLERANCE) -> dict:
    """Whether the paper's simulation section (:data:`PAPER_SIM_TARGETS`) can hold in a family within
    its bounds, from its archive: the set with the smallest largest error over the six claims."""
    i = df["max_claim_error"].idxmin()
    best = float(df.loc[i, "max_claim_error"])
    v = "holds" if best <= tol else ("partly" if best <= 2 * tol else "not")
    return {
        "verdict": v,
        "best_max_claim_error": best,
        "its_force_residual": float(df.loc[i, "force_residual"]),
        "its_speed_residual": float(df.loc[i, "speed_residual"]),
        "its_speeds_cm_s": {g: float(df.loc[i, f"speed_{g}_cm_s"]) for g in paper.GAITS},
        "its_forces_N": {g: float(df.loc[i, f"force_{g}_N"]) for g in paper.GAITS},
    }


def seed_spread(df: pd.DataFrame, column: str) -> dict:
    """The best (smallest) ``column`` each seed's search found (its polish rows, generation < 0,
    count with the seed they started from), and the spread across seeds: min, max, max - min and
    the relative spread (max - min) / min."""
    best = df.groupby("seed")[column].min()
    lo, hi = float(best.min()), float(best.max())
    return {
        "per_seed": {int(k): float(v) for k, v in best.items()},
        "n_seeds": int(len(best)),
        "min": lo,
        "max": hi,
        "spread": hi - lo,
        "rel_spread": (hi - lo) / lo if lo > 0 else float("inf"),
    }


def stable_verdict(
    df: pd.DataFrame, tol: float = VERDICT_TOLERANCE, min_seeds: int = 3, stable_rel: float = 0.1
) -> dict:
    """The paper-simulation verdict over several seeds: each seed's own verdict (its best largest claim
    error, :func:`paper_sim_verdict`) and the verdict stated only when it is robust: 'holds' if any seed
    found a set within ``tol`` (a found set is proof enough); 'not within the bounds' only when at least
    ``min_seeds`` seeds all say 'not' and their best values lie within ``stable_rel`` of each other
    (relative spread); otherwise 'undecided' with the reason."""
    per = {int(s): paper_sim_verdict(d, tol) for s, d in df.groupby("seed")}
    spread = seed_spread(df, "max_claim_error")
    vs = {s: v["verdict"] for s, v in per.items()}
    if "holds" in vs.values():
        verdict, why = "holds", "a seed found a set with all six claims within the tolerance"
    elif len(vs) < min_seeds:
        verdict, why = "undecided", f"{len(vs)} seed(s), fewer than {min_seeds}"
    elif spread["rel_spread"] > stable_rel:
        verdict, why = (
            "undecided",
            (
                f"the seeds' best largest errors differ by {spread['rel_spread']:.0%} (> {stable_rel:.0%}): the search "
                "has not converged"
            ),
        )
    elif all(v == "not" for v in vs.values()):
        verdict, why = "not within the bounds", f"{len(vs)} seeds agree within {spread['rel_spread']:.0%}"
    else:
        verdict, why = (
            "partly",
            f"{len(vs)} seeds, best within {2 * tol:.0%} in some, spread {spread['rel_spread']:.0%}",
        )
    return {"verdict": verdict, "why": why, "per_seed": vs, "best_max_claim_error": spread, "best": per}


def multi_seed_study(
    families=tuple(FAMILIES),
    seeds=tuple(PAPER_SIM["search"]["seeds"]),
    pop_size: int = PAPER_SIM["search"]["pop_size"],
    generations: int = PAPER_SIM["search"]["generations"],
    workers: int = 2,
    backend: str = "ray",
    address: str | None = None,
    targets: dict | None = None,
    progress: bool = True,
    estimate: bool = True,
) -> dict:
    """The paper-simulation fit set (default targets: :data:`bcfrepl.selection.design.PAPER_SIM_TARGETS`)
    searched per family with every seed (NSGA-II, no polish: each seed's result is its own), on Ray by
    default. Before it starts it times a few evaluations and prints the estimate. Returns the archive,
    each family's :func:`stable_verdict` and :func:`seed_spread` of its force and speed residuals, and
    the measured seconds per evaluation and in all."""
    import sys
    import time

    from .design import PAPER_SIM_TARGETS

    targets = PAPER_SIM_TARGETS if targets is None else targets
    n_evals = len(families) * len(seeds) * pop_size * generations
    spe = None
    if estimate:
        spe = seconds_per_evaluation(families[-1], targets=targets)
        est = estimate_s(n_evals, spe, workers)
        print(
            f"multi-seed study: {len(families)} families x {len(seeds)} seeds x {pop_size} x {generations} = {n_evals} "
            f"evaluations; {spe:.2f} s each here now -> about {est / 60:.1f} min on {workers} worker(s) ({backend})",
            file=sys.stderr,
            flush=True,
        )
    t0 = time.perf_counter()
    archives, out = [], {}
    outer = make_pool(workers, backend, address) if backend == "ray" else None  # one Ray instance for all
    try:
        for fam in families:
            df = search(fam, seeds, pop_size, generations, workers, progress, targets, backend, address)
            archives.append(df)
            out[fam] = {
                "n_evaluated": int(len(df)),
                "verdict": stable_verdict(df),
                "force_residual": seed_spread(df, "force_residual"),
                "speed_residual": seed_spread(df, "speed_residual"),
            }
    finally:
        if outer is not None:
            outer.close()
    wall = time.perf_counter() - t0
    return {
        "families": out,
        "archive": pd.concat(archives, ignore_index=True),
        "size": {"seeds": list(seeds), "pop_size": pop_size, "generations": generations, "n_evaluations": n_evals},
        "s_per_evaluation": spe,
        "wall_s": wall,
        "backend": backend,
        "address": address,
    }


def multi_seed_paths():
    """Where :func:`write_multi_seed` stores a study: ``data/physics/multi_seed_paper_sim.json`` and its archive."""
    from .. import paths

    d = paths.DATA / "physics"
    return d / "multi_seed_paper_sim.json", d / "multi_seed_paper_sim_archive.csv.gz"


def write_multi_seed(result: dict) -> tuple:
    """Store a :func:`multi_seed_study` result (the archive beside it); return both paths."""
    import json

    js, arch = multi_seed_paths()
    js.parent.mkdir(parents=True, exist_ok=True)
    from ..provenance import git_state

    r = dict(result)
    r.pop("archive").to_csv(arch, index=False, float_format="%.6g")
    r.setdefault("commit", git_state().label())  # the code that evaluated the points

    def conv(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.bool_):
            return bool(o)
        return str(o)

    js.write_text(json.dumps(r, indent=1, default=conv) + "\n")
    return js, arch

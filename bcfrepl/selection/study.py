"""The model-selection study as a whole: assess a candidate, run every family, store the results.

:func:`assess` runs one candidate's held-out study (:func:`bcfrepl.replication.study`), fits its
power model, scores its claims (:func:`score`) and runs its physical checks; :func:`run` searches
every family (or reuses a stored archive), assesses each fit set's optimum and chooses the
default; :func:`run_paper_sim` runs the third fit set. Both write only the study's own files
(``data/params/selected/*.json``, the archives, ``data/params/model_selection.json``); the docs
page is written by the command line (:mod:`bcfrepl.selection.cli`, :func:`bcfrepl.selection.docs.write_docs`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import paths
from ..claims import (
    FIT_SETS,
    FORCE_TARGETS_N,
    SPEED_TARGET,
    TEST,
    VALIDATION,
    VERDICT_TOLERANCE,
    choose_default,
    headline,
    preset_name,
    relations_held,
)
from ..gaits import EvalConfig
from ..params import RobotParams, save_params
from ..replication import rows_for, study, verdict
from .checks import physical_checks
from .design import (
    FAMILIES,
    OBJECTIVE,
    PAPER_SIM,
    PAPER_SIM_TARGETS,
    POWER_PARAMETER,
    STROUHAL_RANGE,
    _json_default,
    protocol,
    protocol_sha256,
)
from .power import _constant_power_W, fit_power, with_constant_power
from .search import (
    estimate_s,
    fit_optimum,
    leave_one_out,
    make_pool,
    paper_sim_verdict,
    pareto_front,
    polish,
    search,
    seconds_per_evaluation,
    stable_verdict,
)

SELECTED_DIR = paths.DATA / "params" / "selected"
SELECTION_PATH = paths.DATA / "params" / "model_selection.json"
ARCHIVE_PATH = paths.DATA / "params" / "model_selection_archive.csv.gz"
SIM_ARCHIVE_PATH = paths.DATA / "params" / "model_selection_paper_sim_archive.csv.gz"


def score(
    rows: pd.DataFrame,
    value_col: str,
    fit_set: str = "forces",
    held: dict | None = None,
    tol: float = VERDICT_TOLERANCE,
) -> dict:
    """Per held-out set: the independent quantities and the claims beside
    (:func:`bcfrepl.claims.headline`, the one count), from rows keyed by ``id``: each claim's
    verdict within ``tol`` (same sign) and its relative error; ``held``: the relations the
    model's study makes exact (:func:`bcfrepl.claims.relations_held`)."""
    paper_v, ours = rows["paper"].to_numpy(float), rows[value_col].to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(ours - paper_v) / np.abs(paper_v)
    rel = np.where(np.isfinite(rel), rel, np.inf)
    verdicts = {i: verdict(a, b, tol) for i, a, b in zip(rows["id"], paper_v, ours)}
    h = headline(verdicts, fit_set, held, dict(zip(rows["id"], rel.tolist())))
    return {s: h[s] for s in ("validation", "test")}


# --- the whole study --------------------------------------------------------------------------
@dataclass
class SelectionConfig:
    """Search sizes (the defaults are ``make calibrate``'s); ``families`` limits the study."""

    families: tuple = tuple(FAMILIES)
    seeds: tuple = (0, 1, 2)
    pop_size: int = 32
    generations: int = 14
    polish_evals: int = 48  #: CMA-ES evaluations per fit set after the search
    workers: int = 2
    #: the evaluators' pool: a local Ray instance (``address`` None) or a user's cluster (``HOST:PORT`` or
    #: ``auto``), or ``process`` (spawned processes); the same archive for the same seeds on either
    backend: str = "ray"
    address: str | None = None


def assess(p: RobotParams, fit_set: str, config: EvalConfig = EvalConfig()) -> dict:
    """Held-out study, power fit, scores and physical checks of one candidate."""
    s0 = study(p, config)
    pw = fit_power(s0, p)
    p_fit = p.replace(**{POWER_PARAMETER.key: pw["fitted"]})
    s = with_constant_power(s0, _constant_power_W(p_fit) - _constant_power_W(p))
    rows = pd.DataFrame(rows_for(s, fit_set))
    rows.loc[rows["set"] == "fitted", "kind"] = "fitted"
    held = relations_held(s)
    return {
        "params": p_fit,
        "power": pw,
        "rows": rows,
        "relations": held,
        "scores": score(rows, "value", fit_set, held),
        "physical": physical_checks(s, p_fit, config),
    }


def assessed(a: dict) -> dict:
    """What a stored candidate keeps of its :func:`assess`: power fit, relations, held-out scores
    and physical checks (the gait map left out)."""
    return {
        "power": a["power"],
        "relations": a["relations"],
        "validation": a["scores"]["validation"],
        "test": a["scores"]["test"],
        "checks": a["physical"]["checks"],
        "physical": {k: v for k, v in a["physical"].items() if k != "map"},
    }


def _search_and_polish(cfg: SelectionConfig, progress: bool) -> list:
    """Each family's NSGA-II search over every seed and the CMA-ES polish of each fit set's optimum
    from it, on the config's pool: (family, archive, polish archives, (search s, polish s)) per family."""
    out = []
    for fam in cfg.families:
        t = time.perf_counter()
        df = search(
            fam, cfg.seeds, cfg.pop_size, cfg.generations, cfg.workers, progress, None, cfg.backend, cfg.address
        )
        t_search = time.perf_counter() - t
        t = time.perf_counter()
        polished = [
            polish(
                fam,
                [fit_optimum(df, fs)[f.key] for f in FAMILIES[fam].free],
                fs,
                cfg.seeds[0],
                cfg.polish_evals,
                cfg.workers,
                backend=cfg.backend,
                address=cfg.address,
            )
            for fs in FIT_SETS
        ]
        out.append((fam, df, polished, (t_search, time.perf_counter() - t)))
    return out


def run(
    cfg: SelectionConfig | None = None,
    progress: bool = True,
    write: bool = True,
    archive: pd.DataFrame | None = None,
) -> dict:
    """Search every family, assess each fit set's optimum, choose the default; with ``write``, store
    the study's files (the presets, the archive unless reused, the study's JSON; not the docs page).
    With ``archive`` (a stored search), skip the search and assess its optima only."""
    cfg = SelectionConfig() if cfg is None else cfg
    t0 = time.perf_counter()
    archives, timings = [], {}
    if archive is not None:
        prev = load_selection() or {}
        timings = {k: v for k, v in prev.get("timings_s", {}).items() if k.startswith(("search_", "polish_"))}
        archives = [archive[archive["family"] == f] for f in cfg.families]
    outer = None
    if archive is None:
        if progress:  # the estimate before a long run: a few evaluations timed here and now
            import sys

            n = len(cfg.families) * (len(cfg.seeds) * cfg.pop_size * cfg.generations + len(FIT_SETS) * cfg.polish_evals)
            spe = seconds_per_evaluation(cfg.families[-1])
            print(
                f"model-selection study: {len(cfg.families)} families, {n} evaluations; {spe:.2f} s each here now -> "
                f"about {estimate_s(n, spe, cfg.workers) / 60:.0f} min of search on {cfg.workers} worker(s) "
                f"({cfg.backend}), then the assessment of {len(cfg.families) * len(FIT_SETS)} candidates",
                file=sys.stderr,
                flush=True,
            )
        if cfg.backend == "ray":  # one instance for every search and polish of the study
            outer = make_pool(cfg.workers, cfg.backend, cfg.address)
    try:
        searched = _search_and_polish(cfg, progress) if archive is None else []
    finally:
        if outer is not None:
            outer.close()
    for fam, df, polished, dt in searched:
        timings[f"search_{fam}_s"], timings[f"polish_{fam}_s"] = dt
        archives.append(pd.concat([df] + polished, ignore_index=True))
    reused = archive is not None
    archive = pd.concat(archives, ignore_index=True)
    candidates, summary = [], {}
    for fam in cfg.families:
        df = archive[archive["family"] == fam]
        front = pareto_front(df)
        searched = df[df["generation"] >= 0]
        per_seed = {
            int(sd): {fs: float(fit_optimum(d, fs)[OBJECTIVE[fs]]) for fs in FIT_SETS}
            for sd, d in searched.groupby("seed")
        }
        summary[fam] = {
            "label": FAMILIES[fam].label,
            "n_evaluated": int(len(df)),
            "front": front[["force_residual", "speed_residual", "speed_sub_cm_s"]].to_dict("list"),
            "best_per_seed": per_seed,
        }
        for fs in FIT_SETS:
            t = time.perf_counter()
            opt = fit_optimum(df, fs)
            fam_ = FAMILIES[fam]
            x = [float(opt[f.key]) for f in fam_.free]
            p = fam_.apply(x).replace(name=preset_name(fam, fs))
            a = assess(p, fs)
            at_bound = [
                f.key for f, v in zip(fam_.free, x) if min(v - f.lower, f.upper - v) <= 0.01 * (f.upper - f.lower)
            ]
            cand = {
                "name": preset_name(fam, fs),
                "family": fam,
                "fit_set": fs,
                "fitted": {f.key: v for f, v in zip(fam_.free, x)},
                "at_bound": at_bound,
                "bounds": {f.key: [f.lower, f.upper] for f in fam_.free},
                "fit": {
                    k: float(opt[k])
                    for k in ("force_residual", "speed_residual", "all_residual", "speed_sub_cm_s")
                    + tuple(f"force_{g}_N" for g in FORCE_TARGETS_N)
                },
                "leave_one_out": leave_one_out(df, fs),
                **assessed(a),
                "physical": a["physical"],  # with the gait map
                "rows": a["rows"].to_dict("records"),
            }
            candidates.append(cand)
            timings[f"assess_{cand['name']}_s"] = time.perf_counter() - t
            if write:
                save_params(
                    a["params"],
                    SELECTED_DIR / f"{cand['name']}.json",
                    provenance={
                        "by": "bcfrepl.selection",
                        "family": fam,
                        "fit_set": fs,
                        "fitted": cand["fitted"],
                        "power_model": a["power"],
                        "date": time.strftime("%Y-%m-%d"),
                    },
                )
    choice = choose_default([{k: c[k] for k in ("name", "checks", "validation")} for c in candidates])
    prev_sim = (load_selection() or {}).get("paper_sim")
    if prev_sim is not None:  # the paper-simulation stage (--paper-sim): its search kept, its optima re-scored
        prev_sim = reassess_paper_sim(prev_sim, timings)
    # the stored search's time (reused with --assess-only) plus this run's assessment, each counted once
    reused_s = sum(v for k, v in timings.items() if k.startswith(("search_", "polish_"))) if reused else 0.0
    timings["total_s"] = time.perf_counter() - t0 + reused_s
    result = {
        "assessed_on_a_stored_search": reused,
        "protocol_sha256": protocol_sha256(),
        "protocol": protocol(),
        "config": {
            "families": list(cfg.families),
            "seeds": list(cfg.seeds),
            "pop_size": cfg.pop_size,
            "generations": cfg.generations,
            "polish_evals": cfg.polish_evals,
            "workers": cfg.workers,
        },
        "fit_sets": FIT_SETS,
        "speed_target": list(SPEED_TARGET),
        "free_parameters": {
            f: [{"key": fp.key, "lower": fp.lower, "upper": fp.upper, "reason": fp.reason} for fp in FAMILIES[f].free]
            for f in cfg.families
        },
        "validation_set": list(VALIDATION),
        "test_set": list(TEST),
        "strouhal_range": list(STROUHAL_RANGE),
        "families": summary,
        "candidates": candidates,
        "default": choice,
        "timings_s": timings,
    }
    if prev_sim is not None:
        result["paper_sim"] = prev_sim
    if write:
        SELECTED_DIR.mkdir(parents=True, exist_ok=True)
        if not reused:  # --assess-only reads the stored archive and leaves it as it is
            archive.to_csv(ARCHIVE_PATH, index=False, float_format="%.6g")
        SELECTION_PATH.write_text(json.dumps(result, indent=1, default=_json_default) + "\n")
    return result


def reassess_paper_sim(sim: dict, timings: dict | None = None) -> dict:
    """The stored paper-simulation stage with each family's optimum assessed again (its held-out
    scores, relations, power fit and checks under the current claims and rule; its search, front
    and verdict as stored)."""
    out = {**sim, "families": {}}
    for fam, r in sim.get("families", {}).items():
        if fam not in FAMILIES:
            continue
        t = time.perf_counter()
        p = FAMILIES[fam].apply([r["fitted"][f.key] for f in FAMILIES[fam].free]).replace(name=r["name"])
        a = assess(p, "paper-sim")
        out["families"][fam] = {
            **r,
            **assessed(a),
        }
        if timings is not None:
            timings[f"assess_{r['name']}_s"] = time.perf_counter() - t
    return out


def run_paper_sim(
    families=tuple(FAMILIES),
    workers: int = 2,
    progress: bool = True,
    write: bool = True,
    searched: pd.DataFrame | None = None,
) -> dict:
    """The third fit set, the paper's simulation (:data:`PAPER_SIM`): per family a search with every
    seed on (force residual, speed residual over the three gaits), its front, the verdict over the
    seeds (:func:`stable_verdict`, each seed's own beside it) and its optimum (after a polish from the
    best seed's) assessed on the claims the paper measured on its robot (the simulated fin tracks and
    their ratios are used up by the fit). Stored under ``paper_sim`` of the study's file and as
    presets ``calibrated-<family>-sim``; never a candidate for the default. Writes no docs page.
    ``searched``: an archive of the same search already run (:func:`bcfrepl.selection.search.multi_seed_study`
    at :data:`PAPER_SIM`'s size: the same points, since every evaluation is deterministic), whose
    rows of each family are used instead of searching again."""
    cfg = PAPER_SIM["search"]
    out, archives, timings = {}, [], {}
    for fam in families:
        t = time.perf_counter()
        if searched is not None:
            df = searched[searched["family"] == fam].reset_index(drop=True)
            if (
                sorted(df["seed"].unique()) != sorted(cfg["seeds"])
                or len(df) != len(cfg["seeds"]) * cfg["pop_size"] * cfg["generations"]
            ):
                raise ValueError(
                    f"the given search of {fam} ({len(df)} rows, seeds {sorted(df['seed'].unique())}) is not "
                    f"PAPER_SIM's ({cfg['seeds']} x {cfg['pop_size']} x {cfg['generations']})"
                )
        else:
            df = search(fam, cfg["seeds"], cfg["pop_size"], cfg["generations"], workers, progress, PAPER_SIM_TARGETS)
        searched_df = df
        x0 = [fit_optimum(df, "paper-sim")[f.key] for f in FAMILIES[fam].free]
        pol = polish(fam, x0, "paper-sim", cfg["seeds"][0], cfg["polish_evals"], workers, PAPER_SIM_TARGETS)
        df = pd.concat([df, pol], ignore_index=True)
        timings[f"search_{fam}_s"] = time.perf_counter() - t
        t = time.perf_counter()
        opt = fit_optimum(df, "paper-sim")
        x = [float(opt[f.key]) for f in FAMILIES[fam].free]
        name = f"calibrated-{fam}-sim"
        p = FAMILIES[fam].apply(x).replace(name=name)
        a = assess(p, "paper-sim")
        front = pareto_front(df)
        out[fam] = {
            "label": FAMILIES[fam].label,
            "name": name,
            "n_evaluated": int(len(df)),
            "front": front[["force_residual", "speed_residual", "max_claim_error"]].to_dict("list"),
            "verdict": paper_sim_verdict(df),
            "over_seeds": stable_verdict(searched_df),
            "fitted": {f.key: v for f, v in zip(FAMILIES[fam].free, x)},
            "at_bound": [
                f.key
                for f, v in zip(FAMILIES[fam].free, x)
                if min(v - f.lower, f.upper - v) <= 0.01 * (f.upper - f.lower)
            ],
            "fit": {k: float(opt[k]) for k in ("force_residual", "speed_residual", "max_claim_error", "all_residual")},
            **assessed(a),
        }
        timings[f"assess_{name}_s"] = time.perf_counter() - t
        archives.append(df)
        if write:
            save_params(
                a["params"],
                SELECTED_DIR / f"{name}.json",
                provenance={
                    "by": "bcfrepl.selection.study.run_paper_sim",
                    "family": fam,
                    "fit_set": "paper-sim",
                    "fitted": out[fam]["fitted"],
                    "power_model": a["power"],
                },
            )
    result = {"families": out, "timings_s": timings, "protocol_sha256": protocol_sha256()}
    if write:
        pd.concat(archives, ignore_index=True).to_csv(SIM_ARCHIVE_PATH, index=False, float_format="%.6g")
        sel = load_selection() or {}
        sel["paper_sim"] = result
        SELECTION_PATH.write_text(json.dumps(sel, indent=1, default=_json_default) + "\n")
    return result


def load_selection(path: Path = SELECTION_PATH) -> dict | None:
    """The stored study (``make calibrate``), or None before the first run."""
    return json.loads(path.read_text()) if path.exists() else None


def load_archive(path: Path = ARCHIVE_PATH) -> pd.DataFrame:
    return pd.read_csv(path)

"""The twin fit's validation study: hidden robots drawn from the family's bounds, fitted blind.

:func:`draw_hidden` draws ``n`` parameter sets uniformly inside the declared bounds of a family
(:data:`bcfrepl.selection.design.FAMILIES`) from one seed; :func:`record_set` records one set's trials
on the emulated rig (``hardware.laptop.emulators``: its physical world runs the hidden set; only the
emulator reads it) through the same path as ``bcfrepl rig run --backend hardware``;
:func:`evaluate` fits them (:func:`bcfrepl.rig.fit.fit`) and scores the fit against the truth it
never saw: the objective the truth reaches on the same logs, each identifiable parameter's 95 %
interval against the truth, and the held-out logs predicted by the fit, by the unfitted default
and by the truth. :func:`study` runs it over every set and writes one JSON (:data:`STUDY_JSON`,
committed; the docs' fit-study block is generated from it by ``make readme``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import paths
from .fit_calibration import cross_check, rate, validate, wilson

#: where the sets are recorded (untracked: the logs and the hidden files)
SETS_DIR = paths.BUILD / "fit_study"
#: the study's result (committed: docs/logs_and_rig.md's fit-study block is generated from it)
STUDY_JSON = paths.DATA / "rig" / "fit_study.json"


@dataclass(frozen=True)
class Design:
    """Which trials each hidden robot runs (the emulated rig records them in real time)."""

    thrust_gaits: tuple = ("anguilliform", "sub-carangiform", "carangiform")
    thrust_freqs_hz: tuple = (1.0, 1.3)
    thrust_s: float = 8.0
    swims: tuple = (("sub-carangiform", 1.0), ("carangiform", 1.3))  #: (gait, Hz): free swims, held out
    swim_s: float = 6.0


def draw_hidden(n: int, seed: int, family: str = "ebt") -> list[dict]:
    """``n`` hidden sets {key: value}, each value uniform within the family's bounds (one seed)."""
    from bcfrepl.selection.design import FAMILIES

    fam = FAMILIES[family]
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 1.0, (n, len(fam.free)))
    return [{f.key: float(f.lower + v * (f.upper - f.lower)) for f, v in zip(fam.free, row)} for row in u]


def hidden_file(hidden: dict, path: Path, family: str = "ebt") -> Path:
    """The hidden set as a parameter file (read by the emulator only)."""
    from bcfrepl.params import save_params
    from bcfrepl.selection.design import FAMILIES

    fam = FAMILIES[family]
    p = fam.apply([hidden[f.key] for f in fam.free]).replace(name="hidden")
    return save_params(p, path)


def record_set(
    hidden: dict, out_dir: Path, design: Design = Design(), seed: int = 0, family: str = "ebt"
) -> list[Path]:  # noqa: B008
    """Record ``design``'s trials of one hidden robot on the emulated rig; the logs in ``out_dir``,
    the hidden set beside it (``out_dir.parent / (out_dir.name + '.hidden.json')``), never inside."""
    from .experiments import run_trials

    out_dir = Path(out_dir).resolve()  # the rig TOML names the hidden file: an absolute path
    out_dir.mkdir(parents=True, exist_ok=True)
    hf = hidden_file(hidden, out_dir.parent / f"{out_dir.name}.hidden.json", family)
    cfg = out_dir.parent / f"{out_dir.name}.rig.toml"
    base = (paths.ROOT / "hardware" / "laptop" / "EMULATED.toml").read_text()
    cfg.write_text(base + f'hidden = "{hf}"\n')
    run = dict(backend="hardware", seed=seed, out_dir=out_dir, hardware_config=str(cfg), progress=False)
    logs = run_trials("thrust", design.thrust_gaits, design.thrust_freqs_hz, design.thrust_s, **run)
    for g, f in design.swims:
        logs += run_trials("swim", [g], [f], design.swim_s, **run)
    return logs


#: the fit "reaches the truth's objective" when its rms residual is at most the truth's times (1 + this)
REACH_MARGIN = 0.05
#: a local search that stopped by its own rule above this many times its set's best end ended in
#: another minimum (:func:`local_minima`)
OTHER_MINIMUM_RATIO = 1.5


def set_dirs(root: Path) -> list[Path]:
    """The recorded sets under ``root`` (``setNN`` with its ``setNN.hidden.json`` beside it), in order."""
    return sorted(
        d for d in Path(root).glob("set[0-9][0-9]") if d.is_dir() and (d.parent / f"{d.name}.hidden.json").is_file()
    )


#: the per-set state the intervals are computed from (:func:`bcfrepl.rig.fit.fit`'s ``keep_state``, the
#: truth in bound units beside it), under the set's directory (untracked, like the logs)
STATE_NPZ = "fit_state.npz"


def _truth_z(truth, fam) -> np.ndarray:
    """A hidden set's free parameters of ``fam`` in bound units (0 at the lower bound, 1 at the upper)."""
    from ..selection.fluid_fit import get_value

    return np.array([(get_value(truth, f.key) - f.lower) / (f.upper - f.lower) for f in fam.free], float)


def evaluate(set_dir: Path, config=None, family: str = "ebt", save_state: bool = True) -> dict:
    """Fit one recorded set blind, then score it against its hidden truth (read only here, after the fit).
    Every interval method of the fit (:data:`bcfrepl.rig.fit.INTERVAL_METHODS`) is scored: whether it
    covers the truth, and whether it would call the parameter identifiable. ``save_state``: the fit's
    interval state and the truth go to ``set_dir / STATE_NPZ`` (:func:`interval_state` reads it back)."""
    from ..params import load_params
    from ..selection.fluid_fit import get_value
    from . import fit as F

    set_dir = Path(set_dir)
    config = config or F.FitConfig(family=family)
    trials = [F.load_trial(p) for p in sorted(set_dir.glob("*.mcap"))]
    state: dict = {}
    rep = F.fit(trials, config, keep_state=state, calibration=None)  # the study is what calibrates
    truth = load_params(set_dir.parent / f"{set_dir.name}.hidden.json")  # after the fit, for scoring only
    fit_i, held_i = F.split(trials, config.held_out)
    fit_t = [trials[i] for i in fit_i]
    truth_rms = F._rms(F.residuals(F.simulate(truth, fit_t), fit_t))
    t_rows = F.log_rows(trials, F.simulate(truth, trials), held_i)
    params = []
    for p in rep["parameters"]:
        if not p["fitted"]:
            continue
        v = get_value(truth, p["key"])
        a, b = p["ci95"]
        width = p["upper"] - p["lower"]
        row = {
            "key": p["key"],
            "truth": v,
            "value": p["value"],
            "ci95": [a, b],
            "covers": bool(a <= v <= b),
            "identifiable": p["identifiable"],
            "error_fraction_of_bounds": (p["value"] - v) / width,
            "ci95_fraction_of_bounds": p["ci95_fraction_of_bounds"],
        }
        nil = p["note"].startswith("no effect")
        for m in F.INTERVAL_METHODS:
            lo_m, hi_m = p[f"ci95_{m}"]
            row[f"ci95_{m}"] = [lo_m, hi_m]
            row[f"covers_{m}"] = bool(lo_m <= v <= hi_m)
            row[f"identifiable_{m}"] = bool(not nil and (hi_m - lo_m) / width < F.IDENTIFIABLE_FRACTION)
        params.append(row)
    if save_state:
        from bcfrepl.selection.design import FAMILIES

        fam = FAMILIES[family]
        state["truth_z"] = _truth_z(truth, fam)
        state["rms_truth"] = truth_rms
        state["rms_fit"] = rep["rms_fit"]
        np.savez_compressed(set_dir / STATE_NPZ, **state)
    truth_held = {r["file"]: F.held_out_score(r) for r in t_rows if r["held_out"]}
    held = [{**c, "truth": truth_held[c["file"]]} for c in rep["held_out_vs_default"]]
    st = rep["search"]["stage1"]
    return {
        "set": set_dir.name,
        "rms_fit": rep["rms_fit"],
        "rms_truth": truth_rms,
        "rms_default": rep["rms_default"],
        "reaches_truth": bool(rep["rms_fit"] <= truth_rms * (1 + REACH_MARGIN)),
        "reaches_truth_first_starts": bool(st["after_first_starts_rms"] <= truth_rms * (1 + REACH_MARGIN)),
        "starts_run": st["starts_run"],
        "noise_floor_N": rep["noise_floor"]["rms_N"],
        "replay_error_sd_N": rep["replay_error"]["sd_rms_N"],
        "birge_ratio": rep["residual_scale"]["birge_ratio"],
        "chi2_per_dof": rep["residual_scale"]["chi2_per_dof"],
        "discrepancy_N": rep["discrepancy"]["N"],
        "interval_method": rep["interval_method"],
        "jackknife": rep["jackknife"],
        "evaluations": rep["evaluations"],
        "wall_s": rep["wall_s"],
        "parameters": params,
        "held_out": held,
        "beats_default": rep["beats_default"],
        "verdict": rep["verdict"],
        "design": rep["design"],
        "search": rep["search"],
    }


def interval_state(set_dir: Path) -> dict:
    """What :func:`evaluate` kept of one set's fit (``set_dir / STATE_NPZ``): the linear response at the fit
    over every log (:class:`bcfrepl.rig.fit.Linear`, ``lin_all``) and over the fitted ones (``lin``), the
    fitted columns, the parameters without effect, the residuals' scale, the replay-error deviations per
    fitted log, the model's error, and the truth in bound units."""
    from .fit import Linear

    d = np.load(Path(set_dir) / STATE_NPZ)
    n = len(d["files"])
    lin_all = Linear(d["z_fit"], d["free"], [d[f"C0_{i}"] for i in range(n)], [d[f"Jc_{i}"] for i in range(n)])
    fit_i = [int(i) for i in d["fit_i"]]
    nf = len(fit_i)
    return {
        "lin_all": lin_all,
        "lin": lin_all.subset(fit_i),
        "cols": d["cols"],
        "nil": d["nil"],
        "fit_i": fit_i,
        "held_i": [int(i) for i in d["held_i"]],
        "scale": {
            "sd_N": [d[f"sd_{i}"] for i in range(nf)],
            "floor_sd_N": [d[f"floor_sd_{i}"] for i in range(nf)],
            "birge_ratio": float(d["birge_ratio"]),
        },
        "deviations_N": {i: d[f"replay_dev_{i}"] for i in range(nf) if f"replay_dev_{i}" in d},
        "discrepancy_N": float(d["discrepancy_N"]) if "discrepancy_N" in d else 0.0,
        "truth_z": d["truth_z"],
        "rms_fit": float(d["rms_fit"]),
        "rms_truth": float(d["rms_truth"]),
    }


def compare_intervals(dirs: list[Path], seed: int = 0) -> dict:
    """Every interval method (:data:`bcfrepl.rig.fit.INTERVAL_METHODS`) recomputed from the kept state of
    each set (:func:`interval_state`; no refit; the bootstraps drawn afresh from ``seed``): per method, how
    many parameters it calls identifiable and how often its interval then covers the truth, with the
    Wilson range of that rate."""
    from . import fit as F
    from .fit_uncertainty import interval_methods

    acc: dict = {m: [] for m in F.INTERVAL_METHODS}
    n_sets = 0
    for d in dirs:
        if not (Path(d) / STATE_NPZ).is_file():
            continue
        st = interval_state(d)
        n_sets += 1
        rng = np.random.default_rng(seed)
        ivs, _, _ = interval_methods(
            st["lin"], st["cols"], st["scale"], st["deviations_N"], st["discrepancy_N"], rng, F.N_BOOT
        )
        t = st["truth_z"][st["cols"]]
        for m, iv in ivs.items():
            iv = iv.copy()
            iv[st["nil"]] = [0.0, 1.0]
            ident = (~st["nil"]) & (iv[:, 1] - iv[:, 0] < F.IDENTIFIABLE_FRACTION)
            cov = (iv[:, 0] <= t) & (t <= iv[:, 1])
            acc[m] += [bool(c) for c, i in zip(cov, ident) if i]
    return {"sets": n_sets, "methods": {m: _rate(v) for m, v in acc.items()}}


def _rate(covers: list) -> dict:
    r = rate(int(sum(covers)), len(covers))
    return {"identifiable": r.pop("n"), **r}


def periodicity(trial, params, kv_damped_Nms: float = 0.03) -> dict:
    """Why the mounted thrust is not periodic under a periodic command, measured on one thrust log: the
    spread (SD) of the cycles' mean thrust of the replay, and of the replayed minus the measured cycle
    (paired: what the fit's residuals see), with the logged servo path as sampled (linear between the
    servo loop's samples), with the path the fit replays (low-passed at
    :data:`~bcfrepl.rig.fit_replay.REPLAY_LOWPASS_HZ`),
    the low-passed path through a damped position loop (``kv_damped_Nms``, the command led by kv / kp
    times its rate, so that the loop tracks the path without lag: kp (q_c - q) + kv (dq_c - dq)), and the
    same gait as exact sines at every physics step (no sampled kinks); each also with 1 g more head mass
    (a change the mount should hardly see: the objective's roughness) and its profile's rms miss of the
    measured one; and the measured cycles' own spread."""
    import copy

    from ..sim import BatchSim
    from . import fit as F

    meas = trial.cycle_profiles[:, 0]
    out = {
        "file": trial.path.name,
        "measured_cycle_thrust_sd_N": float(meas.std(ddof=1)),
        "kv_damped_Nms_per_rad": kv_damped_Nms,
    }
    kp = params.servo_kp_Nm_per_rad
    damped_q = trial.q_rad + kv_damped_Nms / kp * np.gradient(trial.q_rad, F.PHYSICS_DT_S, axis=0)
    for tag, q, p in (
        ("logged", trial.q_logged_rad, params),
        ("lowpassed", trial.q_rad, params),
        ("damped", damped_q, params.replace(servo_kv_Nms_per_rad=kv_damped_Nms)),
    ):
        tr = copy.copy(trial)
        tr.q_rad = q
        a = F.simulate(p, [tr])[0]["cycles"]
        b = F.simulate(p.replace(big_head_mass_kg=p.big_head_mass_kg + 0.001), [tr])[0]["cycles"]
        out[tag] = {
            "profile_rms_vs_measured_N": F._rms(a.mean(0) - trial.profile),
            "cycle_thrust_sd_N": float(a[:, 0].std(ddof=1)),
            "paired_cycle_thrust_sd_N": float((a[:, 0] - meas).std(ddof=1)) if len(a) == len(meas) else None,
            "profile_change_for_1g_head_N": float(np.abs(a.mean(0) - b.mean(0)).max()),
            "mean_thrust_N": float(a[:, 0].mean()),
        }
    # exact sines at the physics step: the log's own amplitude and lags (from its replayed angles)
    q = trial.q_rad
    t = np.arange(len(q)) * F.PHYSICS_DT_S
    sel = t > t[-1] / 2
    ph = 2 * np.pi * trial.freq_hz * t
    X = np.stack([np.cos(ph), np.sin(ph), np.ones_like(ph)], -1)
    coef, *_ = np.linalg.lstsq(X[sel], q[sel], rcond=None)
    ramp = np.clip((t - F.PRE_ROLL_S) / 1.0, 0, 1)[:, None]
    smooth = ramp * (X[:, :2] @ coef[:2])
    sim = BatchSim(params, "thrust", nsim=1, nthread=1)
    tr = sim.run(len(q), commands=smooth[None])
    lo, hi = trial.window_s
    cyc = F._cycle_profiles(
        trial.t0_s + tr.time_s, tr.mount_force_N[0], lo, trial.freq_hz, int(round((hi - lo) * trial.freq_hz))
    )
    out["exact_sines"] = {
        "cycle_thrust_sd_N": float(cyc[:, 0].std(ddof=1)),
        "cycle_thrust_sd_after_2_cycles_N": float(cyc[2:, 0].std(ddof=1)),
    }
    return out


def periodicity_over(dirs: list[Path], pattern: str = "thrust_sub-carangiform_1.3hz*.mcap") -> dict:
    """:func:`periodicity` on one thrust log of every set (each on its own hidden set), and the medians."""
    from ..params import load_params
    from . import fit as F

    rows = []
    for d in dirs:
        logs = sorted(d.glob(pattern))
        if logs:
            rows.append(
                {"set": d.name, **periodicity(F.load_trial(logs[0]), load_params(d.parent / f"{d.name}.hidden.json"))}
            )
    return _periodicity_medians(rows, pattern)


def _periodicity_medians(rows: list[dict], pattern: str) -> dict:
    """:func:`periodicity`'s rows of every set and their medians per variant."""
    med = {
        tag: float(np.median([r[tag]["cycle_thrust_sd_N"] for r in rows]))
        for tag in ("logged", "lowpassed", "damped", "exact_sines")
    }
    med["measured"] = float(np.median([r["measured_cycle_thrust_sd_N"] for r in rows]))
    paired = {
        tag: float(np.median([r[tag]["paired_cycle_thrust_sd_N"] for r in rows if r[tag]["paired_cycle_thrust_sd_N"]]))
        for tag in ("logged", "lowpassed", "damped")
    }
    head = {
        tag: float(np.median([r[tag]["profile_change_for_1g_head_N"] for r in rows]))
        for tag in ("logged", "lowpassed", "damped")
    }
    miss = {
        tag: float(np.median([r[tag]["profile_rms_vs_measured_N"] for r in rows]))
        for tag in ("logged", "lowpassed", "damped")
    }
    return {
        "pattern": pattern,
        "sets": rows,
        "median_cycle_thrust_sd_N": med,
        "median_paired_cycle_thrust_sd_N": paired,
        "median_profile_change_for_1g_head_N": head,
        "median_profile_rms_vs_measured_N": miss,
        "kv_damped_Nms_per_rad": rows[0]["kv_damped_Nms_per_rad"] if rows else None,
    }


#: the random moves from the truth of :func:`truth_neighbourhood` (bound units, the SD per fitted parameter)
NEIGHBOURHOOD_SCALES = (0.003, 0.01, 0.03)
NEIGHBOURHOOD_DRAWS = 4


def truth_neighbourhood(
    dirs: list[Path],
    config=None,
    scales: tuple = NEIGHBOURHOOD_SCALES,
    draws: int = NEIGHBOURHOOD_DRAWS,
    seed: int = 0,
    family: str = "ebt",
) -> dict:
    """How narrow the truth's minimum is, which sets what reaching its objective asks of the search: on each
    set's fitted logs, the objective at the truth (read from its hidden file) and at ``draws`` random moves
    from it per scale (normal, SD ``scale`` of the bounds in every fitted parameter, cut at the bounds), as
    ratios to the truth's; per scale the median ratio and the share above the reach margin
    (:data:`REACH_MARGIN`) over every set and draw. Seeded; the sets are replayed, not refitted."""
    from tqdm.auto import tqdm

    from ..params import load_params
    from . import fit as F

    config = config or F.FitConfig(family=family)
    rng = np.random.default_rng(seed)
    rows = []
    for d in tqdm(list(dirs), desc="truth's neighbourhood", unit="set"):
        d = Path(d)
        fam, trials, fit_i, _, _, chosen = F._prepare(sorted(d.glob("*.mcap")), config)
        obj = F.Objective(fam, [trials[i] for i in fit_i])
        truth = load_params(d.parent / f"{d.name}.hidden.json")
        z_t = _truth_z(truth, fam)
        rms_t = obj.rms(z_t)
        row = {"set": f"{d.parent.name}/{d.name}", "rms_truth": rms_t}
        for sc in scales:
            ratios = []
            for _ in range(draws):
                z = z_t.copy()
                z[chosen] = np.clip(z[chosen] + rng.normal(0.0, sc, int(chosen.sum())), 0.0, 1.0)
                ratios.append(obj.rms(z) / rms_t)
            row[f"{sc:g}"] = ratios
        rows.append(row)
    out = {"scales": list(scales), "draws": draws, "seed": seed, "reach_margin": REACH_MARGIN, "sets": rows}
    for sc in scales:
        v = np.array([x for r in rows for x in r[f"{sc:g}"]])
        out[f"{sc:g}"] = {
            "median_ratio": float(np.median(v)) if v.size else None,
            "above_margin": int(np.sum(v > 1 + REACH_MARGIN)),
            "n": int(v.size),
        }
    return out


def local_minima(results: list[dict]) -> dict:
    """How many of the sets' local searches stopped by their own rule (a gain below ``ftol``, or no
    damped step lowers the residual: not out of steps) and, of those, how many ended above
    :data:`OTHER_MINIMUM_RATIO` times the best end of their set (in another minimum of the objective),
    in how many sets; the largest such ratio."""
    converged, other, sets_other, worst = 0, 0, 0, 1.0
    for r in results:
        runs = (r.get("search") or {}).get("stage1", {}).get("local") or []
        if not runs:
            continue
        best = min(x["rms"] for x in runs)
        ratios = [x["rms"] / best for x in runs if x["stop"] != "max_iter"]
        n_other = sum(q > OTHER_MINIMUM_RATIO for q in ratios)
        converged, other, sets_other = converged + len(ratios), other + n_other, sets_other + (n_other > 0)
        worst = max([worst, *ratios])
    return {
        "converged": converged,
        "in_another_minimum": other,
        "sets_with_another_minimum": sets_other,
        "largest_ratio": worst,
        "ratio": OTHER_MINIMUM_RATIO,
    }


def summarize(results: list[dict]) -> dict:
    """The study's numbers over the sets: how often the fit reaches the truth's objective, the 95 %
    intervals' coverage of the truth (identifiable parameters, and all), the held-out comparison with
    the unfitted default, and per parameter how often it came out identifiable."""
    ident = [p for r in results for p in r["parameters"] if p["identifiable"]]
    allp = [p for r in results for p in r["parameters"]]
    held = [h for r in results for h in r["held_out"]]
    keys = [p["key"] for p in results[0]["parameters"]] if results else []
    per = {}
    for k in keys:
        rows = [p for r in results for p in r["parameters"] if p["key"] == k]
        idr = [p for p in rows if p["identifiable"]]
        per[k] = {
            "identifiable_sets": len(idr),
            "covered_when_identifiable": sum(p["covers"] for p in idr),
            "median_abs_error_fraction_of_bounds": float(np.median([abs(p["error_fraction_of_bounds"]) for p in rows])),
            "median_abs_error_fraction_when_identifiable": float(
                np.median([abs(p["error_fraction_of_bounds"]) for p in idr])
            )
            if idr
            else None,
        }
    return {
        "sets": len(results),
        "reaches_truth": sum(r["reaches_truth"] for r in results),
        "reach_margin": REACH_MARGIN,
        "rms_fit_over_truth_median": float(np.median([r["rms_fit"] / r["rms_truth"] for r in results])),
        "fit_below_truth": sum(r["rms_fit"] < r["rms_truth"] for r in results),
        "rms_truth_median_N": float(np.median([r["rms_truth"] for r in results])),
        "rms_fit_median_N": float(np.median([r["rms_fit"] for r in results])),
        "rms_default_median_N": float(np.median([r["rms_default"] for r in results])),
        "noise_floor_median_N": float(np.median([r["noise_floor_N"] for r in results])),
        "discrepancy_median_N": float(np.median([r["discrepancy_N"] for r in results])),
        "identifiable": len(ident),
        "coverage_identifiable": float(np.mean([p["covers"] for p in ident])) if ident else None,
        "coverage_identifiable_wilson95": wilson(sum(p["covers"] for p in ident), len(ident)),
        "coverage_identifiable_independent": float(np.mean([bool(p.get("covers_independent")) for p in ident]))
        if ident
        else None,
        "coverage_identifiable_two_level_bootstrap": float(
            np.mean([bool(p.get("covers_two_level_bootstrap")) for p in ident])
        )
        if ident
        else None,
        "replay_error_sd_median_N": float(np.median([r["replay_error_sd_N"] for r in results])),
        "birge_ratio_median": float(np.median([r["birge_ratio"] for r in results])),
        "birge_ratio_above_1": sum(r["birge_ratio"] > 1 for r in results),
        "coverage_all": float(np.mean([p["covers"] for p in allp])) if allp else None,
        "parameters": per,
        "held_out_logs": len(held),
        "held_out_fit_beats_default": sum(h["fit"] < h["default"] for h in held),
        "sets_fit_beats_default_everywhere": sum(r["beats_default"] for r in results),
        "evaluations_median": float(np.median([r["evaluations"] for r in results])),
        "wall_s_median": float(np.median([r["wall_s"] for r in results])),
        "reaches_truth_first_starts": sum(bool(r.get("reaches_truth_first_starts")) for r in results),
        "local_searches_median": float(
            np.median([r["search"]["stage1"].get("local_searches", 0) for r in results if "search" in r])
        )
        if any("search" in r for r in results)
        else None,
        "interval_method": results[0].get("interval_method") if results else None,
        "interval_methods": interval_rates(results),
    }


def interval_rates(results: list[dict]) -> dict:
    """Per interval method of the fit: how many fitted parameters it calls identifiable over the sets, and
    how often its interval then covers the truth (with the rate's Wilson range)."""
    from .fit import INTERVAL_METHODS

    allp = [p for r in results for p in r["parameters"]]
    return {
        m: _rate([p[f"covers_{m}"] for p in allp if p.get(f"identifiable_{m}")])
        for m in INTERVAL_METHODS
        if any(f"identifiable_{m}" in p for p in allp)
    }


def study(
    root: Path = SETS_DIR, n_sets: int | None = None, config=None, out: Path = STUDY_JSON, first: int = 0
) -> dict:
    """Evaluate every recorded set under ``root`` (or ``n_sets`` of them from the ``first``-th) and write the
    study's JSON."""
    from tqdm.auto import tqdm

    from . import fit as F

    dirs = set_dirs(root)[first:][:n_sets]
    if not dirs:
        raise ValueError(f"no recorded set under {root} (record them first: bcfrepl rig fit-study --record)")
    config = config or F.FitConfig()
    results = []
    protocol = {
        "replay_lowpass_hz": F.REPLAY_LOWPASS_HZ,
        "agree_fraction": F.AGREE_FRACTION,
        "n_boot": F.N_BOOT,
        "ci_level": F.CI_LEVEL,
        "identifiable_fraction": F.IDENTIFIABLE_FRACTION,
        "jacobian_step": F.JAC_STEP,
        "ftol": F.FTOL,
        "reach_margin": REACH_MARGIN,
    }
    bar = tqdm(dirs, desc="fit study", unit="set")
    for d in bar:
        results.append(evaluate(d, config))
        bar.set_postfix_str(f"last set {results[-1]['wall_s']:.0f} s")
        rec = Path(root) / "record.json"
        doc = {
            "summary": summarize(results),
            "results": results,
            "config": vars(config),
            "protocol": protocol,
            "root": str(root),
            "record": json.loads(rec.read_text()) if rec.is_file() else None,
        }
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(F._jsonable(doc), indent=1) + "\n")
    doc["periodicity"] = periodicity_over(dirs)
    doc["date"] = time.strftime("%Y-%m-%d")
    Path(out).write_text(json.dumps(F._jsonable(doc), indent=1) + "\n")
    return doc


def merge(
    paths_in: list,
    out: Path = STUDY_JSON,
    root: Path | None = None,
    confirmation: list | None = None,
    validation: list | None = None,
    larger_budget_runs: list | None = None,
    neighbourhood_dirs: list | None = None,
    hop_runs: list | None = None,
) -> dict:
    """One study from several runs over disjoint sets of one recording (run side by side, each under
    the time budget; a run stopped early keeps the sets it finished): their results in set order, the
    rates recomputed over all, the periodicity rows pooled, or measured afresh on every merged set
    recorded under ``root``. The runs must share the fit's configuration, protocol and hidden seed.
    ``confirmation``: runs over a second seed's sets (:func:`confirm`), from which with the first the
    intervals are calibrated; ``validation``: runs over a third seed's sets, fitted after the calibration was
    fixed, on which it is scored (:func:`bcfrepl.rig.fit_calibration.validate`); ``larger_budget_runs``: the
    sets the fit missed refitted with a larger ``max_starts`` (:func:`larger_budgets`: a group per budget);
    ``hop_runs``: those sets refitted with hop rounds after the same search (``--hops``); ``neighbourhood_dirs``:
    recording roots whose every set :func:`truth_neighbourhood` replays (each must be one of the merged
    seeds')."""
    docs = [json.loads(Path(p).read_text()) for p in paths_in]
    keys = [(d.get("config"), d.get("protocol"), (d.get("record") or {}).get("seed")) for d in docs]
    if any(k != keys[0] for k in keys):
        raise ValueError("--merge: the studies differ in their fit's configuration, protocol or hidden seed")
    results = sorted((r for d in docs for r in d["results"]), key=lambda r: r["set"])
    names = [r["set"] for r in results]
    if len(set(names)) != len(names):
        raise ValueError(f"--merge: a set appears twice ({names})")
    doc = {**docs[0], "results": results, "summary": summarize(results), "merged_from": [str(p) for p in paths_in]}
    doc["protocol"] = {k: v for k, v in (doc.get("protocol") or {}).items() if k != "intervals"}  # per result now
    rows = [row for d in docs for row in (d.get("periodicity") or {}).get("sets", [])]
    if root is not None:
        doc["periodicity"] = periodicity_over([d for d in set_dirs(root) if d.name in names])
    elif rows:
        pattern = next(d["periodicity"]["pattern"] for d in docs if d.get("periodicity"))
        doc["periodicity"] = _periodicity_medians(rows, pattern)
    dates = [d["date"] for d in docs if d.get("date")]
    doc["date"] = max(dates) if dates else time.strftime("%Y-%m-%d")
    doc["wall_s_total"] = sum(r["wall_s"] for r in results)
    if confirmation:
        doc["confirmation"] = confirm(docs[0], confirmation)
        both = results + doc["confirmation"]["results"]
        doc["both_seeds"] = {"summary": summarize(both)}
        doc["calibration"] = cross_check(doc, (doc.get("config") or {}).get("family", "ebt"))
    if validation:
        if not confirmation:
            raise ValueError("--validation: needs --confirmation (the calibration it scores)")
        doc["validation"] = confirm(docs[0], validation, "--validation", set(_seed_groups(doc)))
        doc["validation"]["calibrated"] = validate(doc, (doc.get("config") or {}).get("family", "ebt"))
    if larger_budget_runs:
        doc["larger_budgets"] = larger_budgets(doc, larger_budget_runs)
    if hop_runs:
        doc["hops"] = larger_budget(doc, hop_runs, "hops", "--hop-runs")
    if neighbourhood_dirs:
        seeds = set(_seed_groups(doc))
        dirs = []
        for root_n in map(Path, neighbourhood_dirs):
            info = root_n / "record.json"
            seed_n = json.loads(info.read_text()).get("seed") if info.is_file() else None
            if seed_n not in seeds:
                raise ValueError(f"--neighbourhood: {root_n} holds no recording of a merged seed ({sorted(seeds)})")
            dirs += set_dirs(root_n)
        if not dirs:
            raise ValueError("--neighbourhood: no recorded set under the given directories")
        cfg = doc.get("config") or {}
        from .fit import FitConfig

        doc["truth_neighbourhood"] = truth_neighbourhood(dirs, FitConfig(**cfg), family=cfg.get("family", "ebt"))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(doc, indent=1) + "\n")
    return doc


def _seed_groups(doc: dict) -> dict:
    """hidden seed -> its results, over the study, its confirmation and its validation."""
    out = {(doc.get("record") or {}).get("seed"): doc["results"]}
    for k in ("confirmation", "validation"):
        if doc.get(k):
            out[(doc[k].get("record") or {}).get("seed")] = doc[k]["results"]
    return out


def larger_budgets(doc: dict, paths_in: list) -> list:
    """:func:`larger_budget` for each ``max_starts`` the runs were fitted with, smallest first: how the reach
    grows with the budget (runs of 12 and of 24 local searches give two groups)."""
    by: dict = {}
    for p in paths_in:
        by.setdefault((json.loads(Path(p).read_text()).get("config") or {}).get("max_starts"), []).append(p)
    if not all(isinstance(b, int) for b in by):  # (larger_budget says what is wrong)
        return [larger_budget(doc, paths_in)]
    return [larger_budget(doc, by[b]) for b in sorted(by)]


def larger_budget(doc: dict, paths_in: list, field: str = "max_starts", flag: str = "--larger-budget") -> dict:
    """How often the fit reaches the truth's objective with a larger budget of local searches: the runs
    (``bcfrepl rig fit-study --first K --sets 1 --max-starts M``, the study's configuration but for
    ``max_starts``; with ``field="hops"``, ``--hops H``: :func:`bcfrepl.rig.fit_search.hop`'s rounds after
    the same search) refit sets the study's fit missed. A set the default reached is not refitted: the larger
    budget runs the same first searches (the same screen and seed: checked on every refitted set, whose
    first local searches must start from the study's points, scored the same) and keeps the best point
    replayed, so it reaches there too."""
    groups = _seed_groups(doc)
    cfg = {"hops": 0, **(doc.get("config") or {})}  # (a study without hops ran none)
    runs = [json.loads(Path(p).read_text()) for p in paths_in]
    budgets = {(r.get("config") or {}).get(field) for r in runs}
    if len(budgets) != 1 or not all(isinstance(b, int) and b > cfg.get(field, 0) for b in budgets):
        raise ValueError(f"{flag}: the runs must share one {field} above the study's ({budgets})")
    m = budgets.pop()
    refits: dict = {}
    for run in runs:
        if {"hops": 0, **(run.get("config") or {}), field: cfg.get(field)} != cfg:
            raise ValueError(f"{flag}: a run's configuration differs from the study's in more than {field}")
        seed = (run.get("record") or {}).get("seed")
        if seed not in groups:
            raise ValueError(f"{flag}: seed {seed} is none of the study's ({sorted(groups)})")
        base = {r["set"]: r for r in groups[seed]}
        for r in run["results"]:
            # the same screen, scored the same, its points searched in the same order
            first = [x["start_rms"] for x in base[r["set"]]["search"]["stage1"]["local"]]
            again = [x["start_rms"] for x in r["search"]["stage1"]["local"]][: len(first)]
            if again != first:
                raise ValueError(f"{flag}: seed {seed} {r['set']}: its first searches differ from the study's")
            refits[(seed, r["set"])] = r
    seeds = {}
    for seed, res in groups.items():
        missed = [r["set"] for r in res if not r["reaches_truth"]]
        redone = [refits[(seed, n)] for n in missed if (seed, n) in refits]
        seeds[str(seed)] = {
            "sets": len(res),
            "reaches_default": len(res) - len(missed),
            "refitted": len(redone),
            "not_refitted": [n for n in missed if (seed, n) not in refits],
            "reaches": len(res) - len(missed) + sum(r["reaches_truth"] for r in redone),
            "still_missed": {r["set"]: r["rms_fit"] / r["rms_truth"] for r in redone if not r["reaches_truth"]},
        }
    done = list(refits.values())
    return {
        field: m,
        "seeds": seeds,
        "evaluations_median": float(np.median([r["evaluations"] for r in done])) if done else None,
        "wall_s_median": float(np.median([r["wall_s"] for r in done])) if done else None,
        "runs": [str(p) for p in paths_in],
    }


def confirm(base: dict, paths_in: list, label: str = "--confirmation", used_seeds: set | None = None) -> dict:
    """The confirmation of a study on hidden sets of a fresh seed, held out from every choice made on the
    first: its runs (disjoint sets of one recording) joined as :func:`merge` joins them, with the same
    fit configuration and protocol as ``base`` and a seed not in ``used_seeds`` (default: the study's)."""
    docs = [json.loads(Path(p).read_text()) for p in paths_in]
    seeds = {(d.get("record") or {}).get("seed") for d in docs}
    if len(seeds) != 1:
        raise ValueError(f"{label}: its studies differ in their hidden seed")
    used = used_seeds if used_seeds is not None else {(base.get("record") or {}).get("seed")}
    bp = base.get("protocol") or {}

    def same(q):  # the protocol's entries both record agree (a later one may record more)
        return all(q[k] == bp[k] for k in set(q) & set(bp))

    if any(d.get("config") != base.get("config") or not same(d.get("protocol") or {}) for d in docs):
        raise ValueError(f"{label}: its fit's configuration or protocol differs from the study's")
    if seeds & used:
        raise ValueError(f"{label}: needs hidden sets of another seed than the study's")
    results = sorted((r for d in docs for r in d["results"]), key=lambda r: r["set"])
    names = [r["set"] for r in results]
    if len(set(names)) != len(names):
        raise ValueError(f"{label}: a set appears twice ({names})")
    return {
        "record": docs[0].get("record"),
        "protocol": docs[0].get("protocol"),
        "results": results,
        "summary": summarize(results),
        "merged_from": [str(p) for p in paths_in],
    }


def format_summary(doc: dict) -> str:
    """The study as text: one line per set, then the rates over the sets."""
    s = doc["summary"]
    lines = [
        f"{'set':6s} {'rms fit':>8s} {'truth':>8s} {'default':>8s} {'floor':>7s}  identifiable (covered)  "
        "held out: fit / default / truth"
    ]
    for r in doc["results"]:
        idp = [p for p in r["parameters"] if p["identifiable"]]
        held = ", ".join(f"{h['fit']:.3f}/{h['default']:.3f}/{h['truth']:.3f}" for h in r["held_out"])
        lines.append(
            f"{r['set']:6s} {r['rms_fit']:8.3f} {r['rms_truth']:8.3f} {r['rms_default']:8.3f} "
            f"{r['noise_floor_N']:7.3f}  {len(idp)} ({sum(p['covers'] for p in idp)})  {held}"
        )
    cov = s["coverage_identifiable"]
    lines += [
        f"the fit reaches the truth's objective (within {s['reach_margin']:.0%}) "
        f"on {s['reaches_truth']} of {s['sets']} sets",
        f"95 % intervals contain the truth for {cov:.0%} of {s['identifiable']} identifiable parameters"
        if cov is not None
        else "no parameter identifiable",
        f"held out: the fit beats the unfitted default on {s['held_out_fit_beats_default']} "
        f"of {s['held_out_logs']} logs",
    ]
    for m, x in (s.get("interval_methods") or {}).items():
        w = x["wilson95"]
        lines.append(
            f"  {m:20s} identifiable {x['identifiable']:3d}, covered {x['covered']:3d}"
            + (f" = {x['coverage']:.0%} (Wilson {w[0]:.0%} - {w[1]:.0%})" if x["identifiable"] else "")
        )
    return "\n".join(lines)


def write_record_info(root: Path, seed: int, n_sets: int, design: Design = Design()) -> Path:  # noqa: B008
    """What was recorded under ``root``: the hidden sets' seed and count and the trials' design."""
    from dataclasses import asdict

    p = Path(root) / "record.json"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps({"seed": seed, "sets": n_sets, "design": asdict(design)}, indent=1) + "\n")
    return p


def _hops_text() -> str:
    """What a hop round does (:func:`bcfrepl.rig.fit_search.hop`), in the block's words."""
    from .fit_search import HOP_STEPS  # (here: the search's module brings the simulator with it)

    return (
        "from the best end along the Jacobian's sloppiest directions, moves of "
        + " and ".join(f"{x:g}" for x in HOP_STEPS)
        + " of the bounds, local searches from the best moved points; a round that lowers nothing ends them"
    )


def _refit_reach(group: dict) -> tuple[str, list[str]]:
    """A refit group's (:func:`larger_budget`) reach per seed as text, and its still-missed sets."""
    per = "; ".join(
        f"{x['reaches']} of {x['sets']} sets of seed {sd}"
        + (f" ({x['refitted']} refitted)" if x["refitted"] else "")
        + (f", {len(x['not_refitted'])} missed sets not refitted" if x["not_refitted"] else "")
        for sd, x in group["seeds"].items()
    )
    left = [f"seed {sd} {n} ({q:.2f} x)" for sd, x in group["seeds"].items() for n, q in x["still_missed"].items()]
    return per, left


def block(doc: dict) -> str:
    """The study as the markdown block of docs/logs_and_rig.md (``make readme``: scripts/update_readme.py)."""
    s, res = doc["summary"], doc["results"]
    rec = doc.get("record") or {}
    cfg = doc.get("config", {})
    des = rec.get("design") or {}
    conf = doc.get("confirmation")
    c_rec = (conf or {}).get("record") or {}
    both = (doc.get("both_seeds") or {}).get("summary", s)
    seeds = f"seed {rec.get('seed')}" + (f"; and {conf['summary']['sets']} of seed {c_rec.get('seed')}" if conf else "")
    lines = [
        f"{s['sets']} hidden robots drawn uniformly from the `ebt` family's bounds ({seeds}, a fresh seed held out "
        "from every choice below)"
        if conf
        else f"{s['sets']} hidden robots drawn uniformly from the `ebt` family's bounds"
        + (f" (seed {rec['seed']})" if "seed" in rec else ""),
    ]
    lines[0] += (
        ", each recorded on the emulated rig ("
        + (
            f"thrust: {', '.join(des.get('thrust_gaits', []))} at "
            f"{' and '.join(f'{f:g}' for f in des.get('thrust_freqs_hz', []))} Hz, {des.get('thrust_s', 0):g} s; "
            f"free swims held out: {', '.join(f'{g} {f:g} Hz' for g, f in des.get('swims', []))}"
            if des
            else "see record.json"
        )
        + f") and fitted blind (screen {cfg.get('screen')}, starts {cfg.get('starts')} then up to "
        f"{cfg.get('max_starts', cfg.get('starts'))} local searches, max_iter {cfg.get('max_iter')}"
        + (f", then up to {cfg['hops']} hop rounds" if cfg.get("hops") else "")
        + "); "
        f"`bcfrepl rig fit-study`, {doc.get('date', '')}."
    )
    m = s.get("interval_method")
    lines += [
        "",
        "| seed | set | rms fit (N) | the truth's (N) | the default's (N) | noise floor (N) | local searches "
        f"| identifiable by `{m}` (its interval covers the truth) | held out: fit beats the default |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for seed, rr in ((rec.get("seed"), res), (c_rec.get("seed"), (conf or {}).get("results", []))):
        for r in rr:
            idp = [p for p in r["parameters"] if p["identifiable"]]
            beats = sum(h["fit"] < h["default"] for h in r["held_out"])
            lines.append(
                f"| {seed} | {r['set']} | {r['rms_fit']:.3f} | {r['rms_truth']:.3f} | {r['rms_default']:.3f} | "
                f"{r['noise_floor_N']:.3f} | {r.get('search', {}).get('stage1', {}).get('local_searches', '')} | "
                f"{len(idp)} ({sum(p['covers'] for p in idp)}) | {beats} of {len(r['held_out'])} |"
            )
    agree = doc.get("protocol", {}).get("agree_fraction", (conf or {}).get("protocol", {}).get("agree_fraction"))
    agree = float("nan") if agree is None else agree
    per_seed = [(rec.get("seed"), s)] + ([(c_rec.get("seed"), conf["summary"])] if conf else [])
    reach = "; ".join(
        f"{x['reaches_truth']} of {x['sets']} sets of seed {sd}"
        + (
            f" ({x['reaches_truth_first_starts']} after the first {cfg.get('starts')} searches alone)"
            if "reaches_truth_first_starts" in x
            else ""
        )
        for sd, x in per_seed
    )
    lines += [
        "",
        f"The search stops when two local searches, each stopped by its own rule, end within "
        f"{agree:g} of the best end (or after "
        f"{cfg.get('max_starts', cfg.get('starts'))} local searches)"
        + (f", then up to {cfg['hops']} hop rounds ({_hops_text()})" if cfg.get("hops") else "")
        + "; it reaches the truth's own objective (within "
        f"{s['reach_margin']:.0%}) on {reach}, in a median {both.get('local_searches_median') or float('nan'):g} "
        f"local searches, {both['evaluations_median']:.0f} replays and {both['wall_s_median']:.0f} s a set (median rms "
        f"fit / truth {both['rms_fit_over_truth_median']:.2f}; the noise floor's median "
        f"{both['noise_floor_median_N']:.3f} N, the model's error beyond it, from the held-out thrust logs, "
        f"{both['discrepancy_median_N']:.3f} N). On the held-out logs the fit beats the unfitted default on "
        f"{both['held_out_fit_beats_default']} of {both['held_out_logs']} (on every held-out log of "
        f"{both['sets_fit_beats_default_everywhere']} of {both['sets']} sets).",
    ]
    for k, lb in enumerate(doc.get("larger_budgets") or []):
        per, left = _refit_reach(lb)
        lines[-1] += (
            (
                f" With a budget of {lb['max_starts']} local searches (`--max-starts {lb['max_starts']}`; the sets the "
                "default missed refitted, a set it reached reaches again: the same first searches, the best point "
                "kept) the fit reaches it on "
                if k == 0
                else f" With {lb['max_starts']} (`--max-starts {lb['max_starts']}`, the same refits) on "
            )
            + f"{per}, in a median {lb['evaluations_median']:.0f} replays and "
            + f"{lb['wall_s_median']:.0f} s a refitted set"
            + (f"; still missed: {', '.join(left)} (rms fit / truth)." if left else ".")
        )
    hp = doc.get("hops")
    if hp:
        per, left = _refit_reach(hp)
        lines[-1] += (
            f" With up to {hp['hops']} hop rounds (`--hops {hp['hops']}`: {_hops_text()}; the sets the study missed "
            "refitted, the best point kept, so a set it reached reaches again) the fit reaches it on "
            f"{per}, in a median {hp['evaluations_median']:.0f} replays and {hp['wall_s_median']:.0f} s a refitted set"
            + (f"; still missed: {', '.join(left)} (rms fit / truth)." if left else ".")
        )
    lm = local_minima(res + (conf or {}).get("results", []))
    if lm["converged"]:
        lines[-1] += (
            f" The objective has several minima: of the {lm['converged']} local searches that stopped by their own "
            f"rule (not out of steps), {lm['in_another_minimum']} ended above {lm['ratio']:g} times their set's best "
            f"end (up to {lm['largest_ratio']:.1f} times), in {lm['sets_with_another_minimum']} of "
            f"{len(res) + len((conf or {}).get('results', []))} sets; each local search is a draw among them, and "
            "where the fit misses the truth's objective a larger budget of searches (`--max-starts`"
            + (", more `--hops`" if cfg.get("hops") else ", `--hops`")
            + ") may reach it."
        )
    tn = doc.get("truth_neighbourhood")
    if tn:
        per = [tn[f"{sc:g}"] for sc in tn["scales"]]
        lines[-1] += (
            " The truth's own minimum is narrow: random moves from the truth of SD "
            + " / ".join(f"{sc:g}" for sc in tn["scales"])
            + " of the bounds in every fitted parameter score a median "
            + " / ".join(f"{x['median_ratio']:.2f}" for x in per)
            + " times its objective, above the reach margin in "
            + " / ".join(f"{x['above_margin'] / x['n']:.0%}" for x in per)
            + f" of {per[0]['n']} draws each ({len(tn['sets'])} sets, {tn['draws']} draws a set and scale): to reach "
            "the truth's objective within the margin, the search must land within a few thousandths of the bounds "
            "of a minimum at least as deep."
        )
    methods = s.get("interval_methods") or {}
    cols = per_seed + ([("both", both)] if conf else [])
    if methods:
        head = " | ".join(
            ("both seeds" if sd == "both" else f"seed {sd}") + ": identifiable, covered (Wilson 95 %)" for sd, _ in cols
        )
        lines += [
            "",
            "The 95 % intervals of every method the fit computes from a robot's own logs (the one it reports "
            "where no calibration exists, by the principle in "
            f"`bcfrepl/rig/fit.py`'s step 5 chosen before the study scored it: `{m}`), each calling a parameter "
            "identifiable when its interval spans less than "
            f"{doc.get('protocol', {}).get('identifiable_fraction', float('nan')):.0%} of the bounds; how often it "
            "then contains the truth:",
            "",
            f"| interval | {head} |",
            "|---|" + "---|" * len(cols),
        ]

        def cell(x):
            if not x or not x["identifiable"]:
                return "none identifiable"
            w = x["wilson95"]
            return f"{x['identifiable']}, {x['covered']} = {x['coverage']:.0%} ({w[0]:.0%} - {w[1]:.0%})"

        for k in methods:
            lines.append(
                f"| `{k}`{' (uncalibrated default)' if k == m else ''} | "
                + " | ".join(cell((x.get("interval_methods") or {}).get(k)) for _, x in cols)
                + " |"
            )
        if conf and m in (conf["summary"].get("interval_methods") or {}):
            x = conf["summary"]["interval_methods"][m]
            w = x["wilson95"]
            lines += [
                "",
                f"On the fresh seed {c_rec.get('seed')}, the `{m}` intervals contain the truth for "
                + (
                    f"{x['covered']} of {x['identifiable']} identifiable parameters ({x['coverage']:.0%}; the true "
                    f"rate in {w[0]:.0%} - {w[1]:.0%}, Wilson 95 %: "
                    + _verdict(w, "consistent with the stated 95 %", "too wide", "too narrow")
                    + ")."
                    if x["identifiable"]
                    else "none: no parameter identifiable."
                )
                + f" The residuals at the fit exceed the modelled noise on {both['birge_ratio_above_1']} of "
                f"{both['sets']} sets (median Birge ratio {both['birge_ratio_median']:.2f})"
                + (
                    f"; the fit's residual is below the truth's own on {both['fit_below_truth']} of {both['sets']}: "
                    "it absorbs part of the model's error into the parameters, where no scale taken from the "
                    "residuals at the fit sees it; the fit's spread between logs sees only the part of that error "
                    "that differs between them, not the part they share."
                    if both.get("fit_below_truth")
                    else "."
                ),
            ]
    lines += _calibration_lines(doc)
    lines += _validation_lines(doc)
    s = both
    lines += [
        "",
        "| parameter | identifiable in | interval covers the truth when identifiable "
        "| median error (fraction of bounds) |",
        "|---|---|---|---|",
    ]
    for k, p in s["parameters"].items():
        lines.append(
            f"| `{k}` | {p['identifiable_sets']} of {s['sets']} | {p['covered_when_identifiable']} of "
            f"{p['identifiable_sets']} | {p['median_abs_error_fraction_of_bounds']:.2f} |"
        )
    per = doc.get("periodicity")
    if per and "median_paired_cycle_thrust_sd_N" in per:
        m, pr, miss = (
            per["median_cycle_thrust_sd_N"],
            per["median_paired_cycle_thrust_sd_N"],
            per["median_profile_rms_vs_measured_N"],
        )
        lines += [
            "",
            f"Why the mounted thrust is not periodic, and what the replay does about it (one log per set, "
            f"`{per['pattern']}`, replayed on its own hidden set; medians over {len(per['sets'])} sets): the spread "
            f"(SD) of the cycles' mean thrust is {m['measured']:.3f} N in the logs; replayed, "
            f"{m['logged']:.3f} N on the servo path as logged (linear between the servo loop's samples; "
            f"{pr['logged']:.3f} N replayed minus measured, cycle by cycle), {m['lowpassed']:.3f} N on the path "
            f"low-passed at {doc.get('protocol', {}).get('replay_lowpass_hz', float('nan')):g} Hz, as the fit replays "
            f"it ({pr['lowpassed']:.3f} N paired), and {m['exact_sines']:.3f} N under exact sines at every physics "
            f"step. A damped position loop ({per['kv_damped_Nms_per_rad']:g} N m s/rad, led to track without lag) "
            f"would leave {m['damped']:.3f} N, but it is another robot: the truth's profile then misses the "
            f"measured one by {miss['damped']:.3f} N rms (undamped, low-passed: {miss['lowpassed']:.3f} N; as "
            f"logged: {miss['logged']:.3f} N), so the replay keeps the model's undamped servos. 1 g more head "
            f"mass (which the mount hardly sees) moves the replayed profile by up to "
            f"{per['median_profile_change_for_1g_head_N']['logged']:.3f} N as logged, "
            f"{per['median_profile_change_for_1g_head_N']['lowpassed']:.3f} N low-passed: the objective's "
            "roughness that the residuals' scale carries into the intervals.",
        ]
    dt = design_summary(res)
    if dt:
        keys = list(next(iter(dt.values())))
        lines += [
            "",
            "Which trials identify which parameter (median over the sets of the rms residual change per 10 % of the "
            "bounds over the log's noise; >= 1: the log sees it):",
            "",
            "| trial | " + " | ".join(f"`{k}`" for k in keys) + " |",
            "|---|" + "---|" * len(keys),
        ]
        for t, row in dt.items():
            lines.append(f"| {t} | " + " | ".join(f"{row[k]:.1f}" for k in keys) + " |")
        unseen = [k for k in keys if max(row[k] for t, row in dt.items() if t.startswith("thrust")) < 1]
        free = {k: [t for t, row in dt.items() if t.startswith("free") and row[k] >= 1] for k in unseen}
        if unseen:
            lines += [
                "",
                "No thrust trial sees "
                + ", ".join(
                    f"`{k}`" + (f" (the free swims do: {', '.join(free[k])})" if free[k] else " (nor any free swim)")
                    for k in unseen
                )
                + ": to identify "
                + ("it" if len(unseen) == 1 else "them")
                + ", record trials that move "
                + ("it" if len(unseen) == 1 else "them")
                + " above their noise (turns for the head's yaw inertia, which the mount holds), or fit the free "
                "swims that see them.",
            ]
    return "\n".join(lines)


def _coverage_sentence(s: dict) -> str:
    """What the coverage says, against chance (its Wilson interval) and against the earlier intervals."""
    cov, w = s.get("coverage_identifiable"), s.get("coverage_identifiable_wilson95")
    if cov is None or not w:
        return ""
    old = s.get("coverage_identifiable_two_level_bootstrap")
    txt = (
        f" Over {s['identifiable']} parameters a coverage of {cov:.0%} says the true rate lies in "
        f"{w[0]:.0%} - {w[1]:.0%} (Wilson, 95 %): "
        + _verdict(w, "consistent with the stated 95 %", "the intervals are too wide", "the intervals are too narrow")
        + "."
        + f" The intervals' residual SD carries the cycles' noise and the replay's own error (median "
        f"{s['replay_error_sd_median_N']:.3f} N, from the ensemble of paths the logs allow); the residuals at the "
        f"fit exceeded them on {s['birge_ratio_above_1']} of {s['sets']} sets (median Birge ratio "
        f"{s['birge_ratio_median']:.2f}), which then widens them."
        + (
            f" The fit's residual is below the truth's own on {s['fit_below_truth']} of {s['sets']} sets: it "
            "absorbs part of the replay's error into the parameters, an error no draw around the fit reproduces "
            "in full."
            if s.get("fit_below_truth") and w[1] < 0.95
            else ""
        )
    )
    ind = s.get("coverage_identifiable_independent")
    if ind is not None:
        txt += (
            f" Drawn independently per feature with the same SD (not from the ensemble), the intervals cover "
            f"{ind:.0%} of the same parameters"
            + (
                f"; the earlier two-level bootstrap (logs and cycles, the held-out logs' model error) {old:.0%}."
                if old is not None
                else "."
            )
        )
    return txt


def design_summary(results: list[dict]) -> dict:
    """trial (kind gait frequency) -> parameter -> the median over the sets of the design table's value."""
    acc: dict = {}
    for r in results:
        for d in r.get("design", []):
            t = f"{d['kind']} {_gait(d['file'])} {d['freq_hz']:g} Hz"
            for k, v in d["signal_to_noise"].items():
                acc.setdefault(t, {}).setdefault(k, []).append(v)
    return {t: {k: float(np.median(v)) for k, v in row.items()} for t, row in sorted(acc.items())}


def _gait(file: str) -> str:
    parts = file.split("_")
    return parts[1] if len(parts) > 2 else file


def _verdict(w: list, consistent: str, wide: str, narrow: str, level: float = 0.95) -> str:
    """Which of the three a coverage's Wilson range ``w`` says of intervals stated at ``level``."""
    return consistent if w[0] <= level <= w[1] else (wide if w[0] > level else narrow)


def _pct(x: dict) -> str:
    """A coverage rate (:func:`bcfrepl.rig.fit_calibration.rate`) as the block's text."""
    w = x["wilson95"]
    return (
        f"{x['covered']} of {x['n']} ({x['coverage']:.0%}; Wilson 95 % {w[0]:.0%} - {w[1]:.0%})" if x["n"] else "none"
    )


def _calibration_lines(doc: dict) -> list[str]:
    """The block's paragraph on the intervals ``bcfrepl rig fit`` reports: calibrated on the hidden robots
    (:mod:`bcfrepl.rig.fit_calibration`), each seed's sets scored with the other seed's factor."""
    c = doc.get("calibration")
    if not c:
        return []

    per = "; ".join(
        f"seed {sd}'s sets with seed {x['calibrated_by_seed']}'s factor ({x['factor']:.2f}, "
        f"from {x['scores']} scores): "
        f"all {_pct(x['all'])}, identifiable {_pct(x['identifiable'])}"
        for sd, x in c["seeds"].items()
    )
    ha, hi = c["held_out_all"], c["held_out_identifiable"]
    if not ha["n"] or not all(math.isfinite(x["factor"]) for x in c["seeds"].values()):
        return ["", "Too few scores for a calibrated interval (split conformal needs at least 19 per seed)."]
    verdict = _verdict(ha["wilson95"], "consistent with the stated 95 %", "too wide", "too narrow", c["level"])
    return [
        "",
        f"The interval `bcfrepl rig fit` reports (`calibrated`: `bcfrepl/rig/fit_calibration.py`): the `{c['base']}` "
        "interval's half-width times a factor calibrated on these hidden robots by split conformal prediction (the "
        f"ceil((n + 1) x {c['level']:g})-th smallest of the n scores |fit - truth| / half-width of the fitted "
        "parameters with an effect), about the fit, cut at the bounds; valid for any form of the model's error, "
        "for robots exchangeable with the calibration's. Scored here with each seed's factor on the other seed's "
        f"sets (held out from it): {per}. Over both, held out: every parameter with an effect {_pct(ha)}: "
        f"{verdict}; those it calls identifiable {_pct(hi)}; per parameter "
        + ", ".join(f"`{k}` {x['covered']} of {x['n']}" for k, x in (c.get("held_out_per_parameter") or {}).items())
        + f". The factor the fit uses, from all {c['scores']} "
        f"scores: {c['factor']:.2f}. The price is width: few parameters come out identifiable.",
    ]


def _validation_lines(doc: dict) -> list[str]:
    """The block's paragraph on the third seed: the reported intervals scored on robots drawn and fitted
    after their calibration was fixed, the search's reach and the held-out logs there."""
    val = doc.get("validation")
    if not val or not val.get("calibrated"):
        return []
    v, s = val["calibrated"], val["summary"]
    seed = (val.get("record") or {}).get("seed")

    verdict = (
        _verdict(v["all"]["wilson95"], "consistent with the stated 95 %", "too wide", "too narrow", v["level"])
        if v["all"]["n"]
        else "no parameter with an effect"
    )
    return [
        "",
        f"Validation on a third seed ({seed}: {s['sets']} hidden robots drawn, recorded and fitted after the factor "
        f"was fixed, never part of it): the intervals `bcfrepl rig fit` reports (factor {v['factor']:.2f}, from "
        f"seeds {', '.join(str(x) for x in v['calibrated_by_seeds'])}) contain the truth for every parameter with "
        f"an effect {_pct(v['all'])}: {verdict}; those they call identifiable {_pct(v['identifiable'])}; per parameter "
        + ", ".join(f"`{k}` {x['covered']} of {x['n']}" for k, x in v["per_parameter"].items())
        + f". There the fit reaches the truth's objective (within {s['reach_margin']:.0%}) on {s['reaches_truth']} "
        f"of {s['sets']} sets and beats the unfitted default on {s['held_out_fit_beats_default']} of "
        f"{s['held_out_logs']} held-out logs.",
    ]


def block_from_file(path: Path = STUDY_JSON) -> str | None:
    """:func:`block` of the study's JSON, or None when the study has not run here."""
    p = Path(path)
    return block(json.loads(p.read_text())) if p.is_file() else None

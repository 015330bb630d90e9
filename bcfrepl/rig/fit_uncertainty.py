"""The uncertainty of the twin's fit (:mod:`bcfrepl.rig.fit`, step 5): the intervals and the noise floor.

:func:`replay_error` (the replay's own error, from an ensemble of paths the log allows),
:func:`residual_scale` (the residuals' SD per log and feature, with the Birge ratio of the data) and
:func:`parametric_draws` (the parametric bootstrap of the fit, linearised at its optimum) give the
intervals (:func:`_intervals`); :func:`bootstrap` (logs, then cycles, with the model's error of
:func:`discrepancy`) is the earlier two-level bootstrap, kept for comparison;
:func:`noise_floor` (per thrust log, from the cycles' scatter) and :func:`design_table` (which trials
identify which parameter).
"""

from __future__ import annotations

import numpy as np

from .fit_replay import CI_LEVEL, N_FEATURES, PHYSICS_DT_S, _rms, simulate
from .fit_search import Linear


def bootstrap(
    lin: Linear, cols: np.ndarray, n_boot: int, rng, z: np.ndarray | None = None, discrepancy_N: float = 0.0
) -> np.ndarray:
    """Parameter draws (n_boot, len(cols)) in bound units, two levels: each replicate draws the trials
    with replacement, then each drawn trial's cycles (paired: the measured and the simulated cycle
    together), adds to each drawn thrust trial an error of the model drawn once for it (normal, SD
    ``discrepancy_N`` per feature: :func:`discrepancy`), and refits the linear response (bounded
    least squares) around ``z`` (default: the point of ``lin``)."""
    from scipy.optimize import lsq_linear

    z = lin.z if z is None else z
    dz0 = z - lin.z
    sel = [list(lin.free).index(k) for k in cols]
    out = np.empty((n_boot, len(cols)))
    nt = len(lin.C0)
    for b in range(n_boot):
        rs, Js = [], []
        for t in rng.integers(0, nt, nt) if nt > 1 else [0]:
            C0, Jc = lin.C0[t], lin.Jc[t]
            n = len(C0)
            w = rng.multinomial(n, np.full(n, 1.0 / n)) / n if n > 1 else np.ones(1)
            Jw = np.tensordot(w, Jc, axes=1)  # (features, free)
            r = np.tensordot(w, C0, axes=1).ravel() + Jw @ dz0[lin.free]
            if discrepancy_N > 0 and C0.shape[1] == N_FEATURES:
                r = r + rng.normal(0.0, discrepancy_N, r.shape)
            rs.append(r)
            Js.append(Jw[:, sel])
        J, r = np.concatenate(Js), np.concatenate(rs)
        out[b] = z[cols] + lsq_linear(J, -r, bounds=(-z[cols], 1.0 - z[cols])).x
    return out


#: members of the replay-error ensemble (:func:`replay_error`)
N_REPLAY_MEMBERS = 8
#: ... each joins the replayed path's values at the log's sample times, all shifted by one offset drawn
#: uniformly within +- this (half the servo loop's 10 ms period: where the world's kinks fall between
#: the log's samples is not known) ...
REPLAY_JITTER_S = 0.005
#: ... each value dithered uniformly within +- half a position tick (Dynamixel: 4096 per turn) ...
REPLAY_TICK_RAD = 2 * np.pi / 4096
#: ... and each fitted parameter moved uniformly within +- this fraction of its bounds (far below any
#: interval the fit calls identifiable, at the scale on which the replayed force is rough)
REPLAY_PARAM_JITTER = 0.005


def _kinked(tr, rng):
    """A path the world may have seen, consistent with the log: the replayed (low-passed) path taken at
    the log's sample times shifted by one common offset and dithered by the ticks, joined by straight
    lines (the world joins the servos' samples so: its kinks fall there)."""
    import copy

    grid = tr.t0_s + PHYSICS_DT_S * np.arange(len(tr.q_rad))
    ts = tr.t_samples_s + rng.uniform(-REPLAY_JITTER_S, REPLAY_JITTER_S)
    qs = np.stack([np.interp(ts, grid, tr.q_rad[:, i]) for i in range(tr.q_rad.shape[1])], -1)
    qs = qs + rng.uniform(-0.5, 0.5, qs.shape) * REPLAY_TICK_RAD
    qg = np.stack([np.interp(grid, ts, qs[:, i]) for i in range(qs.shape[1])], -1)
    qg[grid < ts[0]] = 0.0
    out = copy.copy(tr)
    out.q_rad = qg
    return out


def replay_error(fam, z: np.ndarray, trials: list, rng, lin: Linear | None = None, n_members: int = N_REPLAY_MEMBERS):
    """The replay's own error per thrust log and feature (N, SD): what the log does not say about the path
    the world's servos took (the kinks' places, the ticks: :func:`_kinked`) and where within
    :data:`REPLAY_PARAM_JITTER` of its bounds each parameter is (a scale no search resolves, on which
    the undamped model's force is rough) both move the replayed profile. Measured as the spread over
    :data:`N_REPLAY_MEMBERS` replays, each on such a path at such a point, of the profile minus the
    replay at ``z`` on the low-passed path, less the linear response to the point's step (``lin``'s
    Jacobian, so the smooth part of the step does not count). Also their mean (a bias, reported)."""
    th = [k for k, tr in enumerate(trials) if tr.kind == "thrust" and tr.t_samples_s is not None]
    if not th:
        return {"sd_N": {}, "mean_N": {}, "members": 0}
    x = lambda zz: fam.apply(fam.lower + np.clip(zz, 0.0, 1.0) * (fam.upper - fam.lower))  # noqa: E731
    base = simulate(x(z), [trials[k] for k in th])
    D = []
    for _ in range(n_members):
        dz = np.zeros_like(z)
        if lin is not None:
            dz[lin.free] = rng.uniform(-REPLAY_PARAM_JITTER, REPLAY_PARAM_JITTER, len(lin.free))
            dz = np.clip(z + dz, 0.0, 1.0) - z
        sims = simulate(x(z + dz), [_kinked(trials[k], rng) for k in th])
        row = []
        for j, (sm, b) in enumerate(zip(sims, base)):
            if "profile" not in sm or "profile" not in b:
                row.append(None)
                continue
            d = sm["profile"] - b["profile"]
            if lin is not None:
                d = d - lin.Jc[th[j]].mean(axis=0) @ dz[lin.free]
            row.append(d)
        D.append(row)
    sd, mean, dev = {}, {}, {}
    for j, k in enumerate(th):
        rows = [d[j] for d in D if d[j] is not None]
        if len(rows) > 1:
            sd[k], mean[k] = np.std(rows, axis=0, ddof=1), np.mean(rows, axis=0)
            dev[k] = np.asarray(rows) - mean[k]  # (members, features): each member's error, centred
    return {"sd_N": sd, "mean_N": mean, "deviations_N": dev, "members": n_members}


def residual_scale(lin: Linear, trials: list, n_params: int, replay_sd: dict | None = None) -> dict:
    """The residuals' SD per fitted log and feature (N): the cycles' standard error of the log's mean
    feature (the noise floor) and the replay's own error (:func:`replay_error`) in quadrature, times
    the Birge ratio when the residuals at the fit exceed them: s = sqrt(max(1, sum((r / sd)^2) / (N -
    p))) (N residuals, p fitted parameters): what the residuals show beyond the modelled scale (the
    model's error) is carried, never less. A free log's scaled residuals have SD 1 before the ratio."""
    replay_sd = replay_sd or {}
    sds, rs, floors = [], [], []
    for k, (tr, c) in enumerate(zip(trials, lin.C0)):
        r = c.mean(axis=0)
        if tr.kind == "thrust":
            se2 = c.var(axis=0, ddof=1) / len(c) if len(c) > 1 else np.zeros(len(r))
            sd = np.sqrt(se2 + np.square(replay_sd.get(k, np.zeros(len(r)))))
        else:
            se2 = np.ones(len(r))
            sd = np.ones(len(r))
        sds.append(np.maximum(sd, 1e-6))
        floors.append(np.sqrt(se2))
        rs.append(r)
    r, sd = np.concatenate(rs), np.concatenate(sds)
    dof = max(1, len(r) - n_params)
    chi2 = float(np.sum((r / sd) ** 2))
    birge = float(np.sqrt(max(1.0, chi2 / dof)))
    return {
        "sd_N": [(x * birge).tolist() for x in sds],
        "floor_sd_N": [x.tolist() for x in floors],
        "birge_ratio": birge,
        "chi2_per_dof": chi2 / dof,
        "modelled_sd_rms_N": _rms(sd),
        "residual_rms_N": _rms(r),
    }


def parametric_draws(
    lin: Linear,
    cols: np.ndarray,
    n_boot: int,
    rng,
    sd: list,
    deviations: dict | None = None,
    floor_sd: list | None = None,
    birge: float = 1.0,
) -> np.ndarray:
    """Parameter draws (n_boot, len(cols)) in bound units: the parametric bootstrap of the fit, linearised
    at its optimum. Each replicate is the fitted model plus a residual drawn afresh for every fitted
    log, refitted as the fit does (unweighted bounded least squares) on the residuals' linear response
    at the optimum (:func:`bcfrepl.rig.fit_search.linearise`). Independent: normal per feature, SD
    ``sd`` of that log and feature (:func:`residual_scale`). Structured (``deviations``: per log, the
    replay-error ensemble's centred members, :func:`replay_error`): one member of the log's ensemble
    drawn at random, with a random sign, plus the cycles' noise (normal, ``floor_sd``), both times the
    Birge ratio; the replay's error then keeps its shape across the features (it moves them together,
    partly along the parameters' own directions, which independent draws would not)."""
    from scipy.optimize import lsq_linear

    z = lin.z
    sel = [list(lin.free).index(k) for k in cols]
    J = lin.J[:, sel]
    out = np.empty((n_boot, len(cols)))
    for b in range(n_boot):
        e = []
        for k, s in enumerate(sd):
            dev = None if deviations is None else deviations.get(k)
            if dev is None or floor_sd is None:
                e.append(rng.normal(0.0, np.asarray(s, float)))
            else:
                m = dev[rng.integers(len(dev))] * rng.choice((-1.0, 1.0))
                e.append(birge * (m + rng.normal(0.0, np.asarray(floor_sd[k], float))))
        out[b] = z[cols] + lsq_linear(J, -np.concatenate(e), bounds=(-z[cols], 1.0 - z[cols])).x
    return out


def discrepancy(lin_all: Linear, trials: list, fit_i: list, held_i: list, n_params: int) -> dict:
    """The model's error beyond the noise (N per feature): what a replay misses that more cycles would
    not average out. From the held-out thrust logs' residuals at the fit, sqrt(max(0, mean square -
    their noise floor squared)); without one, from the fitted thrust logs' residuals over their degrees
    of freedom (a fit absorbs part of its own logs' error: the held-out estimate is the honest one)."""
    held = [i for i in held_i if trials[i].kind == "thrust"]
    use = held or [i for i in fit_i if trials[i].kind == "thrust"]
    if not use:
        return {"N": 0.0, "from": "no thrust log"}
    r = np.concatenate([lin_all.C0[i].mean(axis=0) for i in use])
    dof = len(r) if held else max(1, len(r) - n_params)
    floor = noise_floor([lin_all.C0[i] for i in use], [trials[i] for i in use])["rms_N"]
    ms = float(np.sum(r**2) / dof)
    return {
        "N": float(np.sqrt(max(0.0, ms - floor**2))),
        "from": "held-out thrust logs" if held else "fitted thrust logs",
        "residual_rms_N": float(np.sqrt(ms)),
        "noise_floor_N": floor,
    }


def noise_floor(C: list, trials: list) -> dict:
    """Per thrust trial: the standard error of its mean residual features from the cycle-to-cycle scatter
    (N, rms over the features) and the measured per-cycle mean thrust's SD; and their rms over the trials."""
    rows = {}
    for c, tr in zip(C, trials):
        if tr.kind == "thrust" and len(c) > 1:
            se = c.std(axis=0, ddof=1) / np.sqrt(len(c))
            rows[tr.path.name] = {
                "se_rms_N": _rms(se),
                "cycle_thrust_sd_N": float(tr.cycle_profiles[:, 0].std(ddof=1)),
                "cycles": len(c),
            }
    floor = _rms([r["se_rms_N"] for r in rows.values()]) if rows else float("nan")
    return {"rms_N": floor, "trials": rows}


def design_table(lin: Linear, trials: list, floors: dict, names: list) -> list[dict]:
    """Which trial identifies which parameter: per trial and free parameter, the rms change of its
    residuals for 10 % of the parameter's bounds over the trial's noise (its standard error; for a free
    log, 1 scaled unit). At or above 1: the trial sees that change above its noise."""
    rows = []
    for tr, Jc in zip(trials, lin.Jc):
        J = Jc.mean(axis=0)
        noise = floors["trials"].get(tr.path.name, {}).get("se_rms_N", 1.0) if tr.kind == "thrust" else 1.0
        sn = {names[k]: float(0.1 * np.sqrt(np.mean(J[:, j] ** 2)) / max(noise, 1e-9)) for j, k in enumerate(lin.free)}
        rows.append(
            {"file": tr.path.name, "kind": tr.kind, "trial": tr.trial, "freq_hz": tr.freq_hz, "signal_to_noise": sn}
        )
    return rows


def _intervals(draws: np.ndarray) -> np.ndarray:
    a = (1.0 - CI_LEVEL) / 2
    return np.quantile(draws, [a, 1.0 - a], axis=0).T  # (k, 2)


def cluster_jackknife(lin: Linear, cols: np.ndarray) -> dict:
    """The delete-one-log jackknife of the fit, linearised at its optimum: for each fitted log g, the fit
    refitted (unweighted bounded least squares, as the fit) on the other logs' residuals' linear response
    at the optimum (``lin``: the Jacobian taken there, every log's own rows); and the same refit on every
    log (the centre the deviations are taken from: on a rough objective the fit's point need not be the
    linear model's minimum). Returns the refits (``loo``, (G, len(cols)), bound units), the centre and G."""
    from scipy.optimize import lsq_linear

    z = lin.z
    sel = [list(lin.free).index(k) for k in cols]
    rs = [c.mean(axis=0).ravel() for c in lin.C0]
    Js = [j.mean(axis=0)[:, sel] for j in lin.Jc]
    bounds = (-z[cols], 1.0 - z[cols])

    def refit(idx):
        return (
            z[cols]
            + lsq_linear(np.concatenate([Js[i] for i in idx]), -np.concatenate([rs[i] for i in idx]), bounds=bounds).x
        )

    G = len(rs)
    centre = refit(range(G))
    loo = np.array([refit([i for i in range(G) if i != g]) for g in range(G)]) if G > 1 else np.empty((0, len(cols)))
    return {"loo": loo, "centre": centre, "G": G}


def jackknife_intervals(z_cols: np.ndarray, jk: dict, level: float = CI_LEVEL) -> np.ndarray:
    """The cluster-robust interval with the logs as clusters, in its delete-one-cluster jackknife form
    (CR3 / CV3): the variance (G - 1) / G * sum_g (theta_-g - theta)^2 (``theta``: the refit on every log,
    :func:`cluster_jackknife`), the interval the fit's value +- t quantile with G - 1 degrees of freedom
    times its square root, clipped to the bounds. (k, 2) in bound units; the bounds when G < 3."""
    from scipy.stats import t as student_t

    G = jk["G"]
    if G < 3:
        return np.tile([0.0, 1.0], (len(z_cols), 1))
    v = (G - 1) / G * np.sum((jk["loo"] - jk["centre"]) ** 2, axis=0)
    half = student_t.ppf(1 - (1 - level) / 2, G - 1) * np.sqrt(v)
    return np.clip(np.stack([z_cols - half, z_cols + half], -1), 0.0, 1.0)


def jackknife_inflation(draws: np.ndarray, jk: dict) -> float:
    """How much more the fit moves between logs than the parametric bootstrap says it should: the
    jackknife's deviations measured in the bootstrap's own covariance, (G - 1) / G * sum_g d_g' S^+ d_g over
    the covariance's rank (1 when the two agree). It pools the parameters, so it is steadier than any one
    parameter's ratio (G - 1 degrees of freedom each)."""
    G = jk["G"]
    if G < 3:
        return 1.0
    S = np.atleast_2d(np.cov(draws, rowvar=False))
    w, V = np.linalg.eigh(S)
    keep = w > 1e-12 * max(w.max(), 1e-30)
    if not keep.any():
        return 1.0
    d = (jk["loo"] - jk["centre"]) @ V[:, keep]
    return float((G - 1) / G * np.sum(d**2 / w[keep]) / keep.sum())


def inflated_intervals(z_cols: np.ndarray, iv: np.ndarray, kappa: float) -> np.ndarray:
    """The parametric bootstrap's intervals ``iv`` widened about the fit by sqrt(max(1, ``kappa``))
    (:func:`jackknife_inflation`): the bootstrap's shape (the replay error's structure, the bounds), the
    between-log scale of the jackknife where that is the larger. Clipped to the bounds."""
    s = np.sqrt(max(1.0, kappa))
    return np.clip(z_cols[:, None] + s * (iv - z_cols[:, None]), 0.0, 1.0)


def profile_intervals(
    lin: Linear, cols: np.ndarray, sd: list, level: float = CI_LEVEL, n_grid: int = 101
) -> np.ndarray:
    """The profile-likelihood interval on the linearised model: per parameter, the values (a grid of
    ``n_grid`` over its bounds) at which the weighted chi^2 (residuals over ``sd``, per log and feature:
    :func:`residual_scale`'s, the Birge ratio in it), minimised over the other parameters within their
    bounds, lies within the chi^2 quantile (1 degree of freedom) of its minimum. (k, 2) in bound units."""
    from scipy.optimize import lsq_linear
    from scipy.stats import chi2

    z = lin.z
    sel = [list(lin.free).index(k) for k in cols]
    w = 1.0 / np.concatenate([np.asarray(s, float) for s in sd])
    J = lin.J[:, sel] * w[:, None]
    r = lin.r0 * w
    thr = chi2.ppf(level, 1)
    grid = np.linspace(0.0, 1.0, n_grid)
    out = np.empty((len(cols), 2))
    for j in range(len(cols)):
        others = [i for i in range(len(cols)) if i != j]
        lo_b, hi_b = -z[cols][others], 1.0 - z[cols][others]
        prof = []
        for g in grid:
            rr = r + J[:, j] * (g - z[cols][j])
            if others:
                res = lsq_linear(J[:, others], -rr, bounds=(lo_b, hi_b))
                prof.append(float(np.sum((rr + J[:, others] @ res.x) ** 2)))
            else:
                prof.append(float(np.sum(rr**2)))
        prof = np.asarray(prof)
        inside = grid[prof <= prof.min() + thr]
        out[j] = [inside.min(), inside.max()]
    return out


def interval_methods(
    lin: Linear, cols: np.ndarray, scale: dict, deviations: dict, discrepancy_N: float, rng, n_boot: int
) -> tuple[dict, dict, float]:
    """Every interval of the fit (:data:`bcfrepl.rig.fit.INTERVAL_METHODS`), (k, 2) each in bound units,
    from the linear response at the fit (``lin``: the fitted logs), the residuals' scale
    (:func:`residual_scale`), the replay-error ensemble's deviations (:func:`replay_error`) and the
    model's error of :func:`discrepancy`; also the jackknife's refits and its inflation over the
    parametric bootstrap."""
    z = lin.z
    draws = parametric_draws(
        lin, cols, n_boot, rng, scale["sd_N"], deviations, scale["floor_sd_N"], scale["birge_ratio"]
    )
    ivs = {"parametric": _intervals(draws)}
    ivs["independent"] = _intervals(parametric_draws(lin, cols, n_boot, rng, scale["sd_N"]))
    ivs["two_level_bootstrap"] = _intervals(bootstrap(lin, cols, n_boot, rng, discrepancy_N=discrepancy_N))
    jk = cluster_jackknife(lin, cols)
    ivs["jackknife"] = jackknife_intervals(z[cols], jk)
    kappa = jackknife_inflation(draws, jk)
    ivs["combined"] = inflated_intervals(z[cols], ivs["parametric"], kappa)
    ivs["profile"] = profile_intervals(lin, cols, scale["sd_N"])
    return ivs, jk, kappa

"""The uncertainty of the twin's fit (:mod:`bcfrepl.rig.fit`, step 5): the two-level bootstrap and the noise floor.

:func:`bootstrap` (logs, then cycles, with the model's error of :func:`discrepancy`), :func:`_intervals`,
:func:`noise_floor` (per thrust log, from the cycles' scatter) and :func:`design_table` (which trials
identify which parameter).
"""

from __future__ import annotations

import numpy as np

from .fit_replay import CI_LEVEL, N_FEATURES, _rms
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

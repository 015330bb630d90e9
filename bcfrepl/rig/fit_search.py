"""The search of the twin's fit (:mod:`bcfrepl.rig.fit`, step 4): bounded Levenberg-Marquardt from a Sobol screen.

:func:`linearise` (forward differences, :class:`Linear`), :func:`local_search` (damped bounded steps with
Broyden's update), :func:`global_search` (the screen, then local searches from its best points) and
:func:`hop` (from the best end along the sloppiest directions, where a lower minimum often lies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fit_replay import AGREE_FRACTION, FTOL, JAC_STEP, FitConfig, Objective, _rms


@dataclass
class Linear:
    """The residuals' linear response around one point: per trial, the cycle residuals there (``C0``)
    and their derivatives by each free parameter of ``free`` (``Jc``: (cycles, features, len(free)))."""

    z: np.ndarray
    free: np.ndarray  #: the indices of the parameters it is taken over
    C0: list
    Jc: list

    @property
    def r0(self) -> np.ndarray:
        return np.concatenate([c.mean(axis=0).ravel() for c in self.C0])

    @property
    def J(self) -> np.ndarray:
        return np.concatenate([j.mean(axis=0) for j in self.Jc], axis=0)

    def subset(self, trials_idx: list[int]) -> Linear:
        return Linear(self.z, self.free, [self.C0[i] for i in trials_idx], [self.Jc[i] for i in trials_idx])


def linearise(obj: Objective, z: np.ndarray, free, step: float = JAC_STEP) -> Linear:
    """Forward differences of ``step`` (bound units, towards the inside of the bounds) per free parameter."""
    free = np.asarray(free, int)
    C0 = obj.cycles(z)
    cols = []
    for k in free:
        h = step if z[k] + step <= 1.0 else -step
        zk = z.copy()
        zk[k] += h
        cols.append([(c - c0) / h for c, c0 in zip(obj.cycles(zk), C0)])
    Jc = [np.stack([cols[j][t] for j in range(len(free))], axis=-1) for t in range(len(C0))]
    return Linear(z.copy(), free, C0, Jc)


def _bounded_step(J, r, z_free, lam: float) -> np.ndarray:
    """The damped Gauss-Newton step (Marquardt's scaling) that keeps z in [0, 1]."""
    from scipy.optimize import lsq_linear

    d = np.sqrt(np.maximum(np.sum(J**2, axis=0), 1e-12))
    A = np.vstack([J, np.sqrt(lam) * np.diag(d)])
    b = np.concatenate([-r, np.zeros(len(d))])
    return lsq_linear(A, b, bounds=(-z_free, 1.0 - z_free)).x


def local_search(obj: Objective, z0: np.ndarray, mask: np.ndarray, max_iter: int) -> dict:
    """Levenberg-Marquardt in bound units from ``z0`` over the parameters of ``mask``: its Jacobian by
    :func:`linearise`, then Broyden's rank-one update after every trial step (one replay a step), taken
    afresh when a step fails on an updated one. Stops after ``max_iter`` trial steps, when an accepted
    step lowers the rms residual by less than :data:`FTOL` of it on a fresh Jacobian, or when no
    damped step lowers it."""
    free = np.nonzero(mask)[0]
    z, r = z0.copy(), obj(z0)
    cost = start = _rms(r)
    J, fresh = linearise(obj, z, free).J, True
    lam, reason, it = 1e-2, "max_iter", 0
    while it < max_iter:
        it += 1
        zt = z.copy()
        zt[free] = np.clip(z[free] + _bounded_step(J, r, z[free], lam), 0.0, 1.0)
        rt = obj(zt)
        ct, step = _rms(rt), zt[free] - z[free]
        # whether this step was taken on a fresh Jacobian decides what a small gain or a failure means
        # (Broyden's update below makes the Jacobian not fresh)
        was_fresh, J_step = fresh, J
        if step @ step > 0:
            J = J + np.outer(rt - r - J @ step, step) / (step @ step)  # Broyden's update
            fresh = False
        if ct < cost:
            gain = (cost - ct) / cost
            z, r, cost, lam = zt, rt, ct, max(lam / 3.0, 1e-4)
            if gain < FTOL:
                if was_fresh:
                    reason = f"gain below {FTOL:g}"
                    break
                J, fresh = linearise(obj, z, free).J, True  # confirm on a fresh Jacobian before stopping
        elif not was_fresh:
            J, fresh = linearise(obj, z, free).J, True  # failed on an updated Jacobian: take it afresh
        else:
            J, fresh = J_step, True  # failed on a fresh one (still the one at z): damp more
            lam *= 5.0
            if lam > 1e4:
                reason = "no damped step lowers the residual"
                break
    return {"z": z, "rms": cost, "start_rms": start, "iterations": it, "stop": reason}


def global_search(obj: Objective, z_start: np.ndarray, mask: np.ndarray, config: FitConfig) -> dict:
    """The screen (the start and ``config.screen`` scrambled Sobol points over the bounds of ``mask``'s
    parameters), then :func:`local_search` from the ``config.starts`` best of them, then, one at a time,
    either on from the best end when its search ran out of steps (``max_iter``) before its own stop, or
    from the next-best screen point, until the best end has been reached twice: two local searches from
    different points of the screen, both stopped by their own rule (not out of steps), end within
    :data:`~bcfrepl.rig.fit_replay.AGREE_FRACTION` of the best end's rms (a declared stopping rule that
    needs no truth), or ``config.max_starts`` local searches (continuations counted) have run. The best
    point replayed (a search's end, or any point it replayed on the way) wins, after ``config.hops`` rounds
    of :func:`hop` from the best end. What the first ``config.starts`` searches alone
    reached is kept (``after_first_starts_rms``)."""
    from scipy.stats import qmc

    pts = [z_start.copy()]
    if config.screen > 0 and mask.any():
        u = qmc.Sobol(int(mask.sum()), scramble=True, seed=config.seed).random(config.screen)
        for row in u:
            z = z_start.copy()
            z[mask] = row
            pts.append(z)
    scored = sorted(((obj.rms(z), i, z) for i, z in enumerate(pts)), key=lambda t: t[0])
    n_first = max(1, config.starts)
    n_max = max(n_first, getattr(config, "max_starts", n_first))
    runs, first_rms, stop, k_next, n_runs = [], None, "budget of local searches spent", 0, 0

    def converged(r):
        return r["stop"] != "max_iter"

    while n_runs < n_max:
        best = min(runs, key=lambda r: r["rms"]) if len(runs) >= n_first else None
        if best is not None and not converged(best):
            # the best search ran out of steps before its own stop: go on from its end
            more = local_search(obj, best["z"], mask, config.max_iter)
            best.update(
                z=more["z"], rms=more["rms"], stop=more["stop"], iterations=best["iterations"] + more["iterations"]
            )
            best["continued"] = best.get("continued", 0) + 1
        elif k_next < len(scored):
            runs.append(local_search(obj, scored[k_next][2], mask, config.max_iter))
            k_next += 1
        else:
            stop = "every screen point searched"
            break
        n_runs += 1
        if len(runs) == n_first and first_rms is None:
            first_rms = min(min(r["rms"] for r in runs), getattr(obj, "best", (np.inf, None))[0])
        if len(runs) >= n_first:
            best = min(runs, key=lambda r: r["rms"])
            agree = [r for r in runs if converged(r) and r["rms"] <= best["rms"] * (1 + AGREE_FRACTION)]
            if converged(best) and len(agree) >= 2:
                stop = f"the best end reached twice (within {AGREE_FRACTION:g}), both searches converged"
                break
    if first_rms is None:  # fewer screen points than starts
        first_rms = min(min(r["rms"] for r in runs), getattr(obj, "best", (np.inf, None))[0])
    best = min(runs, key=lambda r: r["rms"])
    z_best, rms_best = best["z"], best["rms"]
    n_hops, hops = getattr(config, "hops", 0), []
    if n_hops > 0:
        z_best, rms_best, hops = hop(obj, z_best, rms_best, mask, config)
    # the best point replayed anywhere (a Jacobian's probe included) wins: on a rough objective a
    # probe can score below the end of every local search
    if getattr(obj, "best", (np.inf, None))[0] < rms_best:
        rms_best, z_best = obj.best[0], obj.best[1].copy()
    return {
        "z": z_best,
        "rms": rms_best,
        "local_best_rms": best["rms"],
        "after_first_starts_rms": float(first_rms),
        "starts_run": len(runs),
        "local_searches": n_runs,
        "stop": stop,
        "screen_best_rms": float(scored[0][0]),
        "screen_start_rms": float(next(c for c, i, _ in scored if i == 0)),
        "local": [{k: v for k, v in r.items() if k != "z"} for r in runs],
        **({"hops": hops} if n_hops > 0 else {}),
    }


#: :func:`hop`'s moves: along this many of the sloppiest directions, by these steps (bound units) each way,
#: and local searches from this many of the best moved points
HOP_DIRECTIONS = 2
HOP_STEPS = (0.2, 0.5)
HOP_SEARCHES = 2


def hop(obj: Objective, z: np.ndarray, rms: float, mask: np.ndarray, config: FitConfig) -> tuple:
    """Up to ``config.hops`` rounds from the best end ``z`` (its rms ``rms``): the Jacobian there (a fresh
    one), its :data:`HOP_DIRECTIONS` sloppiest directions with an effect (the right singular vectors of the
    smallest singular values above 1e-6 of the largest: the valleys along which the objective changes least,
    where the multi-start's ends differ most), moves of :data:`HOP_STEPS` along each both ways (cut at the
    bounds), and :func:`local_search` from the :data:`HOP_SEARCHES` best moved points that changed the
    objective; the lowest end becomes the next round's start. Stops after a round that lowers nothing.
    Returns (z, rms, one row per round)."""
    free = np.nonzero(mask)[0]
    rows = []
    for _ in range(int(config.hops)):
        J = linearise(obj, z, free).J
        _, sv, Vt = np.linalg.svd(J, full_matrices=False)
        live = [v for s_i, v in zip(sv, Vt) if s_i > 1e-6 * sv[0]]
        moved = []
        for v in live[::-1][:HOP_DIRECTIONS]:
            for step in HOP_STEPS:
                for sign in (1.0, -1.0):
                    zc = z.copy()
                    zc[free] = np.clip(z[free] + sign * step * v, 0.0, 1.0)
                    c = obj.rms(zc)
                    if abs(c - rms) > 1e-12 * rms:  # (a move cut back to z by the bounds changes nothing)
                        moved.append((c, zc))
        moved.sort(key=lambda t: t[0])
        start, ends = rms, []
        for _, zc in moved[:HOP_SEARCHES]:
            r = local_search(obj, zc, mask, config.max_iter)
            ends.append(r["rms"])
            if r["rms"] < rms:
                z, rms = r["z"], r["rms"]
        rows.append({"start_rms": start, "ends_rms": ends, "rms": rms})
        if rms >= start:
            break
    return z, rms, rows

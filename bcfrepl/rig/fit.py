"""The twin fitted to a lab's own trial logs: ``bcfrepl rig fit LOGS... [--family ebt] [--out NAME]``.

The model-selection study (:mod:`bcfrepl.selection`) fits the paper's numbers; this module fits the
same declared free parameters (a family of :data:`bcfrepl.selection.FAMILIES`, with its bounds and
reasons) to what a rig recorded: the mount-force profiles of thrust trials at several lags and
frequencies and, where asked, the free-swimming speed and turning rate from motion capture.

The protocol:

1. **Replay, not re-simulate the servos.** Each log's joint angles as the servos reached them
   (``measured_rad``; the goal written where the servos report nothing back) drive the model's
   joints, from the straight pose at rest before the trial's start, on the mount or free
   (:class:`bcfrepl.sim.BatchSim` with ``commands``). What is fitted is then the body and the
   fluid, not the servo model.
2. **What is compared.** Thrust logs: the force over a tail-beat cycle, Fx and Fy, as their means
   and the amplitudes of their first :data:`N_HARMONICS` harmonics of the tail beat (N;
   :func:`_cycle_profiles`), averaged over the analysed cycles (the window of
   :func:`bcfrepl.rig.analyze.summarize`: all whole cycles but the first two). Free logs
   (only when fitted): the forward speed and the yaw rate over the same window, scaled by
   :data:`SPEED_SCALE_CM_S` and :data:`YAW_SCALE_DEG_S`; these are not smooth in the parameters
   (a free swimmer's yaw wanders), and a finite-difference fit that includes them may not move.
3. **The split.** ``held_out='auto'``: when there are thrust logs, every free-swimming log is
   held out (the fit sees thrust alone) and, with four or more thrust logs, every fourth one
   as well; else every third log. ``'every:K'``: every K-th log of each kind (sorted by name).
   The held-out logs are only predicted and scored.
4. **The fit** (:func:`global_search`), in coordinates scaled to the bounds: the start (the default
   set's values where it is of the family) and ``screen`` scrambled Sobol points over the bounds
   are scored, then a Levenberg-Marquardt search (bounded steps, :func:`local_search`) runs from the
   ``starts`` best of them, each stopping after ``max_iter`` trial steps, when an accepted step
   lowers the rms residual by less than :data:`FTOL` of it, or when no damped step lowers it; the
   best end wins. Its Jacobian takes forward differences of :data:`JAC_STEP` of the bounds, then
   Broyden's update after each step (taken afresh when a step fails).
   **Why so wide a step, and why the screen:** the replayed force is not periodic under a periodic
   command. The model's position servos (``servo_kv_Nms_per_rad`` 0 in the default set: no
   damping in the position loop) ring at the joint's natural frequency (the servo stiffness over
   the armature) at every kink of the replayed angles (samples at the servo loop's rate, linearly
   interpolated), and the ringing's share of each cycle's mean force varies from cycle to cycle;
   with tiny finite-difference steps the objective looks rough and a local fit stops on noise.
   :func:`bcfrepl.rig.fit_study.periodicity` measures it on a log: the cycle-to-cycle spread of
   the mean thrust with the servos as they are, with a damped position loop, and under exact
   sines (no kinks). The fit itself averages it: the features are means over every analysed
   cycle, every candidate is replayed from the same start (straight, at rest, the same angles),
   and the Jacobian's step is far above the roughness. What does not average out: the emulated
   world rings on its own samples of the servos' path and the replay on the logged ones, so even the
   truth's replay misses each log by more than the cycles' scatter (the model's error, step 5).
5. **Uncertainty.** The residuals' linear response around the fit (:func:`linearise`: per log and
   per cycle, the residual and its derivative by each parameter) is refitted on :data:`N_BOOT`
   bootstrap replicates drawn on two levels (:func:`bootstrap`: the logs with replacement, then each
   drawn log's cycles with replacement, the measured and the simulated cycle paired) and carrying an
   error of the model per thrust log (normal, its SD what the held-out thrust logs' residuals at the
   fit show beyond their noise floor: :func:`discrepancy`; the replay's error does not average out
   over cycles, see step 4), a bounded least squares each; the 2.5 and 97.5 % quantiles are the 95 %
   interval. A parameter whose effect on the fitted logs is nil, or whose interval spans
   :data:`IDENTIFIABLE_FRACTION` of its bounds or more, is reported unidentifiable from these logs;
   one without effect goes back to the start's value, the others keep the fit's (put back at the
   start, the rest would move to compensate). The **noise floor** (:func:`noise_floor`): per thrust
   log, the standard error of its mean residual features from the cycles' scatter. **Worth
   fitting:** every log is also predicted by the unfitted default set, and the report says whether
   the fit beats it on every held-out log (``verdict``). **The design table**
   (:func:`design_table`): per log and parameter, the rms change of the log's residuals for 10 % of
   the parameter's bounds over the log's noise: which trials identify which parameter, free swims
   included (held out or not).
6. **The preset.** The fitted set is written as a parameter file (``data/params/fitted/NAME.json``,
   which ``--params NAME`` loads; or a path) with the fit's report as its provenance.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis import kinematics as kin
from ..logs import TrialLog, read_log
from ..params import FITTED_DIR, RobotParams, save_params
from .analyze import start_s

N_HARMONICS = 3  #: a force profile: its mean and this many harmonics of the tail beat, per axis
N_FEATURES = 2 * (1 + N_HARMONICS)
SPEED_SCALE_CM_S = 1.0  #: a free log's speed residual is (sim - measured) / this
YAW_SCALE_DEG_S = 2.0  #: ... its yaw-rate residual likewise
N_BOOT = 400  #: bootstrap replicates over the tail-beat cycles
CI_LEVEL = 0.95  #: the intervals' level
#: a parameter is identifiable when its 95 % interval spans less than this fraction of its bounds
IDENTIFIABLE_FRACTION = 0.3
#: the Jacobian's forward-difference step in bound units: far above the scale on which the replay's
#: objective is rough (module doc), far below the bounds
JAC_STEP = 0.04
FTOL = 1e-3  #: a local search stops when an accepted step lowers the rms residual by less than this fraction
PRE_ROLL_S = 0.3  #: the replay starts this long before the trial's start (the robot straight, at rest)
PHYSICS_DT_S = 0.002


@dataclass
class TrialData:
    """What the fit uses of one log."""

    path: Path
    kind: str  #: 'thrust' (on the mount) or 'free' (swim, turn, backward)
    trial: str  #: the trial's own kind
    head: str
    freq_hz: float
    t0_s: float  #: rig time of the replay's first step
    q_rad: np.ndarray  #: joint angles at every physics step of the replay, (T, N)
    window_s: tuple  #: the analysed window (rig time)
    angles_source: str  #: 'measured_rad' | 'goal_rad' | 'command_rad'
    cycle_profiles: np.ndarray | None = None  #: thrust: (cycles, N_FEATURES) force profiles (N)

    speed_cm_s: float | None = None  #: free: the mocap's forward speed over the window
    yaw_rate_deg_s: float | None = None

    @property
    def profile(self) -> np.ndarray:
        return self.cycle_profiles.mean(axis=0)

    @property
    def n_steps(self) -> int:
        return len(self.q_rad)


def _window(log: TrialLog, freq_hz: float) -> tuple[float, float, int]:
    """The analysed window: as :func:`bcfrepl.rig.analyze.summarize` takes it."""
    t0 = start_s(log)
    T = 1.0 / freq_hz
    dur = float(log.metadata.get("end", {}).get("duration_s", 0.0))
    ncyc = int(np.floor(dur / T + 1e-6))
    nwin = max(min(ncyc, 1), ncyc - 2)
    if nwin < 1:
        raise ValueError(f"{log.path.name}: trial too short ({dur:.2f} s) for a whole analysed cycle")
    return t0 + dur - nwin * T, t0 + dur, nwin


def load_trial(path) -> TrialData:
    """One log's replay angles and measurements (ValueError naming the file when unusable)."""
    path = Path(path)
    try:
        log = read_log(path)
    except Exception as e:
        raise ValueError(f"{path}: not a readable trial log ({type(e).__name__}: {e})") from None
    md = log.metadata.get("trial")
    if not md or "/servo/joints" not in log.topics:
        raise ValueError(f"{path}: no trial metadata or no /servo/joints")
    f = float(md.get("freq_hz", 1.0))
    lo, hi, nwin = _window(log, f)
    j = log.arrays("/servo/joints")
    src = next(k for k in ("measured_rad", "goal_rad", "command_rad") if k in j)
    q = j[src]
    ok = np.all(np.isfinite(q), axis=1)
    tj, q = j["time_s"][ok], q[ok]
    t0 = start_s(log) - PRE_ROLL_S
    grid = t0 + PHYSICS_DT_S * np.arange(int(np.ceil((hi - t0) / PHYSICS_DT_S)) + 1)
    qg = np.stack([np.interp(grid, tj, q[:, i]) for i in range(q.shape[1])], -1)
    qg[grid < tj[0]] = 0.0
    head = (md.get("params") or {}).get("head", "big")
    kind = "thrust" if "/mount/force" in log.topics else "free"
    td = TrialData(path, kind, md.get("kind", kind), head, f, t0, qg, (lo, hi), src)
    if kind == "thrust":
        a = log.arrays("/mount/force")
        td.cycle_profiles = _cycle_profiles(a["time_s"], np.stack([a["force_N.x"], a["force_N.y"]], -1), lo, f, nwin)
    else:
        from .analyze import summarize

        s = summarize(log)
        td.speed_cm_s, td.yaw_rate_deg_s = float(s["speed_cm_s"]), float(s["yaw_rate_deg_s"])
    return td


def _cycle_profiles(t: np.ndarray, F: np.ndarray, lo: float, freq_hz: float, ncyc: int) -> np.ndarray:
    """(ncyc, N_FEATURES): each whole cycle's force as [mean Fx, |Fx_1| .. |Fx_K|, mean Fy, |Fy_1| ..
    |Fy_K|]: the means and the amplitudes of the first :data:`N_HARMONICS` harmonics of the tail
    beat (N). The force on a rig carries the servos' chatter far above the tail beat, which the
    projection on the beat's harmonics averages out; amplitudes, not phases, so that the load
    cell's transport delay behind the servo angles (which no clock alignment sees) does not enter
    (phases taken relative to Fy's first harmonic were tried: on the emulated rig they tell the
    hidden set from the default about half as well, measured)."""
    T = 1.0 / freq_hz
    out = np.full((ncyc, N_FEATURES), np.nan)
    for c in range(ncyc):
        sel = (t >= lo + c * T) & (t < lo + (c + 1) * T)
        if sel.sum() < 8:
            continue
        ph = 2 * np.pi * freq_hz * (t[sel] - lo)
        cols = [np.ones_like(ph)]
        for k in range(1, N_HARMONICS + 1):
            cols += [np.cos(k * ph), np.sin(k * ph)]
        coef, *_ = np.linalg.lstsq(np.stack(cols, -1), F[sel], rcond=None)  # (1 + 2 K, 2)
        amp = np.hypot(coef[1::2], coef[2::2])  # (K, 2)
        out[c] = np.concatenate([[coef[0, 0]], amp[:, 0], [coef[0, 1]], amp[:, 1]])
    if np.isnan(out).any():  # a cycle without samples: the others' mean
        out = np.where(np.isnan(out), np.nanmean(out, axis=0, keepdims=True), out)
    return out


# --- the model's side -------------------------------------------------------------------
def simulate(params: RobotParams, trials: list[TrialData], series: bool = False) -> list[dict]:
    """Replay every trial on ``params`` (grouped by mount and head, one batch each): thrust ->
    its simulated force profile, free -> speed and yaw rate over its window."""
    from ..sim import BatchSim

    out: list[dict | None] = [None] * len(trials)
    groups: dict = {}
    for i, tr in enumerate(trials):
        groups.setdefault((tr.kind, tr.head), []).append(i)
    for (kind, head), idx in groups.items():
        sim = BatchSim(params.replace(head=head), "thrust" if kind == "thrust" else "swim", nsim=len(idx), nthread=1)
        T = max(trials[i].n_steps for i in idx)
        cmds = np.zeros((len(idx), T, params.n_joints))
        for b, i in enumerate(idx):
            q = trials[i].q_rad
            cmds[b, : len(q)] = q
            cmds[b, len(q) :] = q[-1]
        res = sim.run(T, commands=cmds)
        for b, i in enumerate(idx):
            tr = trials[i]
            t = tr.t0_s + res.time_s
            lo, hi = tr.window_s
            if res.unstable[b]:
                out[i] = {"unstable": True}
                continue
            if kind == "thrust":
                ncyc = int(round((hi - lo) * tr.freq_hz))
                cyc = _cycle_profiles(t, res.mount_force_N[b], lo, tr.freq_hz, ncyc)
                out[i] = {"profile": cyc.mean(axis=0), "cycles": cyc}
                if series:
                    out[i]["t_s"], out[i]["force_N"] = t, res.mount_force_N[b]
            else:
                sel = (t > lo) & (t <= hi)
                v = kin.forward_speed_cm_s(res.head_xy_m[b, sel], res.heading_rad[b, sel], t[sel])
                out[i] = {"speed_cm_s": v, "yaw_rate_deg_s": kin.yaw_rate_deg_s(res.heading_rad[b, sel], t[sel])}
    return out


def residuals(sim: list[dict], trials: list[TrialData], targets: list | None = None) -> np.ndarray:
    """One residual vector: thrust profiles (N), free speeds and yaw rates (scaled)."""
    r = []
    for k, (s, tr) in enumerate(zip(sim, trials)):
        if s.get("unstable"):
            r.append(np.full(N_FEATURES if tr.kind == "thrust" else 2, 10.0))
        elif tr.kind == "thrust":
            meas = tr.profile if targets is None else targets[k]
            r.append((s["profile"] - meas).ravel())
        else:
            r.append(
                np.array(
                    [
                        (s["speed_cm_s"] - tr.speed_cm_s) / SPEED_SCALE_CM_S,
                        (s["yaw_rate_deg_s"] - tr.yaw_rate_deg_s) / YAW_SCALE_DEG_S,
                    ]
                )
            )
    return np.concatenate(r) if r else np.zeros(0)


# --- the split ----------------------------------------------------------------------------
def check_rule(rule: str) -> str:
    """The held-out rule, checked (ValueError naming the option)."""
    if rule in ("auto", "none") or (rule.startswith("every:") and rule[6:].isdigit() and int(rule[6:]) >= 2):
        return rule
    raise ValueError(f"--held-out: 'auto', 'none' or 'every:K' (K >= 2), got {rule!r}")


def split(trials: list[TrialData], rule: str = "auto") -> tuple[list[int], list[int]]:
    """(fitted, held-out) indices by the declared rule (module doc, step 3)."""
    order = sorted(range(len(trials)), key=lambda i: trials[i].path.name)
    thrust = [i for i in order if trials[i].kind == "thrust"]
    free = [i for i in order if trials[i].kind == "free"]
    check_rule(rule)
    if rule == "auto":
        if thrust:
            held = set(free) | ({i for k, i in enumerate(thrust) if k % 4 == 3} if len(thrust) >= 4 else set())
        else:
            held = {i for k, i in enumerate(order) if k % 3 == 2}
    elif rule.startswith("every:") and rule[6:].isdigit() and int(rule[6:]) >= 2:
        K = int(rule[6:])
        held = {i for grp in (thrust, free) for k, i in enumerate(grp) if k % K == K - 1}
    elif rule == "none":
        held = set()
    else:
        raise ValueError(f"--held-out: 'auto', 'none' or 'every:K' (K >= 2), got {rule!r}")
    fit = [i for i in order if i not in held]
    if not fit:
        raise ValueError("--held-out: no log left to fit")
    return fit, sorted(held, key=order.index)


def _start_point(fam) -> np.ndarray:
    """The default set's values of the family's free parameters where the default is of this family
    (bcfrepl.selection's provenance), else the bounds' midpoints; scaled to [0, 1]."""
    from ..params import SELECTED_DIR, default_name

    fitted = {}
    p = SELECTED_DIR / f"{default_name()}.json"
    if p.is_file():
        prov = json.loads(p.read_text()).get("provenance", {})
        if prov.get("family") == fam.name:
            fitted = prov.get("fitted", {})
    x = np.array([fitted.get(f.key, 0.5 * (f.lower + f.upper)) for f in fam.free], float)
    return np.clip((x - fam.lower) / (fam.upper - fam.lower), 0.0, 1.0)


# --- the fit ------------------------------------------------------------------------------
@dataclass
class FitConfig:
    family: str = "ebt"
    held_out: str = "auto"
    screen: int = 16  #: scrambled Sobol points over the bounds scored before the local search (0: none)
    starts: int = 2  #: local searches, from the best distinct points of the screen (the default set's among them)
    max_iter: int = 10  #: trial steps per local search (one replay each; a fresh Jacobian costs one per parameter)
    seed: int = 0  #: the screen's points and the bootstrap
    only: tuple = ()  #: fit only these free parameters (the others stay at the start's values)


class Objective:
    """The residuals of one point of the family (bound units: each free parameter in [0, 1]) on a
    list of trials; every replay counted (:attr:`nfev`) and kept, so a point is never replayed twice."""

    def __init__(self, fam, trials: list, progress=None):
        self.fam, self.trials, self.progress = fam, trials, progress
        self.lo, self.width = fam.lower, fam.upper - fam.lower
        self.nfev = 0
        self._cache: dict = {}

    def sims(self, z) -> list[dict]:
        key = tuple(np.round(np.asarray(z, float), 12))
        if key not in self._cache:
            self.nfev += 1
            self._cache[key] = simulate(self.fam.apply(self.lo + np.asarray(z) * self.width), self.trials)
            if len(self._cache) > 400:
                self._cache.pop(next(iter(self._cache)))
            if self.progress:
                self.progress(self.nfev, _rms(residuals(self._cache[key], self.trials)))
        return self._cache[key]

    def __call__(self, z) -> np.ndarray:
        return residuals(self.sims(z), self.trials)

    def rms(self, z) -> float:
        return _rms(self(z))

    def cycles(self, z) -> list[np.ndarray]:
        """Per trial, its residual cycle by cycle (thrust: (cycles, N_FEATURES), the simulated cycle
        minus the measured one, paired; free: one row): their mean over the cycles is :meth:`__call__`'s."""
        out = []
        for s, tr in zip(self.sims(z), self.trials):
            if s.get("unstable"):
                out.append(np.full((1, N_FEATURES if tr.kind == "thrust" else 2), 10.0))
            elif tr.kind == "thrust":
                c = s["cycles"] - tr.cycle_profiles if s["cycles"].shape == tr.cycle_profiles.shape else None
                out.append(c if c is not None else (s["profile"] - tr.profile)[None])
            else:
                out.append(residuals([s], [tr])[None])
        return out


def _rms(r) -> float:
    return float(np.sqrt(np.mean(np.square(r)))) if len(r) else 0.0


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
        if step @ step > 0:
            J = J + np.outer(rt - r - J @ step, step) / (step @ step)  # Broyden's update
            fresh = False
        if ct < cost:
            gain = (cost - ct) / cost
            z, r, cost, lam = zt, rt, ct, max(lam / 3.0, 1e-4)
            if gain < FTOL:
                if fresh:
                    reason = f"gain below {FTOL:g}"
                    break
                J, fresh = linearise(obj, z, free).J, True  # confirm on a fresh Jacobian before stopping
        elif not fresh:
            J, fresh = linearise(obj, z, free).J, True
        else:
            lam *= 5.0
            if lam > 1e4:
                reason = "no damped step lowers the residual"
                break
    return {"z": z, "rms": cost, "start_rms": start, "iterations": it, "stop": reason}


def global_search(obj: Objective, z_start: np.ndarray, mask: np.ndarray, config: FitConfig) -> dict:
    """The screen (the start and ``config.screen`` scrambled Sobol points over the bounds of ``mask``'s
    parameters), then :func:`local_search` from the ``config.starts`` best of them; the best end wins."""
    from scipy.stats import qmc

    pts = [z_start.copy()]
    if config.screen > 0 and mask.any():
        u = qmc.Sobol(int(mask.sum()), scramble=True, seed=config.seed).random(config.screen)
        for row in u:
            z = z_start.copy()
            z[mask] = row
            pts.append(z)
    scored = sorted(((obj.rms(z), i, z) for i, z in enumerate(pts)), key=lambda t: t[0])
    runs = [local_search(obj, z, mask, config.max_iter) for _, _, z in scored[: max(1, config.starts)]]
    best = min(runs, key=lambda r: r["rms"])
    return {
        "z": best["z"],
        "rms": best["rms"],
        "screen_best_rms": float(scored[0][0]),
        "screen_start_rms": float(next(c for c, i, _ in scored if i == 0)),
        "local": [{k: v for k, v in r.items() if k != "z"} for r in runs],
    }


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


def _prepare(paths, config: FitConfig):
    from bcfrepl.selection import FAMILIES

    if config.family not in FAMILIES:
        raise ValueError(f"--family: one of {', '.join(FAMILIES)}, got {config.family!r}")
    fam = FAMILIES[config.family]
    trials = [p if isinstance(p, TrialData) else load_trial(p) for p in paths]
    fit_i, held_i = split(trials, config.held_out)
    names = [f.key for f in fam.free]
    chosen = np.array([not config.only or k in config.only for k in names])
    if config.only and not chosen.any():
        raise ValueError(f"--only: none of {list(config.only)} is a free parameter of {fam.name} ({names})")
    return fam, trials, fit_i, held_i, names, chosen


def _intervals(draws: np.ndarray) -> np.ndarray:
    a = (1.0 - CI_LEVEL) / 2
    return np.quantile(draws, [a, 1.0 - a], axis=0).T  # (k, 2)


def fit(paths, config: FitConfig = FitConfig(), progress=None) -> dict:  # noqa: B008
    """Fit ``config.family``'s free parameters to the logs; returns the report (see the module doc)."""
    t_wall = time.time()
    fam, trials, fit_i, held_i, names, chosen = _prepare(paths, config)
    fit_t = [trials[i] for i in fit_i]
    obj = Objective(fam, fit_t, progress)
    every = Objective(fam, trials)  # every log, for the design table and the predictions
    x_start = _start_point(fam)
    # stage 1: every chosen parameter, globally
    g = global_search(obj, x_start, chosen, config)
    z1 = g["z"]
    lin_all = linearise(every, z1, np.nonzero(chosen)[0])
    lin = lin_all.subset(fit_i)
    rng = np.random.default_rng(config.seed)
    ci = np.nonzero(chosen)[0]
    disc = discrepancy(lin_all, trials, fit_i, held_i, int(chosen.sum()))
    draws1 = bootstrap(lin, ci, N_BOOT, rng, discrepancy_N=disc["N"])
    iv1 = _intervals(draws1)
    sens = np.sqrt(np.sum(lin.J**2, axis=0))
    nil = sens < 1e-6 * max(sens.max(), 1e-12)
    ident = (~nil) & (iv1[:, 1] - iv1[:, 0] < IDENTIFIABLE_FRACTION)
    # a parameter without effect goes back to the start (the screen moved it at random); the others
    # keep the fit's values, the unidentifiable ones flagged (put back at the start, the rest would
    # move to compensate)
    z = z1.copy()
    z[ci[nil]] = x_start[ci[nil]]
    iv = {k: iv1[j] for j, k in enumerate(ci)}
    floors = noise_floor(obj.cycles(z), fit_t)
    rep = _report(fam, config, trials, fit_i, held_i, names, chosen, x_start, z1, z, iv, ident, nil, sens, ci)
    rep.update(_predictions(fam, trials, held_i, fit_i, every, z, obj))
    rep["search"] = {"stage1": {k: v for k, v in g.items() if k != "z"}}
    rep["noise_floor"] = floors
    rep["discrepancy"] = disc
    rep["design"] = design_table(lin_all, trials, noise_floor(lin_all.C0, trials), names)
    rep["rms_fit"] = obj.rms(z)
    rep["evaluations"] = obj.nfev + every.nfev
    rep["wall_s"] = time.time() - t_wall
    return rep


def _report(fam, config, trials, fit_i, held_i, names, chosen, x_start, z1, z, iv, ident, nil, sens, ci) -> dict:
    lo, width = fam.lower, fam.upper - fam.lower
    rows = []
    pos = {k: j for j, k in enumerate(ci)}
    for k, f in enumerate(fam.free):
        row = {"key": f.key, "lower": f.lower, "upper": f.upper, "start": float(lo[k] + x_start[k] * width[k])}
        row["value"] = float(lo[k] + z[k] * width[k])
        if not chosen[k]:
            row.update({"fitted": False, "identifiable": None, "note": "not fitted (--only)"})
        else:
            j = pos[k]
            a, b = (float(lo[k] + v * width[k]) for v in iv[k])
            row.update(
                {
                    "fitted": True,
                    "stage1_value": float(lo[k] + z1[k] * width[k]),
                    "ci95": [a, b],
                    "ci95_fraction_of_bounds": (b - a) / width[k],
                    "std_bootstrap": (b - a) / (2 * 1.96),
                    "sensitivity": float(sens[j]),
                    "identifiable": bool(ident[j]),
                    "at_bound": bool(z[k] < 1e-3 or z[k] > 1 - 1e-3),
                    "note": "no effect on the fitted logs: kept at the start"
                    if nil[j]
                    else (
                        ""
                        if ident[j]
                        else f"95 % interval spans >= {IDENTIFIABLE_FRACTION:.0%} of the bounds: not pinned down"
                    ),
                }
            )
        rows.append(row)
    return {
        "family": fam.name,
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(config).items()},
        "protocol": {
            "n_harmonics": N_HARMONICS,
            "n_boot": N_BOOT,
            "ci_level": CI_LEVEL,
            "identifiable_fraction": IDENTIFIABLE_FRACTION,
            "jacobian_step": JAC_STEP,
            "ftol": FTOL,
            "speed_scale_cm_s": SPEED_SCALE_CM_S,
            "yaw_scale_deg_s": YAW_SCALE_DEG_S,
        },
        "fitted_logs": [trials[i].path.name for i in fit_i],
        "held_out_logs": [trials[i].path.name for i in held_i],
        "parameters": rows,
        "params": fam.apply(lo + z * width),
    }


def log_rows(trials, sims, held_i) -> list[dict]:
    """Per log: what was measured and what a set's replay predicts (thrust: mean, lateral amplitude,
    profile rms; free: speed and yaw rate)."""
    rows = []
    for i, (tr, s) in enumerate(zip(trials, sims)):
        row = {"file": tr.path.name, "trial": tr.trial, "freq_hz": tr.freq_hz, "held_out": i in held_i}
        row["angles"] = tr.angles_source
        if s.get("unstable"):
            row["unstable"] = True
        elif tr.kind == "thrust":
            meas, pred = tr.profile, s["profile"]
            row.update(
                {
                    "measured_mean_thrust_N": float(meas[0]),
                    "predicted_mean_thrust_N": float(pred[0]),
                    "measured_lateral_amplitude_N": float(meas[N_HARMONICS + 2]),
                    "predicted_lateral_amplitude_N": float(pred[N_HARMONICS + 2]),
                    "profile_rms_N": _rms(pred - meas),
                }
            )
        else:
            row.update(
                {
                    "measured_speed_cm_s": tr.speed_cm_s,
                    "predicted_speed_cm_s": s["speed_cm_s"],
                    "speed_rel_error": (s["speed_cm_s"] - tr.speed_cm_s) / abs(tr.speed_cm_s)
                    if tr.speed_cm_s
                    else float("nan"),
                    "measured_yaw_rate_deg_s": tr.yaw_rate_deg_s,
                    "predicted_yaw_rate_deg_s": s["yaw_rate_deg_s"],
                }
            )
        rows.append(row)
    return rows


def held_out_score(row: dict) -> float:
    """One held-out log's error: a thrust log's profile rms (N), a free log's |relative speed error|."""
    if row.get("unstable"):
        return float("inf")
    return row["profile_rms_N"] if "profile_rms_N" in row else abs(row["speed_rel_error"])


def _predictions(fam, trials, held_i, fit_i, every: Objective, z, obj: Objective) -> dict:
    """Every log predicted by the fitted set and by the unfitted default; the held-out ones compared."""
    from ..params import load_params

    rows = log_rows(trials, every.sims(z), held_i)
    default = load_params("default")
    d_rows = log_rows(trials, simulate(default, trials), held_i)
    comp = []
    for r, d in zip(rows, d_rows):
        if r["held_out"]:
            comp.append({"file": r["file"], "fit": held_out_score(r), "default": held_out_score(d)})
            r["default_prediction"] = {k: v for k, v in d.items() if k.startswith("predicted_") or k.endswith("_error")}
    beats = [c["fit"] < c["default"] for c in comp]
    verdict = (
        "no held-out log"
        if not comp
        else "the fit beats the unfitted default on every held-out log"
        if all(beats)
        else f"the fit does NOT beat the unfitted default on {beats.count(False)} of {len(beats)} held-out logs"
    )
    d_fit = [d_rows[i] for i in fit_i]
    rms_default = _rms(residuals(simulate(default, [trials[i] for i in fit_i]), [trials[i] for i in fit_i]))
    return {
        "logs": rows,
        "held_out_vs_default": comp,
        "beats_default": bool(comp) and all(beats),
        "verdict": verdict,
        "rms_default": rms_default if d_fit is not None else None,
    }


def preset_path(out: str) -> Path:
    """``NAME`` -> data/params/fitted/NAME.json (loaded by ``--params NAME``); a path ending .json as is."""
    if out.endswith(".json") or "/" in out:
        return Path(out)
    if not out.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"--out: a preset name (letters, digits, - and _) or a .json path, got {out!r}")
    return FITTED_DIR / f"{out}.json"


def write_preset(report: dict, out: str) -> Path:
    """The fitted set as a parameter file, with the fit's report (minus the set) as its provenance."""
    path = preset_path(out)
    name = path.stem
    prov = {k: v for k, v in report.items() if k != "params"}
    prov["by"] = "bcfrepl.rig.fit"
    prov["date"] = time.strftime("%Y-%m-%d")
    return save_params(report["params"].replace(name=name), path, provenance=_jsonable(prov))


def _jsonable(o):
    if isinstance(o, dict):
        return {k: _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, float)):
        return float(o) if np.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def format_report(rep: dict) -> str:
    """The fit as text: the search, the parameters (start, fit, 95 % interval, identifiable), the noise
    floor, every log's prediction, the held-out logs against the unfitted default, the design table."""
    st = rep.get("search", {}).get("stage1", {})
    lines = [
        f"family {rep['family']}: {len(rep['fitted_logs'])} logs fitted, {len(rep['held_out_logs'])} held out; "
        f"rms residual {rep['rms_fit']:.3f} (the unfitted default: {rep.get('rms_default', float('nan')):.3f}; "
        f"noise floor {rep.get('noise_floor', {}).get('rms_N', float('nan')):.3f}; the model's error beyond it "
        f"{rep.get('discrepancy', {}).get('N', float('nan')):.3f}, from the {rep.get('discrepancy', {}).get('from')}); "
        f"{rep['evaluations']} replays in {rep['wall_s']:.0f} s",
    ]
    if st:
        lines.append(
            f"search: the start scores {st['screen_start_rms']:.3f}, the screen's best {st['screen_best_rms']:.3f}; "
            + "; ".join(
                f"local {r['start_rms']:.3f} -> {r['rms']:.3f} ({r['iterations']} it, {r['stop']})" for r in st["local"]
            )
        )
    lines.append(f"{'parameter':22s} {'start':>8s} {'fitted':>8s} {'95 % interval':>21s}  identifiable")
    for p in rep["parameters"]:
        if not p["fitted"]:
            lines.append(f"{p['key']:22s} {p['start']:8.4g} {p['value']:8.4g} {'':>21s}  {p['note']}")
            continue
        a, b = p["ci95"]
        lines.append(
            f"{p['key']:22s} {p['start']:8.4g} {p['value']:8.4g} {f'[{a:.4g}, {b:.4g}]':>21s}  "
            + ("yes" if p["identifiable"] else f"no: {p['note']}")
        )
    lines.append("")
    for r in rep["logs"]:
        tag = "held-out" if r["held_out"] else "fitted  "
        if r.get("unstable"):
            lines.append(f"{tag} {r['file']}: the replay is unstable on the fitted set")
        elif "measured_mean_thrust_N" in r:
            lines.append(
                f"{tag} {r['file']}: thrust {r['measured_mean_thrust_N']:+.3f} N measured, "
                f"{r['predicted_mean_thrust_N']:+.3f} predicted; lateral amplitude "
                f"{r['measured_lateral_amplitude_N']:.3f} / "
                f"{r['predicted_lateral_amplitude_N']:.3f} N; profile rms {r['profile_rms_N']:.3f} N"
            )
        else:
            lines.append(
                f"{tag} {r['file']}: speed {r['measured_speed_cm_s']:.2f} cm/s measured, "
                f"{r['predicted_speed_cm_s']:.2f} predicted ({r['speed_rel_error']:+.1%}); yaw rate "
                f"{r['measured_yaw_rate_deg_s']:+.1f} / {r['predicted_yaw_rate_deg_s']:+.1f} deg/s"
            )
    if rep.get("held_out_vs_default"):
        lines.append("")
        lines.append("held out, fitted vs the unfitted default (thrust: profile rms N; free: |speed error|):")
        for c in rep["held_out_vs_default"]:
            lines.append(f"  {c['file']}: {c['fit']:.3f} vs {c['default']:.3f}")
        lines.append(rep["verdict"])
    if rep.get("design"):
        keys = list(rep["design"][0]["signal_to_noise"])
        lines += [
            "",
            "design: rms change per 10 % of a parameter's bounds over the log's noise (>= 1: the log sees it)",
        ]
        lines.append(f"{'log':40s} " + " ".join(f"{k[:10]:>10s}" for k in keys))
        for d in rep["design"]:
            lines.append(f"{d['file'][:40]:40s} " + " ".join(f"{d['signal_to_noise'][k]:10.2f}" for k in keys))
    return "\n".join(lines)

"""The trial logs as the twin's fit sees them and the model's replay of them (:mod:`bcfrepl.rig.fit`, steps 1 - 3).

Each log's analysed window and its force-profile features (:func:`load_trial`, :func:`_cycle_profiles`),
the replay of its joint angles on the model (:func:`simulate`), the residuals (:func:`residuals`), the split
into fitted and held-out logs (:func:`split`), the fit's configuration (:class:`FitConfig`) and its
objective in coordinates scaled to the bounds (:class:`Objective`); the constants the steps share.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis import kinematics as kin
from ..logs import TrialLog, read_log
from ..params import RobotParams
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
#: the global search stops when two local searches' ends lie within this fraction of the best end's rms
#: (:func:`bcfrepl.rig.fit_search.global_search`): ten times :data:`FTOL`, the resolution of one search's
#: end on an objective rough on small scales, far below the 5 % by which a fit is judged to reach an optimum
AGREE_FRACTION = 0.01
FTOL = 1e-3  #: a local search stops when an accepted step lowers the rms residual by less than this fraction
PRE_ROLL_S = 0.3  #: the replay starts this long before the trial's start (the robot straight, at rest)
PHYSICS_DT_S = 0.002
#: the logged servo path is low-passed at this cut-off (zero phase: 4th-order Butterworth forwards and
#: backwards) before the replay: far above the tail beat's third harmonic (3.9 Hz at 1.3 Hz), far below
#: the servo loop's sampling (100 Hz), whose kinks (linear interpolation between samples, jitter, ticks)
#: make the model's undamped position servos ring (module doc of :mod:`bcfrepl.rig.fit`, step 1)
REPLAY_LOWPASS_HZ = 12.0


def lowpass_path(q_rad: np.ndarray, cutoff_hz: float = REPLAY_LOWPASS_HZ, dt_s: float = PHYSICS_DT_S) -> np.ndarray:
    """The joint path (T, N) on the physics grid low-passed with zero phase (no lag); as is when too short."""
    from scipy.signal import butter, filtfilt

    b, a = butter(4, cutoff_hz * 2 * dt_s)
    return filtfilt(b, a, q_rad, axis=0) if len(q_rad) > 3 * max(len(a), len(b)) else q_rad


@dataclass
class TrialData:
    """What the fit uses of one log."""

    path: Path
    kind: str  #: 'thrust' (on the mount) or 'free' (swim, turn, backward)
    trial: str  #: the trial's own kind
    head: str
    freq_hz: float
    t0_s: float  #: rig time of the replay's first step
    q_rad: np.ndarray  #: joint angles at every physics step of the replay, (T, N): the logged path low-passed
    window_s: tuple  #: the analysed window (rig time)
    angles_source: str  #: 'measured_rad' | 'goal_rad' | 'command_rad'
    cycle_profiles: np.ndarray | None = None  #: thrust: (cycles, N_FEATURES) force profiles (N)

    q_logged_rad: np.ndarray | None = None  #: the logged path on the same grid before the low-pass
    t_samples_s: np.ndarray | None = None  #: the servo loop's sample times (rig time) ...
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
    td = TrialData(
        path, kind, md.get("kind", kind), head, f, t0, lowpass_path(qg), (lo, hi), src, q_logged_rad=qg, t_samples_s=tj
    )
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
    #: the search's defaults are those the fit study validates (docs/logs_and_rig.md, fit-study block)
    screen: int = 32  #: scrambled Sobol points over the bounds scored before the local search (0: none)
    starts: int = 3  #: local searches, from the best distinct points of the screen (the default set's among them)
    #: ... then more, from the next-best screen points, until two of them end within :data:`AGREE_FRACTION`
    #: of the best end (the best reached twice, from independent starts) or this many have run
    max_starts: int = 4
    max_iter: int = 30  #: trial steps per local search (one replay each; a fresh Jacobian costs one per parameter)
    seed: int = 0  #: the screen's points and the bootstrap
    #: then at most this many hop rounds from the best end along the Jacobian's sloppiest directions
    #: (:func:`bcfrepl.rig.fit_search.hop`; 0: none)
    hops: int = 3
    only: tuple = ()  #: fit only these free parameters (the others stay at the start's values)


class Objective:
    """The residuals of one point of the family (bound units: each free parameter in [0, 1]) on a
    list of trials; every replay counted (:attr:`nfev`) and kept, so a point is never replayed twice."""

    def __init__(self, fam, trials: list, progress=None):
        self.fam, self.trials, self.progress = fam, trials, progress
        self.lo, self.width = fam.lower, fam.upper - fam.lower
        self.nfev = 0
        self._cache: dict = {}
        self.best: tuple = (float("inf"), None)  #: (rms, z) of the best point replayed so far

    def sims(self, z) -> list[dict]:
        key = tuple(np.round(np.asarray(z, float), 12))
        if key not in self._cache:
            self.nfev += 1
            self._cache[key] = simulate(self.fam.apply(self.lo + np.asarray(z) * self.width), self.trials)
            if len(self._cache) > 400:
                self._cache.pop(next(iter(self._cache)))
            cost = _rms(residuals(self._cache[key], self.trials))
            if cost < self.best[0]:
                self.best = (cost, np.asarray(z, float).copy())
            if self.progress:
                self.progress(self.nfev, cost)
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

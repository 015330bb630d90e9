"""The twin fit's search and intervals, and its validation study (bcfrepl.rig.fit, bcfrepl.rig.fit_study).

Quick: the study's hidden draws, the global search on a cheap objective with several minima, and
the coverage of the two-level bootstrap's 95 % intervals on a problem whose truth is known. Slow
(``make test-all``): a hidden robot drawn per run from a seed the code never saw, recorded on the
emulated rig and fitted blind: the fit reaches the truth's own objective within the stated margin.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pytest

from bcfrepl.rig import fit as F
from bcfrepl.rig import fit_study as S
from bcfrepl.selection.design import FAMILIES


def test_hidden_sets_are_drawn_inside_the_bounds_from_their_seed():
    fam = FAMILIES["ebt"]
    a, b = S.draw_hidden(12, seed=5), S.draw_hidden(12, seed=5)
    assert a == b and S.draw_hidden(12, seed=6) != a
    for h in a:
        assert all(f.lower <= h[f.key] <= f.upper for f in fam.free)
    # spread over the bounds, not clustered: every parameter's draws cover most of its range
    for f in fam.free:
        v = np.array([h[f.key] for h in a])
        assert (v.max() - v.min()) > 0.5 * (f.upper - f.lower)


class _Toy:
    """An Objective-like stand-in: residuals of a nonlinear model with a local minimum, per 'cycle'."""

    def __init__(self, truth, noise=0.0, n_cycles=8, seed=0):
        rng = np.random.default_rng(seed)
        self.truth = np.asarray(truth)
        self.nfev = 0
        self.trials = [SimpleNamespace(kind="thrust") for _ in range(4)]
        self.A = [rng.normal(size=(6, len(truth))) for _ in self.trials]
        self.noise = [rng.normal(0, noise, (n_cycles, 6)) for _ in self.trials]

    def model(self, A, z):
        return A @ z + 0.5 * np.sin(6 * (A @ z))  # several minima along each direction

    def cycles(self, z):
        self.nfev += 1
        return [(self.model(A, z) - self.model(A, self.truth))[None] + e for A, e in zip(self.A, self.noise)]

    def __call__(self, z):
        return np.concatenate([c.mean(axis=0) for c in self.cycles(z)])

    def rms(self, z):
        return F._rms(self(z))


def test_the_global_search_reaches_the_truths_objective_where_a_local_one_stalls():
    truth = np.array([0.8, 0.15, 0.6])
    obj = _Toy(truth)
    start = np.array([0.1, 0.9, 0.1])
    mask = np.ones(3, bool)
    local = F.local_search(obj, start, mask, max_iter=8)
    g = F.global_search(obj, start, mask, F.FitConfig(screen=32, starts=3, max_iter=8, seed=1))
    assert g["rms"] <= local["rms"] and g["rms"] < 1e-3  # the truth's own objective here is 0
    assert np.allclose(g["z"], truth, atol=0.02)
    assert g["local"][0]["stop"] in ("max_iter", f"gain below {F.FTOL:g}", "no damped step lowers the residual")


def test_two_level_bootstrap_intervals_cover_a_known_truth():
    """A linear problem with cycle noise and a per-trial offset (what the cycles' bootstrap alone
    misses): the 95 % intervals contain the truth at about the stated rate over many problems."""
    rng = np.random.default_rng(0)
    covers, n = [], 0
    for _ in range(30):
        k, nt, nc = 2, 6, 8
        truth = rng.uniform(0.3, 0.7, k)
        z = truth.copy()
        C0, Jc = [], []
        for _ in range(nt):
            J = rng.normal(size=(4, k))
            offset = rng.normal(0, 0.05, 4)  # the trial's own systematic error
            cyc = offset + rng.normal(0, 0.1, (nc, 4))
            C0.append(cyc)  # residuals at the truth
            Jc.append(np.repeat(J[None], nc, axis=0))
        lin = F.Linear(z, np.arange(k), C0, Jc)
        # the fit: the least-squares optimum of the linear model from the truth
        from scipy.optimize import lsq_linear

        zf = z + lsq_linear(lin.J, -lin.r0, bounds=(-z, 1 - z)).x
        draws = F.bootstrap(lin, np.arange(k), 120, rng, z=zf)
        iv = F._intervals(draws)
        covers += [bool(a <= t <= b) for (a, b), t in zip(iv, truth)]
        n += k
    rate = np.mean(covers)
    print(f"\ncoverage of the 95 % intervals on {n} known parameters: {rate:.1%}")
    assert 0.85 <= rate <= 1.0


def test_the_replay_lowpass_keeps_the_gait_and_removes_the_servo_loops_kinks():
    """The low-pass the fit replays the logged path through: the tail beat's harmonics pass unchanged and
    in phase (zero phase), a 100 Hz sawtooth (the servo loop's samples joined by straight lines) goes."""
    t = np.arange(0, 6, F.PHYSICS_DT_S)
    gait = 0.3 * np.sin(2 * np.pi * 1.3 * t) + 0.05 * np.sin(2 * np.pi * 3.9 * t + 0.4)
    kinks = 0.001 * (np.arange(len(t)) % 5 - 2.0)  # a 10 ms sawtooth on the 2 ms physics step, mean 0
    out = F.lowpass_path((gait + kinks)[:, None])[:, 0]
    mid = slice(500, -500)  # away from the ends' padding
    assert np.max(np.abs(out[mid] - gait[mid])) < 1e-4
    assert np.std(np.diff(out[mid] - gait[mid], 2)) < 0.01 * np.std(np.diff(kinks[mid], 2))


def _record_twin(tmp_path, hidden: dict, trials=(("anguilliform", 1.0), ("carangiform", 1.3)), seconds=4.0):
    """Thrust trials of a hidden set on the simulated twin (the rig's sim backend): fast, no emulator."""
    from bcfrepl.rig.trials import TrialSpec, default_out, run_trial

    fam = FAMILIES["ebt"]
    params = fam.apply([hidden[f.key] for f in fam.free]).replace(name="hidden")
    logs = []
    for g, f in trials:
        spec = TrialSpec(kind="thrust", gait=g, freq_hz=f, seconds=seconds, params=params)
        logs.append(run_trial(spec, tmp_path / default_out(spec).name, progress=False).path)
    return params, logs


def test_a_small_blind_fit_reaches_the_truths_objective_and_its_intervals_are_consistent(tmp_path):
    """A hidden robot that differs from the fit's start in two of the family's parameters (drawn from
    their bounds by a fixed seed), two short thrust trials on the twin, those two fitted blind: the fit
    reaches the truth's own objective within fit_study.REACH_MARGIN, beats its start, and each fitted
    parameter's interval holds its value inside the bounds."""
    fam = FAMILIES["ebt"]
    only = ("fin_span_m", "fin_fluidcoef[0]")
    x0 = fam.lower + F._start_point(fam) * (fam.upper - fam.lower)
    hidden = {f.key: float(v) for f, v in zip(fam.free, x0)}
    draw = S.draw_hidden(1, seed=20261224)[0]
    hidden.update({k: draw[k] for k in only})
    truth, logs = _record_twin(tmp_path, hidden)
    trials = [F.load_trial(p) for p in logs]
    rep = F.fit(trials, F.FitConfig(held_out="none", screen=6, starts=1, max_iter=6, only=only))
    rms_truth = F._rms(F.residuals(F.simulate(truth, trials), trials))
    start = rep["search"]["stage1"]["screen_start_rms"]
    print(f"\nrms fit {rep['rms_fit']:.4f} N, truth {rms_truth:.4f} N, start {start:.4f} N")
    assert rep["rms_fit"] <= rms_truth * (1 + S.REACH_MARGIN)
    assert rep["rms_fit"] < start
    rows = [p for p in rep["parameters"] if p["fitted"]]
    assert [p["key"] for p in rows] == list(only)
    for p in rows:
        a, b = p["ci95"]
        assert p["lower"] - 1e-9 <= a <= p["value"] <= b <= p["upper"] + 1e-9


@pytest.mark.slow
def test_a_hidden_robot_drawn_per_run_is_fitted_to_its_own_objective(tmp_path):
    """A hidden set drawn from a seed chosen at run time (printed, so a failure can be rerun with
    BCFREPL_FIT_SEED), recorded on the emulated rig and fitted blind: the fit reaches the truth's
    objective within fit_study.REACH_MARGIN; its held-out logs are compared with the default's."""
    seed = int(os.environ.get("BCFREPL_FIT_SEED") or int.from_bytes(os.urandom(4), "little"))
    print(f"\nhidden set seed {seed} (BCFREPL_FIT_SEED={seed} reruns it)")
    hidden = S.draw_hidden(1, seed)[0]
    design = S.Design(thrust_gaits=("anguilliform", "carangiform"), thrust_freqs_hz=(1.0, 1.3), thrust_s=6.0, swims=())
    S.record_set(hidden, tmp_path / "set00", design, seed=seed % 1000)
    r = S.evaluate(tmp_path / "set00", F.FitConfig(screen=32, starts=3, max_iter=15, seed=seed % 1000))
    print(f"rms fit {r['rms_fit']:.3f} N, truth {r['rms_truth']:.3f} N, default {r['rms_default']:.3f} N")
    assert r["rms_fit"] <= r["rms_truth"] * (1 + S.REACH_MARGIN)
    assert r["rms_fit"] < r["rms_default"]
    assert r["held_out"] and all(np.isfinite(h["fit"]) and np.isfinite(h["default"]) for h in r["held_out"])

"""The twin fit's search and intervals, and its validation study (bcfrepl.rig.fit, bcfrepl.rig.fit_study).

Quick: the study's hidden draws, the global search on a cheap objective with several minima, and
the coverage of the two-level bootstrap's 95 % intervals on a problem whose truth is known. Slow
(``make test-all``): a hidden robot drawn per run from a seed the code never saw, recorded on the
emulated rig and fitted blind: the fit reaches the truth's own objective within the stated margin.
"""

from __future__ import annotations

import json
import os
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from bcfrepl.rig import fit as F
from bcfrepl.rig import fit_calibration as C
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


def test_the_global_search_stops_when_two_converged_searches_reach_the_best_end_or_its_budget():
    truth = np.array([0.8, 0.15, 0.6])
    start, mask = np.array([0.1, 0.9, 0.1]), np.ones(3, bool)
    g = F.global_search(_Toy(truth), start, mask, F.FitConfig(screen=32, starts=1, max_starts=12, max_iter=30, seed=1))
    ends = [
        r for r in g["local"] if r["stop"] != "max_iter" and r["rms"] <= g["local_best_rms"] * (1 + F.AGREE_FRACTION)
    ]
    assert g["stop"].startswith("the best end reached twice") and len(ends) >= 2
    assert g["local_searches"] <= 12 and g["after_first_starts_rms"] >= g["rms"]
    # a budget of one search (after the first) stops on it, having run no more
    one = F.global_search(_Toy(truth), start, mask, F.FitConfig(screen=32, starts=1, max_starts=1, max_iter=2, seed=1))
    assert one["local_searches"] == 1 and one["stop"] == "budget of local searches spent"


def test_a_local_search_that_fails_on_a_fresh_jacobian_damps_more_and_stops():
    """At the truth (a minimum) no step lowers the residual: the search must stop there by its own rule
    after damping, not run out of steps re-taking the same Jacobian."""
    truth = np.array([0.8, 0.15, 0.6])
    r = F.local_search(_Toy(truth), truth, np.ones(3, bool), max_iter=200)
    assert r["stop"] == "no damped step lowers the residual" and r["iterations"] < 200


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
    # the reported interval is the one calibrated on the stored study's hidden robots: the parametric
    # interval's half-width times the study's factor, about the fit, cut at the bounds
    cal = C.load("ebt")
    assert rep["interval_method"] == "calibrated" and rep["calibration"]["factor"] == cal["factor"]
    for p in rows:
        want = C.calibrated_interval(p["value"], p["ci95_parametric"], cal["factor"], p["lower"], p["upper"])
        assert p["ci95"] == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_parametric_intervals_cover_a_known_truth_with_structured_replay_errors():
    """A linear problem whose residuals carry cycle noise and a replay error shaped like the parameters'
    own directions (an ensemble of it known, as replay_error measures one): the intervals drawn from the
    ensemble cover the truth at about the stated rate, and independent draws of the same SD miss more."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(1)
    cov_s, cov_i = [], []
    for _ in range(40):
        k, nt, nf, nc = 2, 5, 8, 6
        truth = rng.uniform(0.3, 0.7, k)
        C0, Jc, dev = [], [], {}
        for t in range(nt):
            J = rng.normal(size=(nf, k))
            shape = J @ rng.normal(size=k) + 0.3 * rng.normal(size=nf)  # the replay's error, along J mostly
            members = np.outer(rng.normal(size=8), shape) * 0.05
            dev[t] = members - members.mean(axis=0)
            err = 0.05 * rng.normal() * shape  # this world's replay error: one more member
            C0.append(err + rng.normal(0, 0.02, (nc, nf)))
            Jc.append(np.repeat(J[None], nc, axis=0))
        lin0 = F.Linear(truth, np.arange(k), C0, Jc)
        zf = truth + lsq_linear(lin0.J, -lin0.r0, bounds=(-truth, 1 - truth)).x
        C_fit = [c + j.mean(axis=0) @ (zf - truth) for c, j in zip(C0, Jc)]
        lin = F.Linear(zf, np.arange(k), C_fit, Jc)
        floor = [np.full(nf, 0.02 / np.sqrt(nc)) for _ in range(nt)]
        sd = [np.sqrt(f**2 + dev[t].std(axis=0, ddof=1) ** 2) for t, f in enumerate(floor)]
        s_iv = F._intervals(F.parametric_draws(lin, np.arange(k), 200, rng, sd, dev, floor, 1.0))
        i_iv = F._intervals(F.parametric_draws(lin, np.arange(k), 200, rng, sd))
        cov_s += [bool(a <= x <= b) for (a, b), x in zip(s_iv, truth)]
        cov_i += [bool(a <= x <= b) for (a, b), x in zip(i_iv, truth)]
    print(f"\ncoverage: ensemble draws {np.mean(cov_s):.1%}, independent draws {np.mean(cov_i):.1%}")
    assert 0.85 <= np.mean(cov_s) <= 1.0
    assert np.mean(cov_i) < np.mean(cov_s)


def test_the_log_jackknife_covers_a_known_truth_where_a_between_log_model_error_defeats_independent_draws():
    """A linear problem of five logs, each with its own model error along its own parameters' directions
    (plus noise within it): the fit absorbs that error, so draws of the residuals' own SD per feature miss
    it, while the delete-one-log jackknife (t with G - 1 degrees of freedom) covers the truth at about
    the stated rate."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(3)
    G, k, nf, nc = 5, 2, 8, 6
    cov_j, cov_i = [], []
    for _ in range(80):
        truth = rng.uniform(0.35, 0.65, k)
        C0, Jc = [], []
        for _g in range(G):
            J = rng.normal(size=(nf, k))
            err = J @ rng.normal(0, 0.03, k) + rng.normal(0, 0.01, nf)  # this log's model error
            C0.append(err + rng.normal(0, 0.02, (nc, nf)))
            Jc.append(np.repeat(J[None], nc, axis=0))
        lin0 = F.Linear(truth, np.arange(k), C0, Jc)
        zf = truth + lsq_linear(lin0.J, -lin0.r0, bounds=(-truth, 1 - truth)).x
        lin = F.Linear(zf, np.arange(k), [c + j.mean(axis=0) @ (zf - truth) for c, j in zip(C0, Jc)], Jc)
        sd = np.sqrt(np.sum(lin.r0**2) / (len(lin.r0) - k))  # the residuals' own scale (a Birge ratio's)
        iv_i = F._intervals(F.parametric_draws(lin, np.arange(k), 50, rng, [np.full(nf, sd)] * G))
        jk = F.cluster_jackknife(lin, np.arange(k))
        assert jk["G"] == G and jk["loo"].shape == (G, k)
        iv_j = F.jackknife_intervals(zf, jk)
        assert np.all(iv_j[:, 0] <= zf) and np.all(zf <= iv_j[:, 1])
        cov_j += [bool(a <= x <= b) for (a, b), x in zip(iv_j, truth)]
        cov_i += [bool(a <= x <= b) for (a, b), x in zip(iv_i, truth)]
    print(f"\ncoverage: log jackknife {np.mean(cov_j):.1%}, independent draws {np.mean(cov_i):.1%}")
    assert 0.88 <= np.mean(cov_j) <= 1.0
    assert np.mean(cov_i) < 0.8
    # fewer than three logs: no interval from the jackknife (the bounds)
    one = F.Linear(zf, np.arange(k), lin.C0[:2], lin.Jc[:2])
    assert np.array_equal(F.jackknife_intervals(zf, F.cluster_jackknife(one, np.arange(k))), [[0.0, 1.0]] * k)


def test_the_jackknife_inflation_is_one_when_the_logs_agree_with_the_bootstrap():
    rng = np.random.default_rng(0)
    draws = rng.normal(0.5, 0.01, (4000, 2))
    jk = {"G": 5, "centre": np.array([0.5, 0.5]), "loo": 0.5 + rng.normal(0, 0.01 / np.sqrt(4), (5, 2))}
    assert 0.2 < F.jackknife_inflation(draws, jk) < 3.0  # (G - 1) / G * sum d^2 over 4 dof: ~1, noisy
    wide = {**jk, "loo": 0.5 + 10 * (jk["loo"] - 0.5)}
    assert F.jackknife_inflation(draws, wide) == pytest.approx(100 * F.jackknife_inflation(draws, jk))
    iv = np.array([[0.48, 0.52], [0.49, 0.51]])
    assert np.allclose(F.inflated_intervals(np.array([0.5, 0.5]), iv, 4.0), [[0.46, 0.54], [0.48, 0.52]])
    assert np.allclose(F.inflated_intervals(np.array([0.5, 0.5]), iv, 0.5), iv)  # never narrower


def _result(name: str, covers: bool) -> dict:
    par = {"key": "fin_span_m", "identifiable": True, "covers": covers, "error_fraction_of_bounds": 0.1}
    par.update({"covers_independent": False, "covers_two_level_bootstrap": False})
    for m in F.INTERVAL_METHODS:
        par.update(
            {f"covers_{m}": covers if m == F.UNCALIBRATED_METHOD else False, f"identifiable_{m}": m != "profile"}
        )
    return {
        "interval_method": F.UNCALIBRATED_METHOD,
        "reaches_truth_first_starts": False,
        "search": {"stage1": {"local_searches": 4}},
        "set": name,
        "parameters": [par],
        "held_out": [{"file": "a", "fit": 0.1, "default": 0.2, "truth": 0.05}],
        "reaches_truth": True,
        "beats_default": True,
        **dict.fromkeys(("rms_fit", "rms_truth", "rms_default", "noise_floor_N", "discrepancy_N"), 0.1),
        **{"replay_error_sd_N": 0.04, "birge_ratio": 1.5, "evaluations": 10, "wall_s": 5.0},
    }


def test_the_coverage_rate_comes_with_its_chance_interval_and_studies_merge(tmp_path):
    lo, hi = C.wilson(38, 40)
    assert lo < 0.95 < hi and 0.8 < lo
    assert C.wilson(20, 40)[1] < 0.95 and C.wilson(0, 0) is None
    import json

    base = {"config": {"screen": 2}, "protocol": {"n_boot": 4}, "record": {"seed": 7}}
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({**base, "results": [_result("set01", True)]}))
    b.write_text(json.dumps({**base, "results": [_result("set00", False), _result("set02", True)]}))
    doc = S.merge([a, b], tmp_path / "m.json")
    assert [r["set"] for r in doc["results"]] == ["set00", "set01", "set02"]
    assert doc["summary"]["sets"] == 3 and doc["summary"]["coverage_identifiable"] == 2 / 3
    rates = doc["summary"]["interval_methods"]
    assert rates[F.UNCALIBRATED_METHOD]["covered"] == 2 and rates[F.UNCALIBRATED_METHOD]["identifiable"] == 3
    assert rates["parametric"]["covered"] == 0 and rates["profile"]["identifiable"] == 0
    b.write_text(json.dumps({**base, "record": {"seed": 8}, "results": [_result("set03", True)]}))
    with pytest.raises(ValueError, match="hidden seed"):
        S.merge([a, b], tmp_path / "m.json")
    # a fresh seed's sets, kept beside the study as its confirmation; the block reports both seeds
    c = tmp_path / "c.json"
    c.write_text(json.dumps({**base, "record": {"seed": 8}, "results": [_result("set00", True)]}))
    doc = S.merge([a], tmp_path / "m.json", confirmation=[c])
    assert doc["confirmation"]["summary"]["sets"] == 1 and doc["both_seeds"]["summary"]["sets"] == 2
    text = S.block(doc)
    assert "seed 8" in text and "| 8 | set00 |" in text and "| 7 | set01 |" in text
    assert "1 of 1 identifiable parameters (100%" in text
    with pytest.raises(ValueError, match="another seed"):
        S.merge([a], tmp_path / "m.json", confirmation=[b.with_name("a.json")])


def test_split_conformal_intervals_cover_fresh_draws_of_an_error_of_unknown_form():
    """Calibration scores from an error of a form no interval of one case sees (most cases near the truth,
    15 % off by a bias of three half-widths, as the fit is off where its logs share an error), each case
    with its own half-width: the factor's intervals cover about 95 % of fresh cases, where the normal
    rule from the same scores' mean square covers too few; too few scores give no finite factor."""
    rng = np.random.default_rng(7)

    def draw(n):
        h = rng.uniform(0.5, 2.0, n)
        bias = np.where(rng.uniform(size=n) < 0.15, rng.choice((-3.0, 3.0), n), 0.0)
        return h, h * (bias + rng.normal(0.0, 0.3, n))

    (h_cal, err_cal), (h_new, err_new) = draw(400), draw(20000)
    rows = [{"value": e, "truth": 0.0, "base": (-h, h)} for e, h in zip(err_cal, h_cal)]
    f = C.conformal_factor(C.scores(rows))
    covered = np.mean(np.abs(err_new) <= f * h_new)
    normal = np.mean(np.abs(err_new) <= 1.96 * np.sqrt(np.mean((err_cal / h_cal) ** 2)) * h_new)
    print(f"\nfactor {f:.2f}: covers {covered:.3f}; the normal rule {normal:.3f}")
    assert 0.93 <= covered <= 0.97
    assert normal < 0.9
    assert C.conformal_factor(np.ones(18)) == float("inf") and np.isfinite(C.conformal_factor(np.ones(19)))
    iv = C.calibrated_interval(0.5, (0.4, 0.6), 3.0, 0.0, 0.7)
    assert iv == pytest.approx([0.2, 0.7])


def test_the_calibrated_intervals_hold_on_the_stored_studys_held_out_seeds():
    """The committed study's calibration (each seed's sets scored with the other seed's factor, never
    their own) is what the code computes from its results, and its held-out coverage of the truth is
    consistent with the stated 95 % (the Wilson range of the rate contains it); so is the factor's coverage
    on the third seed's sets, fitted after it was fixed."""
    import json

    doc = json.loads(S.STUDY_JSON.read_text())
    c = doc["calibration"]
    assert c == json.loads(json.dumps(C.cross_check(doc)))
    b = C._bounds("ebt")
    other = {
        str(doc["record"]["seed"]): doc["confirmation"]["results"],
        str(doc["confirmation"]["record"]["seed"]): doc["results"],
    }
    for seed, x in c["seeds"].items():
        assert x["factor"] == C.conformal_factor(C.scores(C._rows(other[seed], b)))
    lo, hi = c["held_out_all"]["wilson95"]
    print(f"\nheld out: {c['held_out_all']['covered']} of {c['held_out_all']['n']}, Wilson {lo:.2f} - {hi:.2f}")
    assert c["held_out_all"]["n"] >= 100 and lo <= c["level"] <= hi
    assert C.load("ebt")["factor"] == c["factor"] and C.load("inertia") is None
    # the third seed, fitted after the factor was fixed: scored with that factor, and consistent with 95 %
    v = doc["validation"]["calibrated"]
    assert v == json.loads(json.dumps(C.validate(doc))) and v["factor"] == c["factor"]
    assert v["seed"] not in (doc["record"]["seed"], doc["confirmation"]["record"]["seed"])
    lo, hi = v["all"]["wilson95"]
    print(f"validation seed {v['seed']}: {v['all']['covered']} of {v['all']['n']}, Wilson {lo:.2f} - {hi:.2f}")
    assert v["all"]["n"] >= 50 and lo <= v["level"] <= hi
    assert C.load("ebt")["validation"]["all"] == v["all"]


def test_the_docs_fit_block_is_the_stored_study_of_ten_or_more_hidden_sets():
    """docs/logs_and_rig.md's fit-study block is what the committed study (data/rig/fit_study.json)
    renders, and that study covers at least 10 hidden sets drawn from one recorded seed."""
    import json

    from bcfrepl import blocks, paths

    doc = json.loads(S.STUDY_JSON.read_text())
    assert doc["summary"]["sets"] >= 10 and len(doc["results"]) == doc["summary"]["sets"]
    assert isinstance(doc["record"]["seed"], int)
    d = F.FitConfig()  # the numbers are for the fit a user gets by default
    assert (doc["config"]["screen"], doc["config"]["starts"], doc["config"]["max_iter"]) == (
        d.screen,
        d.starts,
        d.max_iter,
    )
    assert doc["config"].get("max_starts", d.starts) == d.max_starts and doc["config"].get("hops", 0) == d.hops
    text = (paths.ROOT / "docs" / "logs_and_rig.md").read_text()
    assert blocks.read(text, "fit-study") == S.block(doc)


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
    r = S.evaluate(tmp_path / "set00", F.FitConfig(seed=seed % 1000))  # the default search, as the study
    print(f"rms fit {r['rms_fit']:.3f} N, truth {r['rms_truth']:.3f} N, default {r['rms_default']:.3f} N")
    assert r["rms_fit"] <= r["rms_truth"] * (1 + S.REACH_MARGIN)
    assert r["rms_fit"] < r["rms_default"]
    assert r["held_out"] and all(np.isfinite(h["fit"]) and np.isfinite(h["default"]) for h in r["held_out"])


def test_local_minima_counts_converged_searches_that_end_in_another_minimum():
    def res(*runs):
        return {"search": {"stage1": {"local": [{"rms": r, "stop": s} for r, s in runs]}}}

    gain, out = "gain below 0.001", "max_iter"
    lm = S.local_minima(
        [
            res((0.02, gain), (0.05, gain), (0.2, out)),  # one converged above 1.5 x; the run out of steps not counted
            res((0.02, gain), (0.025, "no damped step lowers the residual")),  # none above
        ]
    )
    assert lm["converged"] == 4 and lm["in_another_minimum"] == 1 and lm["sets_with_another_minimum"] == 1
    assert lm["largest_ratio"] == pytest.approx(2.5)


def _report_stub() -> dict:
    """The least a fit report holds for :func:`format_report`."""
    return {
        "family": "ebt",
        "fitted_logs": ["a"],
        "held_out_logs": [],
        "rms_fit": 0.1,
        "evaluations": 3,
        "wall_s": 1.0,
        "parameters": [],
        "logs": [],
    }


def test_the_fit_report_says_when_the_search_stopped_on_its_budget():
    st = {"screen_start_rms": 1.0, "screen_best_rms": 0.5, "local_searches": 4, "local": []}
    rep = _report_stub()
    budget = F.format_report({**rep, "search": {"stage1": {**st, "stop": "budget of local searches spent"}}})
    assert "a lower one may exist; --max-starts" in budget
    agreed = F.format_report({**rep, "search": {"stage1": {**st, "stop": "the best end reached twice"}}})
    assert "--max-starts" not in agreed and "stop: the best end reached twice" in agreed


def test_a_third_seed_validates_the_calibration_it_never_was_part_of(tmp_path):
    """--validation: the sets of a third seed, joined beside the study and its confirmation, are scored with
    the factor of the other two seeds alone (what `bcfrepl rig fit` reports), and the factor stays theirs."""
    import json

    lo, hi = C._bounds("ebt")["fin_span_m"]
    rng = np.random.default_rng(3)

    def result(name, errs):
        r = _result(name, True)
        h = 0.01 * (hi - lo)
        r["parameters"] = [
            {
                **r["parameters"][0],
                "truth": lo + 0.5 * (hi - lo),
                "value": lo + 0.5 * (hi - lo) + e * h,
                f"ci95_{C.BASE}": [lo + 0.5 * (hi - lo) + e * h - h, lo + 0.5 * (hi - lo) + e * h + h],
            }
            for e in errs
        ]
        return r

    base = {"config": {"family": "ebt"}, "protocol": {"n_boot": 4}}
    files = {}
    for seed, errs in ((7, rng.normal(0, 1, 20)), (8, rng.normal(0, 1, 20)), (9, [0.5, 5.0, -0.2, 9.0])):
        files[seed] = tmp_path / f"s{seed}.json"
        files[seed].write_text(json.dumps({**base, "record": {"seed": seed}, "results": [result("set00", errs)]}))
    doc = S.merge([files[7]], tmp_path / "m.json", confirmation=[files[8]], validation=[files[9]])
    v = doc["validation"]["calibrated"]
    factor = C.conformal_factor(C.scores(C._rows(doc["results"] + doc["confirmation"]["results"], C._bounds("ebt"))))
    assert v["factor"] == factor == C.calibration(doc)["factor"] and v["calibrated_by_seeds"] == [7, 8]
    expect = sum(abs(e) <= factor for e in (0.5, 5.0, -0.2, 9.0))
    assert v["all"]["n"] == 4 and v["all"]["covered"] == expect < 4
    assert "Validation on a third seed (9" in S.block(doc)
    with pytest.raises(ValueError, match="another seed"):
        S.merge([files[7]], tmp_path / "m.json", confirmation=[files[8]], validation=[files[8]])
    with pytest.raises(ValueError, match="needs --confirmation"):
        S.merge([files[7]], tmp_path / "m.json", validation=[files[9]])


def test_the_fit_report_names_the_calibrations_validation_on_a_third_seed():
    rep = {**_report_stub(), "interval_method": "calibrated"}
    cal = {"base": "parametric", "factor": 3.5, "sets": 20, "from": "data/rig/fit_study.json"}
    val = {"seed": 9, "all": {"covered": 40, "n": 42}, "identifiable": {"covered": 5, "n": 5}}
    assert "they contain the truth for 40 of 42" in F.format_report({**rep, "calibration": {**cal, "validation": val}})
    assert "third seed" not in F.format_report({**rep, "calibration": cal})


def test_a_larger_budget_refits_the_missed_sets_and_counts_the_reach(tmp_path):
    """--larger-budget: runs with a larger max_starts over the sets the study missed; a set the default
    reached counts as reached; a run whose first searches start elsewhere (another screen) is refused."""
    import json

    def res(name, reaches, starts, ratio=1.0):
        r = _result(name, True)
        r["reaches_truth"], r["rms_fit"], r["rms_truth"] = reaches, ratio * 0.1, 0.1
        r["search"] = {"stage1": {"local_searches": len(starts), "local": [{"start_rms": x, "rms": x} for x in starts]}}
        return r

    cfg = {"screen": 2, "max_starts": 4}
    study = tmp_path / "s.json"
    study.write_text(
        json.dumps(
            {
                "config": cfg,
                "record": {"seed": 7},
                "results": [
                    res("set00", True, [0.3, 0.4]),
                    res("set01", False, [0.5, 0.6]),
                    res("set02", False, [1, 2]),
                ],
            }
        )
    )
    run = tmp_path / "r.json"
    run.write_text(
        json.dumps(
            {
                "config": {**cfg, "max_starts": 12},
                "record": {"seed": 7},
                "results": [res("set01", True, [0.5, 0.6, 0.7], 0.9)],
            }
        )
    )
    doc = S.merge([study], tmp_path / "m.json", larger_budget_runs=[run])
    (group,) = doc["larger_budgets"]
    lb = group["seeds"]["7"]
    assert (lb["reaches_default"], lb["refitted"], lb["reaches"], lb["not_refitted"]) == (1, 1, 2, ["set02"])
    assert group["max_starts"] == 12
    stored = json.loads(S.STUDY_JSON.read_text())
    text = S.block({**stored, "larger_budgets": doc["larger_budgets"]})
    assert "`--max-starts 12`" in text and "2 of 3 sets of seed 7 (1 refitted), 1 missed sets not refitted" in text
    # runs of two budgets: a group each, smallest first, each in the block
    run24 = tmp_path / "r24.json"
    run24.write_text(
        json.dumps(
            {
                "config": {**cfg, "max_starts": 24},
                "record": {"seed": 7},
                "results": [res("set01", True, [0.5, 0.6, 0.8], 0.8), res("set02", True, [1, 2, 3], 0.9)],
            }
        )
    )
    doc = S.merge([study], tmp_path / "m.json", larger_budget_runs=[run24, run])
    assert [g["max_starts"] for g in doc["larger_budgets"]] == [12, 24]
    assert doc["larger_budgets"][1]["seeds"]["7"]["reaches"] == 3
    text = S.block({**stored, "larger_budgets": doc["larger_budgets"]})
    assert "With 24 (`--max-starts 24`, the same refits) on 3 of 3 sets of seed 7 (2 refitted)" in text
    bad = tmp_path / "b.json"
    bad.write_text(
        json.dumps(
            {"config": {**cfg, "max_starts": 12}, "record": {"seed": 7}, "results": [res("set01", True, [0.55])]}
        )
    )
    with pytest.raises(ValueError, match="first searches differ"):
        S.merge([study], tmp_path / "m.json", larger_budget_runs=[bad])
    same = tmp_path / "same.json"
    same.write_text(json.dumps({"config": cfg, "record": {"seed": 7}, "results": [res("set01", True, [0.5])]}))
    with pytest.raises(ValueError, match="max_starts above"):
        S.merge([study], tmp_path / "m.json", larger_budget_runs=[same])


def test_the_truths_neighbourhood_is_replayed_seeded_and_reported(tmp_path):
    """truth_neighbourhood on a recorded set (two short thrust trials of a hidden set on the twin): a move
    of SD 0 is the truth itself (ratio 1); moves of SD 0.03 change the objective and are counted against
    the reach margin; the same seed gives the same ratios; merge refuses a recording of a seed it does not hold,
    and the block reports the neighbourhood's numbers."""
    draw = S.draw_hidden(1, seed=20261225)[0]
    root = tmp_path / "rec"
    _, logs = _record_twin(tmp_path, draw, seconds=3.0)
    (root / "set00").mkdir(parents=True)
    for p in logs:
        p.rename(root / "set00" / p.name)
    S.hidden_file(draw, root / "set00.hidden.json")
    cfg = F.FitConfig(held_out="none")
    a = S.truth_neighbourhood([root / "set00"], cfg, scales=(0.0, 0.03), draws=3, seed=5)
    b = S.truth_neighbourhood([root / "set00"], cfg, scales=(0.0, 0.03), draws=3, seed=5)
    assert a["sets"][0]["0"] == [1.0, 1.0, 1.0]
    assert a["sets"][0]["0.03"] == b["sets"][0]["0.03"]
    r = a["sets"][0]["0.03"]
    assert all(abs(x - 1.0) > 1e-6 for x in r)  # the moves change the replay
    assert a["0.03"] == {"median_ratio": float(np.median(r)), "above_margin": sum(x > 1 + S.REACH_MARGIN for x in r),
                         "n": 3}  # fmt: skip
    assert a["0"]["above_margin"] == 0
    # merge: only recordings of its seeds
    study = tmp_path / "s.json"
    study.write_text(json.dumps({"config": {"family": "ebt", "held_out": "none"}, "protocol": {},
                                   "record": {"seed": 7}, "results": []}))  # fmt: skip
    S.write_record_info(root, 8, 1)
    with pytest.raises(ValueError, match="no recording of a merged seed"), np.errstate(all="ignore"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the empty study's medians
            S.merge([study], tmp_path / "m.json", neighbourhood_dirs=[root])
    stored = json.loads(S.STUDY_JSON.read_text())
    text = " ".join(line for line in S.block({**stored, "truth_neighbourhood": a}).splitlines() if "narrow" in line)
    assert f"{a['0.03']['median_ratio']:.2f}" in text and "of 3 draws each (1 sets" in text


def test_hops_along_the_sloppiest_directions_leave_a_stalled_search_for_a_lower_minimum():
    """One local search from a poor screen stalls in a local minimum of the toy objective (several minima
    along each direction); up to three hop rounds from its end reach the truth's objective (0 here), never
    end above where they started, and stop after a round that lowers nothing. Without hops the search is
    the same as before (no hops field)."""
    truth, start, mask = np.array([0.8, 0.15, 0.6]), np.array([0.1, 0.9, 0.1]), np.ones(3, bool)
    stalled = 0
    for seed in range(4):
        cfg = F.FitConfig(screen=4, starts=1, max_starts=1, max_iter=8, seed=seed, hops=0)
        a = F.global_search(_Toy(truth), start, mask, cfg)
        b = F.global_search(_Toy(truth), start, mask, F.FitConfig(**{**cfg.__dict__, "hops": 3}))
        assert "hops" not in a and 1 <= len(b["hops"]) <= 3
        assert b["rms"] <= a["rms"] and b["rms"] < 1e-3
        assert all(h["rms"] <= h["start_rms"] for h in b["hops"])
        assert len(b["hops"]) == 3 or b["hops"][-1]["rms"] == b["hops"][-1]["start_rms"]
        stalled += a["rms"] > 0.01
    assert stalled >= 2  # the hops had work to do


def test_hop_runs_refit_the_missed_sets_with_the_same_search_and_count_the_reach(tmp_path):
    """--hop-runs: runs of the study's configuration with hops over sets it missed; a run with another
    max_starts as well is refused; the block reports the count."""

    def res(name, reaches, starts, ratio=1.0):
        r = _result(name, True)
        r["reaches_truth"], r["rms_fit"], r["rms_truth"] = reaches, ratio * 0.1, 0.1
        r["search"] = {"stage1": {"local_searches": len(starts), "local": [{"start_rms": x, "rms": x} for x in starts]}}
        r["evaluations"], r["wall_s"] = 300, 100.0
        return r

    cfg = {"screen": 2, "max_starts": 4}
    study = tmp_path / "s.json"
    study.write_text(json.dumps({"config": cfg, "record": {"seed": 7},
                                 "results": [res("set00", True, [0.3]), res("set01", False, [0.5, 0.6])]}))  # fmt: skip
    run = tmp_path / "r.json"
    run.write_text(json.dumps({"config": {**cfg, "hops": 3}, "record": {"seed": 7},
                               "results": [res("set01", True, [0.5, 0.6], 0.9)]}))  # fmt: skip
    doc = S.merge([study], tmp_path / "m.json", hop_runs=[run])
    hp = doc["hops"]["seeds"]["7"]
    assert (hp["reaches_default"], hp["refitted"], hp["reaches"]) == (1, 1, 2) and doc["hops"]["hops"] == 3
    stored = json.loads(S.STUDY_JSON.read_text())
    assert "(`--hops 3`:" in S.block(
        {**stored, "hops": doc["hops"]}
    ) and "2 of 2 sets of seed 7 (1 refitted)" in S.block({**stored, "hops": doc["hops"]})
    both = tmp_path / "both.json"
    both.write_text(json.dumps({"config": {**cfg, "hops": 3, "max_starts": 12}, "record": {"seed": 7},
                                "results": [res("set01", True, [0.5, 0.6])]}))  # fmt: skip
    with pytest.raises(ValueError, match="more than hops"):
        S.merge([study], tmp_path / "m.json", hop_runs=[both])

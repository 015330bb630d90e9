"""The distance to the iso-force set in the 3-lag space (bcfrepl.rl.evaluate), on cases with known answers."""

import numpy as np
import pytest

from bcfrepl.params import load_params
from bcfrepl.rl.evaluate import (
    distance_to_iso_force,
    eval_run,
    iso_force_lag,
    lag_force_map,
    mount_force_N,
    nearest_iso_force_point,
)

TARGET_N = 1.8
P = load_params("default")
N_MAP = 5  # a coarser map than the default 7: the simulator steps make the answer the same (to ~1e-4 rad)


@pytest.fixture(scope="module")
def psi_star():
    return iso_force_lag(TARGET_N, P)["psi_rad"]


def test_map_is_cached_and_matches_the_simulator(monkeypatch):
    import bcfrepl.mapping

    m = lag_force_map(P, n_per_axis=N_MAP)

    def no_simulation(*a, **k):
        raise AssertionError("the map was simulated again instead of read from bcfrepl.cache")

    with monkeypatch.context() as mp:
        mp.setattr(bcfrepl.mapping, "gait_map", no_simulation)
        again = lag_force_map(P, n_per_axis=N_MAP)
        with pytest.raises(AssertionError, match="simulated again"):  # another input is no cache hit
            lag_force_map(P.replace(fin_span_m=1.1 * P.fin_span_m), n_per_axis=N_MAP)
    np.testing.assert_array_equal(m["force_N"], again["force_N"])
    a = m["axis_rad"]
    idx = [(0, 0, 0), (1, 3, 2), (4, 2, 0)]
    F = mount_force_N([[a[i], a[j], a[k]] for i, j, k in idx], P)
    np.testing.assert_allclose([m["force_N"][i] for i in idx], F, rtol=1e-12)


def test_a_point_on_the_surface_is_at_distance_zero(psi_star):
    r = nearest_iso_force_point([psi_star] * 3, TARGET_N, P, n_per_axis=N_MAP)
    assert r["reachable"] and r["distance_rad"] < 2e-3
    assert r["near_diagonal"] and abs(r["nearest_mean_lag_rad"] - psi_star) < 2e-3
    assert r["nearest_rel_residual"] < 1e-3


def test_nearest_point_is_on_the_surface_and_locally_nearest():
    x0 = np.array([0.5, 1.2, 0.8])
    r = nearest_iso_force_point(x0, TARGET_N, P, n_per_axis=N_MAP)
    y = np.array(r["nearest_lags_rad"])
    assert abs(mount_force_N(y[None], P)[0] - TARGET_N) < 2e-3 * TARGET_N
    assert not r["near_diagonal"] and r["nearest_off_diagonal_rad"] > 0.2
    # closest-point condition: lags - nearest is parallel to the force gradient there
    h = 0.01
    F = mount_force_N(np.vstack([y + h * np.eye(3), y - h * np.eye(3)]), P)
    g = (F[:3] - F[3:]) / (2 * h)
    d = x0 - y
    assert abs(g @ d) / (np.linalg.norm(g) * np.linalg.norm(d)) > 0.995
    # no sampled surface point is nearer (the answer is the global nearest, not a local one)
    rng = np.random.default_rng(0)
    for _ in range(3):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        s = np.linspace(0.0, 1.5, 31)
        Fs = mount_force_N(x0 + s[:, None] * u, P) - TARGET_N
        j = np.flatnonzero(np.sign(Fs[:-1]) != np.sign(Fs[1:]))
        if len(j):
            assert s[j[0]] >= r["distance_rad"] - 0.05
    # starting on the answer returns the answer
    again = nearest_iso_force_point(y, TARGET_N, P, n_per_axis=N_MAP)
    assert again["distance_rad"] < 2e-3


def test_a_point_on_the_diagonal_agrees_with_the_1d_answer(psi_star):
    a = psi_star + 0.1
    r = distance_to_iso_force([a] * 3, TARGET_N, P, n_per_axis=N_MAP)
    assert abs(r["iso_force_lag_rad"] - psi_star) < 1e-9
    assert abs(r["diagonal_offset_rad"] - (psi_star - a)) < 3e-3  # the shift along the diagonal = the 1-D root
    assert r["lag_distance_rad"] <= np.sqrt(3) * 0.1 + 1e-3  # the nearest point is not farther than that
    assert 0.02 < r["lag_distance_rad"]
    assert r["surface"]["nearest_mean_lag_rad"] < a  # towards the 1-D root: smaller lags, more force


def test_unreachable_target():
    r = nearest_iso_force_point([0.5, 0.5, 0.5], 50.0, P, n_per_axis=N_MAP)
    assert r["reachable"] is False and "distance_rad" not in r
    with pytest.raises(ValueError, match="3 lags"):
        nearest_iso_force_point([0.5, 0.5], TARGET_N, P, n_per_axis=N_MAP)


def test_eval_run_reports_the_surface_for_three_lags(tmp_path):
    from bcfrepl.rl.train import config_for, train

    run = tmp_path / "run"
    train(config_for(TARGET_N, "smoke", seed=0, n_lags=3), run, progress=False)
    e = eval_run(run, TARGET_N)
    iso = e["iso_force"]
    assert len(iso["learned_lags_rad"]) == 3 and iso["learned_lags_rad"] == e["psi"]
    s = iso["surface"]
    assert s["reachable"] and iso["lag_distance_rad"] == s["distance_rad"]
    assert len(s["nearest_lags_rad"]) == 3 and s["nearest_rel_residual"] < 2e-3
    assert s["distance_rad"] <= iso["diagonal_shift_distance_rad"] + 1e-3


def test_a_run_is_evaluated_on_the_robot_it_was_trained_on(tmp_path, monkeypatch, capsys):
    """Train, let another set become ``default`` (as ``make calibrate`` may), evaluate: the run's
    own robot is used; naming the new default is refused with both digests (exit 2), on eval and
    on --resume; a run that records its set only by name needs --params."""
    import torch

    from bcfrepl import params as params_mod
    from bcfrepl.cli import main
    from bcfrepl.rl.run_files import CHECKPOINT
    from bcfrepl.rl.train import config_for, train

    run = tmp_path / "run"
    trained_on = params_mod.PRESETS["default"]
    train(config_for(TARGET_N, "smoke", seed=0, n_envs=4, max_iterations=1), run, progress=False)
    before = eval_run(run, TARGET_N, iso_force=False)
    assert before["params_digest"] == trained_on.digest()

    other = trained_on.replace(name="default", fin_span_m=1.2 * trained_on.fin_span_m)
    monkeypatch.setitem(params_mod.PRESETS, "default", other)
    after = eval_run(run, TARGET_N, iso_force=False)
    assert after == before  # the trained-on robot, not the new default
    with pytest.raises(ValueError, match=f"{trained_on.digest()}.*{other.digest()}"):
        eval_run(run, TARGET_N, iso_force=False, params=other)
    assert eval_run(run, TARGET_N, iso_force=False, params=trained_on.replace(name="same-robot")) == before

    capsys.readouterr()
    for argv in (["eval", str(run), "--params", "default", "--no-iso-force"], ["train", "--resume", str(run)]):
        if argv[0] == "train":
            argv += ["--params", "default", "--no-progress"]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and trained_on.digest() in err and other.digest() in err, err

    # a run saved before runs stored their set: its config names the set only
    ck = torch.load(run / CHECKPOINT, weights_only=False)
    ck["config"]["env"]["params"] = "default"
    del ck["config"]["env"]["params_digest"]
    torch.save(ck, run / CHECKPOINT)
    with pytest.raises(ValueError, match="only by name"):
        eval_run(run, TARGET_N, iso_force=False)
    assert eval_run(run, TARGET_N, iso_force=False, params=trained_on) == before
    # and the new default is another robot indeed: had it been used, the force would differ
    assert eval_run(run, TARGET_N, iso_force=False, params=other)["mean_force_N"] != before["mean_force_N"]

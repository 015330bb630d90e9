"""Training loop (bcfrepl.rl.train): determinism, resume, checkpoints; the CLI entry points."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from bcfrepl.params import load_params
from bcfrepl.rl.train import CHECKPOINT, TrainConfig, outcome, plateau_reached, train


def _cfg(**kw):
    return TrainConfig.make(2.5, "smoke", seed=kw.pop("seed", 3), n_envs=8, max_iterations=4, checkpoint_every=2, **kw)


def _params(run_dir):
    ck = torch.load(run_dir / CHECKPOINT, weights_only=False)
    return ck, {k: v for part in ("actor", "value") for k, v in ck["trpo"][part].items()}


def test_same_seed_gives_identical_checkpoint_and_other_seed_differs(tmp_path):
    train(_cfg(), tmp_path / "a", progress=False)
    train(_cfg(), tmp_path / "b", progress=False)
    train(_cfg(seed=4), tmp_path / "c", progress=False)
    cka, pa = _params(tmp_path / "a")
    _, pb = _params(tmp_path / "b")
    _, pc = _params(tmp_path / "c")
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)
    assert cka["iteration"] == 4 and len(cka["history"]) == 4
    assert (tmp_path / "a" / "summary.json").exists() and (tmp_path / "a" / "config.json").exists()


def test_resume_continues_exactly_where_a_killed_run_stopped(tmp_path):
    train(_cfg(), tmp_path / "full", progress=False)
    s = train(_cfg(), tmp_path / "part", progress=False, stop_after=2)  # "killed" after 2 iterations
    assert s["stop_reason"] == "stopped" and not (tmp_path / "part" / "summary.json").exists()
    assert torch.load(tmp_path / "part" / CHECKPOINT, weights_only=False)["iteration"] == 2
    train(_cfg(), tmp_path / "part", resume=True, progress=False)
    ckf, pf = _params(tmp_path / "full")
    ckp, pp = _params(tmp_path / "part")
    assert all(torch.equal(pf[k], pp[k]) for k in pf)
    assert [h["eval_force_N"] for h in ckf["history"]] == [h["eval_force_N"] for h in ckp["history"]]
    # the value optimiser's state came back too
    of, op = ckf["trpo"]["vf_optim"]["state"], ckp["trpo"]["vf_optim"]["state"]
    assert all(torch.equal(of[i]["exp_avg"], op[i]["exp_avg"]) for i in of)


def test_resume_refuses_a_different_config(tmp_path):
    train(_cfg(), tmp_path / "r", progress=False, stop_after=1)
    with pytest.raises(ValueError, match="different config"):
        train(_cfg(seed=9), tmp_path / "r", resume=True, progress=False)


def test_training_moves_the_lag_toward_the_target(tmp_path):
    """A short run from psi ~ 0 (F_a ~ 4 N) toward 2.5 N: the lag grows and the error falls,
    and the plateau rule, checked from the fourth iteration on, lets the improving run go on."""
    # on the two-coefficient quasi-steady set, whose F_a falls steeply from psi = 0 (the learner, not the model)
    cfg = TrainConfig.make(
        2.5,
        "quick",
        seed=0,
        n_envs=32,
        max_iterations=15,
        stop_patience=0,
        plateau_patience_iters=3,
        min_improvement_N=0.02,
        env_kw={"params": load_params("calibrated")},
    )
    s = train(cfg, tmp_path, progress=False)
    h = torch.load(tmp_path / CHECKPOINT, weights_only=False)["history"]
    assert s["stop_reason"] == "max_iterations" and len(h) == 15  # still improving: not stopped early
    assert s["out_of_reach_N"] == [] and outcome(s, 2.5) == "budget spent"
    assert h[0]["eval_force_N"][0] > 3.5  # it starts far above the target
    assert h[-1]["max_rel_error"] < h[0]["max_rel_error"] - 0.1
    assert h[-1]["eval_action"][0][0] > h[0]["eval_action"][0][0] + 0.1
    assert all(x["kl"] <= cfg.trpo.max_kl + 1e-9 for x in h)


def _hist(errors_N, target_N=2.0):
    """A training history whose evaluation errors |F_d - F_a| are ``errors_N`` (one target)."""
    return [{"eval_target_N": [target_N], "eval_force_N": [target_N - e]} for e in errors_N]


def test_plateau_rule_on_histories():
    flat = _hist([0.5, 0.4, 0.4, 0.4, 0.4])
    assert plateau_reached(flat, 3, 0.01)  # best 0.4 since iteration 2: no gain over the last 3
    assert not plateau_reached(flat[:4], 3, 0.01)  # the gain over the last 3 is 0.1
    assert not plateau_reached(flat[:3], 3, 0.01)  # fewer than patience + 1 iterations
    assert not plateau_reached(flat, 0, 0.01) and not plateau_reached(flat, None, 0.01)  # off
    assert not plateau_reached(_hist([0.5, 0.4, 0.3, 0.2, 0.1]), 3, 0.01)  # improving
    assert plateau_reached(_hist([0.5, 0.3, 0.6, 0.6, 0.6]), 2, 0.01)  # worse lately, no better than the best
    # two targets: one stuck, one still improving -> not a plateau
    two = [{"eval_target_N": [1.8, 4.2], "eval_force_N": [1.8 - e, 3.95]} for e in (0.5, 0.4, 0.3, 0.2)]
    assert not plateau_reached(two, 2, 0.01)
    # ... unless the improving one is already reached: within 5 % of 1.8 N on the last 2
    near = [{"eval_target_N": [1.8, 4.2], "eval_force_N": [1.8 - e, 3.95]} for e in (0.5, 0.08, 0.05, 0.02)]
    assert not plateau_reached(near, 2, 0.01)  # without the band: 1.8 N still improves
    assert plateau_reached(near, 2, 0.01, stop_rel_error=0.05, stop_patience=2)
    assert not plateau_reached(near, 2, 0.01, stop_rel_error=0.05, stop_patience=4)  # 0.5 N off 4 iterations ago
    assert not plateau_reached(near, 2, 0.01, stop_rel_error=0.01, stop_patience=2)  # 1 % not reached
    assert not plateau_reached(near, 2, 0.01, stop_rel_error=0.05, stop_patience=0)  # band off


def test_plateau_rule_stops_a_run_on_a_target_out_of_reach(tmp_path, capsys):
    """F_d = 8 N, about twice the largest F_a of the mount: the policy sits at psi = 0 (the
    most force) from the first iteration, its error never improves, and the plateau rule
    ends the run after patience + 1 iterations instead of the budget."""
    cfg = TrainConfig.make(8.0, "smoke", seed=0, n_envs=4, max_iterations=50, plateau_patience_iters=3)
    s = train(cfg, tmp_path, progress=False)
    assert s["stop_reason"] == "plateau" and s["iterations"] == 4
    assert s["out_of_reach_N"] == [8.0] and s["best_force_N"][0] < 0.95 * 8.0
    assert outcome(s, 8.0) == f"out of reach (best F_a {s['best_force_N'][0]:.3f} N)"
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["stop_reason"] == "plateau" and saved["out_of_reach_N"] == [8.0]
    assert json.loads((tmp_path / "config.json").read_text())["plateau_patience_iters"] == 3
    log = capsys.readouterr().err
    assert "plateau after 4 iterations" in log and "out of reach" in log


def _cli(*args, timeout=300):
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run(
        [sys.executable, "-m", "bcfrepl.cli", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.mark.parametrize(
    "args,msg",
    [
        (["train", "--target", "abc"], "--target"),
        (["train", "--target=-1:2"], "--target"),
        (["train", "--target", "2", "--profile", "huge"], "--profile"),
        (["eval", "/nonexistent/run"], "DIR"),
        (["sweep", "--freqs", "0"], "--freqs"),
        (["train", "--target", "2", "--plateau-patience", "-1"], "--plateau-patience"),
    ],
)
def test_cli_rejects_bad_input_with_one_line(args, msg):
    r = _cli(*args)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_train_then_eval_json(tmp_path):
    run = tmp_path / "run"
    r = _cli(
        "train",
        "--target",
        "2.5",
        "--profile",
        "smoke",
        "--plateau-patience",
        "0",
        "--out",
        str(run),
        "--json",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["iterations"] == 3 and (run / CHECKPOINT).exists()
    assert json.loads((run / "config.json").read_text())["plateau_patience_iters"] == 0  # the rule switched off
    r = _cli("eval", str(run), "--freq", "1.3", "--json", "--no-iso-force")
    assert r.returncode == 0, r.stderr
    e = json.loads(r.stdout)
    for k in (
        "target_N",
        "mean_force_N",
        "rel_error",
        "psi",
        "body_wavelength_cm",
        "track_wavelength_cm",
        "speed_cm_s",
    ):
        assert k in e
    assert e["freq_hz"] == 1.3 and len(e["psi"]) == 3 and e["target_N"] == 2.5
    assert np.isfinite(e["mean_force_N"]) and e["mean_force_N"] > 0


def test_goal_mode_networks_see_the_target_scaled_to_its_range():
    from tensordict import TensorDict

    from bcfrepl.rl.train import build, config_for

    goal = config_for((1.5, 4.3), "smoke", seed=0, n_envs=2)
    env, actor, value, _ = build(goal)
    net = actor.module[0].module
    obs = torch.tensor([[0.3, 0.3, 0.3, 1.5], [0.3, 0.3, 0.3, 4.3]])
    scaled = net.obs_scaling(obs)
    np.testing.assert_allclose(scaled[:, -1].numpy(), [-1.0, 1.0], atol=1e-6)  # F_d: range -> [-1, 1]
    np.testing.assert_allclose(scaled[:, :3].numpy(), obs[:, :3].numpy())  # lags unchanged
    loc = actor.module[0](TensorDict({"observation": obs}, [2]))["loc"]
    torch.testing.assert_close(loc, net.mlp(scaled))
    v = value(TensorDict({"observation": obs}, [2]))["state_value"]
    torch.testing.assert_close(v, value.module[1](scaled))
    # a fixed target: no scaling, the networks see F_d in N (and the saved keys are the plain MLPs')
    _, actor1, value1, _ = build(config_for(1.8, "smoke", seed=0, n_envs=2))
    assert actor1.module[0].module.obs_scaling.identity
    assert not any("scaling" in k for k in list(actor1.state_dict()) + list(value1.state_dict()))
    env.close()

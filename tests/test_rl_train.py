"""Training loop (bcfrepl.rl.train): determinism, resume, checkpoints; the CLI entry points."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from bcfrepl.rl.train import CHECKPOINT, TrainConfig, train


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
    """A short run from psi ~ 0 (F_a ~ 4 N) toward 2.5 N: the lag grows and the error falls."""
    # on the two-coefficient quasi-steady set, whose F_a falls steeply from psi = 0 (the learner, not the model)
    cfg = TrainConfig.make(
        2.5, "quick", seed=0, n_envs=32, max_iterations=15, stop_patience=0, env_kw={"params": "calibrated"}
    )
    train(cfg, tmp_path, progress=False)
    h = torch.load(tmp_path / CHECKPOINT, weights_only=False)["history"]
    assert h[0]["eval_force_N"][0] > 3.5  # it starts far above the target
    assert h[-1]["max_rel_error"] < h[0]["max_rel_error"] - 0.1
    assert h[-1]["eval_action"][0][0] > h[0]["eval_action"][0][0] + 0.1
    assert all(x["kl"] <= cfg.trpo.max_kl + 1e-9 for x in h)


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
    ],
)
def test_cli_rejects_bad_input_with_one_line(args, msg):
    r = _cli(*args)
    assert r.returncode == 2, r.stderr
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_cli_train_then_eval_json(tmp_path):
    run = tmp_path / "run"
    r = _cli("train", "--target", "2.5", "--profile", "smoke", "--out", str(run), "--json", "--no-progress")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["iterations"] == 3 and (run / CHECKPOINT).exists()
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

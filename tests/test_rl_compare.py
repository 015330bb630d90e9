"""Pieces of the sb3-contrib comparison (bcfrepl.rl.compare_sb3); the comparison itself is a benchmark."""

import numpy as np
import pytest
import torch

from bcfrepl.rl import compare_sb3 as C
from bcfrepl.rl.trpo import TRPOConfig


def test_gym_batch_env_collects_truncated_pendulum_episodes():
    from torchrl.collectors import Collector

    env = C.GymBatchEnv("Pendulum-v1", 2, seed=3)
    assert env.batch_size == torch.Size([2])
    col = Collector(
        env,
        lambda td: td.set("action", torch.zeros(2, 1)),
        frames_per_batch=2 * 210,
        total_frames=-1,
        auto_register_policy_transforms=False,
    )
    b = col.rollout()
    col.shutdown()
    assert b.shape == torch.Size([2, 210])
    trunc = b["next", "truncated"][..., 0]
    assert trunc[:, 199].all() and int(trunc.sum()) == 2  # the 200-step time limit, a truncation
    assert not b["next", "terminated"].any()
    # the step after the limit starts a new episode (its observation is a fresh reset, not the last state)
    assert not torch.allclose(b["observation"][:, 200], b["next", "observation"][:, 199])
    # seeded: env i starts from the seed + i reset of gymnasium
    import gymnasium as gym

    o, _ = gym.make("Pendulum-v1").reset(seed=4)
    np.testing.assert_allclose(b["observation"][1, 0].numpy(), o, atol=1e-6)


def test_sb3_hyperparameters_are_ours():
    pytest.importorskip("sb3_contrib")
    from sb3_contrib import TRPO

    cfg = TRPOConfig(max_kl=0.002, gamma=0.97, cg_iters=7, backtrack_coeff=0.7, max_backtracks=6, vf_epochs=3)
    venv = C.ThrustVecEnv(C._trpo_env_config(n_envs=4), seed=0)
    m = TRPO("MlpPolicy", venv, seed=0, device="cpu", **C.sb3_kwargs(cfg, n_envs=4, n_steps=1))
    assert (m.target_kl, m.gamma, m.gae_lambda, m.cg_max_steps, m.cg_damping) == (0.002, 0.97, 0.95, 7, 0.1)
    assert (m.line_search_shrinking_factor, m.line_search_max_iter, m.n_critic_updates) == (0.7, 6, 3)
    assert (m.n_steps * m.n_envs, m.batch_size, m.learning_rate) == (4, 1, cfg.vf_lr)
    lin = [x for x in m.policy.mlp_extractor.policy_net if isinstance(x, torch.nn.Linear)]
    assert [x.out_features for x in lin] == [64, 64] and isinstance(m.policy.mlp_extractor.policy_net[1], torch.nn.Tanh)
    np.testing.assert_allclose(m.policy.log_std.detach().numpy(), cfg.init_log_std)


def test_sb3_vec_env_is_the_batched_thrust_env():
    pytest.importorskip("stable_baselines3")
    from tensordict import TensorDict

    from bcfrepl.rl.env import ThrustEnv

    ec = C._trpo_env_config(n_envs=3)
    venv, env = C.ThrustVecEnv(ec, seed=5), ThrustEnv(ec, seed=5)
    o_v, td = venv.reset(), env.reset()
    np.testing.assert_array_equal(o_v, td["observation"].numpy())
    a = np.array([[0.2], [0.6], [1.4]], np.float32)
    venv.step_async(a)
    obs, rew, done, infos = venv.step_wait()
    nxt = env.step(TensorDict({"action": torch.as_tensor(a)}, [3]))["next"]
    np.testing.assert_array_equal(rew, nxt["reward"][:, 0].numpy())
    assert done.all()  # one-decision episodes: every slot ends and is reset at once, as sb3 expects
    np.testing.assert_array_equal(infos[1]["terminal_observation"], nxt["observation"][1].numpy())
    assert len(set(rew.tolist())) == 3  # the three lags give three forces

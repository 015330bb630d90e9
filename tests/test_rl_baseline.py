"""The DRL-only baseline's servo model (bcfrepl.rl.env mode="direct"): rate-limited joint commands."""

import numpy as np
import torch

from bcfrepl.rl.env import EnvConfig, ThrustEnv

DIRECT = dict(mode="direct", control_timestep_s=0.05, episode_steps=40, log_joint_cmd=True)


def _step(env, td, action):
    td["action"] = torch.as_tensor(np.asarray(action, np.float32))
    return env.step(td)["next"].clone()


def test_direct_commands_ramp_to_the_target_at_the_servo_speed():
    env = ThrustEnv(EnvConfig(n_envs=2, servo_speed_rad_s=6.0, **DIRECT), seed=0)
    td = env.reset()
    vdt = 6.0 * env.dt_s
    a = np.array([[1.2, -1.2, 0.1, 0.0], [0.0, 0.0, 0.0, -0.05]])
    out = _step(env, td, a)
    cmd = out["joint_cmd_rad"].double().numpy()  # (B, substeps, N)
    steps = np.diff(np.concatenate([np.zeros((2, 1, 4)), cmd], axis=1), axis=1)
    assert np.abs(steps).max() <= vdt + 1e-6  # never faster than the servo
    np.testing.assert_allclose(cmd[0, -1, :2], [25 * vdt, -25 * vdt], atol=1e-6)  # 25 steps of 2 ms: 0.3 rad
    np.testing.assert_allclose(cmd[0, -1, 2:], [0.1, 0.0], atol=1e-6)  # small targets reached, then held
    np.testing.assert_allclose(cmd[1, -1], a[1], atol=1e-6)
    # the observation carries the rate limiter's state (the command now) after q and 0.1 qd
    np.testing.assert_allclose(out["observation"][:, 8:12].numpy(), cmd[:, -1], atol=1e-6)
    # the next control step continues from where the command is, with no jump
    out2 = _step(env, out, -a)
    cmd2 = out2["joint_cmd_rad"].double().numpy()
    assert np.abs(cmd2[:, 0] - cmd[:, -1]).max() <= vdt + 1e-6
    assert np.abs(np.diff(cmd2, axis=1)).max() <= vdt + 1e-6


def test_random_direct_policies_stay_physical():
    """Random targets every 50 ms (an untrained policy) keep the forces finite and bounded."""
    env = ThrustEnv(EnvConfig(n_envs=4, **DIRECT), seed=0)
    td = env.reset()
    rng = np.random.default_rng(1)
    lo, hi = env.action_bounds()
    fmax = 0.0
    for _ in range(20):
        td = _step(env, td, rng.uniform(lo, hi, (4, 4)))
        assert torch.isfinite(td["observation"]).all()
        fmax = max(fmax, float(td["force_N"].max()))
    assert 0.0 < fmax < 20.0


def test_unlimited_speed_holds_the_target_as_the_command():
    env = ThrustEnv(EnvConfig(n_envs=1, servo_speed_rad_s=0.0, **DIRECT), seed=0)
    out = _step(env, env.reset(), [[0.4, -0.2, 0.0, 0.1]])
    np.testing.assert_allclose(
        out["joint_cmd_rad"][0].double().numpy(), np.tile([0.4, -0.2, 0.0, 0.1], (25, 1)), atol=1e-6
    )

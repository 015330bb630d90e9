"""The DRL-only baseline: TRPO commanding the joint angles directly, no CPG (claim 4 of Sec. 1.3, Sec. 6).

Same task, reward and TRPO as the DRL + CPG gaits: r = -(F_d - F_a)^2 with F_a the
mean |F| over the last 1 s (the cycle of the 1 Hz training frequency). What changes:
the action is the four joint-angle targets, held for one control step of
``control_timestep_s`` (50 ms: 20 Hz, a servo-bus rate; the paper gives none), and each
servo's command moves towards its target at most at the servo's speed (6 rad/s, a 15 kg cm
hobby servo at no load; ``EnvConfig.servo_speed_rad_s``): the command is continuous, as a
real servo's shaft is, and a random early policy cannot jerk the body by 2.4 rad in one
2 ms step (holding the raw target as the command did, and went numerically unstable). A
1 Hz, 0.3 rad sine needs 1.9 rad/s at most, so the limit does not forbid the CPG's gaits;
it forbids only steps. The observation adds the joint angles, velocities and the current
servo commands to the measured lags and F_d (without an oscillator the policy must read
the state of its body, and of its servos, to produce a rhythm). Episodes are 3 s
(60 decisions), gamma 0.99 over them.

What is measured (``run_baseline``), per target, on the deterministic policy:

- F_a and its relative error; the tail-beat frequency (fin-tip crossings of the body
  axis, ``analysis.kinematics.tail_beat_frequency``) and the measured lags: does the
  policy oscillate at all, at which frequency, and do distinct gaits emerge per target;
- a frequency change after training: the DRL-only policy has no frequency input, so the
  only handle is its control rate. We run it with the control step scaled by
  1/0.7 ... 1/1.6 (the frequencies of Sec. 6.1) and report the tail-beat frequency and
  F_a that result, beside the DRL + CPG policy where the frequency is one CPG parameter.

The numbers are computed, never typed here: notebook 03_4 writes the per-target result and
the frequency change (``figures/sec1_3_drl_only_baseline.csv``, training times under
``figures/timings/``), and ``make readme`` puts the table into docs/training.md; ``bcfrepl
baseline --targets 1.8,3.0 --json`` prints the same record for any profile.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..analysis import kinematics as kin
from ..model import midline_arclength_m
from .env import ThrustEnv
from .train import TrainConfig, deterministic_action, train

CONTROL_TIMESTEP_S = 0.05
EPISODE_STEPS = 60


def baseline_config(target_N: float, profile: str = "quick", seed: int = 0) -> TrainConfig:
    """TRPO on the direct-joint env; quick: 60 iterations, full: 300 (no early stop: neither
    the convergence nor the plateau rule)."""
    iters = {"smoke": 2, "quick": 60, "full": 300}[profile]
    return TrainConfig.make(
        target_N,
        profile,
        seed,
        n_envs=16 if profile == "smoke" else 32,
        max_iterations=iters,
        stop_patience=0,
        plateau_patience_iters=0,
        env_kw=dict(
            mode="direct", control_timestep_s=CONTROL_TIMESTEP_S, episode_steps=EPISODE_STEPS, log_joint_cmd=False
        ),
    )


@torch.no_grad()
def rollout_direct(actor, config: TrainConfig, target_N: float, seconds: float = 6.0, time_scale: float = 1.0) -> dict:
    """Run the deterministic DRL-only policy from rest for ``seconds``; the control step is
    ``time_scale`` x the trained one (a slower or faster policy clock)."""
    c = config.env
    dt_ctrl = c.control_timestep_s * time_scale
    n = int(round(seconds / dt_ctrl))
    env = ThrustEnv(c.with_(n_envs=1, episode_steps=10**6, control_timestep_s=dt_ctrl, log_joint_cmd=True), seed=0)
    env.fixed_targets = np.array([target_N])
    td = env.reset()
    mids, heads, forces, cmds, qs = [], [], [], [], []
    for _ in range(n):
        td["action"] = deterministic_action(actor, td)
        env._apply_action(td["action"].double().numpy())
        tr, cmd = env._run(env.substeps)  # step by hand to keep the midline
        env._record(tr)
        env._steps += 1
        fa, lags = env.measured()
        td = env._out(fa, lags, cmd)
        mids.append(tr.midline_xyz_m[0, :, :, :2])
        heads.append(tr.head_xy_m[0])
        forces.append(tr.mount_force_N[0])
        cmds.append(cmd[0])
        qs.append(tr.joint_pos_rad[0])
    mid = np.concatenate(mids)
    F = np.concatenate(forces)
    t = env.dt_s * (np.arange(len(F)) + 1)
    last = t > seconds - 2.0  # the last 2 s
    ml = kin.Midline(t[last], mid[last], np.array(midline_arclength_m(env.params)), np.concatenate(heads)[last])
    q = np.concatenate(cmds)[last]
    qpos = np.concatenate(qs)[last]
    fhz = float(kin.tail_beat_frequency(ml))
    lags = kin.phase_lags(qpos, t[last], fhz).tolist() if np.isfinite(fhz) and fhz > 0 else None
    return {
        "target_N": float(target_N),
        "time_scale": time_scale,
        "force_N": float(np.sqrt((F[t > seconds - 1.0] ** 2).sum(-1)).mean()),
        "tail_beat_hz": fhz,
        "lags_rad": lags,
        "joint_cmd_std_rad": np.std(q, axis=0).tolist(),
        "joint_amp_rad": (0.5 * (qpos.max(0) - qpos.min(0))).tolist(),
    }


def run_baseline(
    targets=(1.8, 2.5),
    profile: str = "quick",
    seed: int = 0,
    out_dir="runs/baseline",
    progress: bool = True,
    time_scales=(1 / 0.7, 1.0, 1 / 1.3, 1 / 1.6),
) -> dict:
    """Train the DRL-only policy for each target and measure what it learned (module doc)."""
    out = {"targets_N": list(targets), "profile": profile, "seed": seed, "per_target": []}
    for t in targets:
        cfg = baseline_config(float(t), profile, seed)
        run = Path(out_dir) / f"direct__{t:g}N__{profile}__seed{seed}"
        s = train(cfg, run, progress=progress)
        actor = s.pop("actor")
        rows = [rollout_direct(actor, cfg, float(t), time_scale=k) for k in time_scales]
        base = rows[list(time_scales).index(1.0)] if 1.0 in time_scales else rows[0]
        out["per_target"].append(
            {
                "target_N": float(t),
                "train_wall_s": s["wall_s"],
                "iterations": s["iterations"],
                "train_eval_force_N": s.get("eval_force_N"),
                "force_N": base["force_N"],
                "rel_error": abs(base["force_N"] - t) / abs(t),
                "tail_beat_hz": base["tail_beat_hz"],
                "joint_cmd_std_rad": base["joint_cmd_std_rad"],
                "joint_amp_rad": base["joint_amp_rad"],
                "lags_rad": base["lags_rad"],
                "frequency_change": [
                    {"policy_clock_x": 1 / r["time_scale"], "tail_beat_hz": r["tail_beat_hz"], "force_N": r["force_N"]}
                    for r in rows
                ],
            }
        )
    return out

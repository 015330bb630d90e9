"""Benchmarks of the DRL side (not tests): collection throughput vs raw MuJoCo, wall time per gait.

``python -c "from bcfrepl.rl import bench; bench()"`` (``make bench`` calls it). Timings on
a shared machine are noisy: every number is the median of ``repeats`` runs, and the two
sides of a ratio are measured interleaved in one process.

1. Collection throughput (issue target: >= 70 % of raw stepping): physics steps/s of
   TorchRL's ``Collector`` on :class:`ThrustEnv` (policy, CPG, reward, observation and
   TensorDict plumbing included) against ``mujoco.batch.Batch.rollout`` of the same
   model and batch size with precomputed controls, both on every core.
2. Wall time per gait, quick profile (stop at 5 %) and, with ``full=True``, full (1 %):
   the paper's three force targets (bcfrepl.paper.FORCE_TARGETS_N) at 1 Hz, delta = 0.001.
3. sb3-contrib's TRPO against ours, when ``sb3_contrib`` is installed (optional extra
   ``bench``, in environment.lock): same budget and hyperparameters on Pendulum-v1 and
   the thrust task, five seeds, medians (:func:`bench_sb3`, :mod:`bcfrepl.rl.compare_sb3`).
"""

from __future__ import annotations

import time

import numpy as np

from .. import paper


def bench_throughput(n_envs: int = 32, repeats: int = 5, nthread: int = 0) -> dict:
    """Physics steps/s: Collector on ThrustEnv vs raw mujoco.batch rollout (same model, batch, cores)."""
    import mujoco
    import mujoco.batch
    import torch
    from torchrl.collectors import Collector

    from ..model import make_model
    from ..params import load_params
    from .env import EnvConfig, ThrustEnv
    from .trpo import TRPOConfig, make_actor

    torch.set_num_threads(1)
    env = ThrustEnv(EnvConfig(n_envs=n_envs, nthread=nthread), seed=0)
    actor = make_actor(env.obs_dim, env.action_dim, TRPOConfig(), spec=env.action_spec)
    col = Collector(env, actor, frames_per_batch=n_envs, total_frames=-1, auto_register_policy_transforms=False)
    nsteps = env.substeps
    model = make_model(load_params("default"), "thrust")
    raw = mujoco.batch.Batch(model, n_envs, nthread=nthread, persistent=False)
    t = np.arange(nsteps) * model.opt.timestep
    ctrl = np.zeros((n_envs, nsteps, model.nu))
    ctrl[..., :4] = 0.3 * np.sin(2 * np.pi * t[None, :, None] - 0.8 * np.arange(4))
    ours, theirs = [], []
    col.rollout()  # warm-up
    for _ in range(repeats):
        raw.reset()
        t0 = time.perf_counter()
        raw.rollout(nsteps, ctrl, record=("sensordata",))
        theirs.append(n_envs * nsteps / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        col.rollout()
        ours.append(n_envs * nsteps / (time.perf_counter() - t0))
    col.shutdown()
    o, r = float(np.median(ours)), float(np.median(theirs))
    return {"n_envs": n_envs, "collector_steps_per_s": o, "raw_batch_steps_per_s": r, "ratio": o / r}


#: the paper's three force targets, N (Sec. 5.1, from bcfrepl.paper)
PAPER_TARGETS_N = tuple(paper.FORCE_TARGETS_N.values())


def bench_gaits(targets=PAPER_TARGETS_N, profile: str = "quick", seed: int = 0) -> list[dict]:
    """Wall time and final error of one training run per target."""
    from .train import config_for, train

    rows = []
    for t in targets:
        s = train(config_for((t, t), profile, seed, 1), None, progress=False)
        rows.append(
            {
                "target_N": t,
                "profile": profile,
                "iterations": s["iterations"],
                "wall_s": s["wall_s"],
                "reached_5pct": s["reached_5pct"],
                "reached_1pct": s["reached_1pct"],
                "final_force_N": s["eval_force_N"][0],
                "final_rel_error": s["final_max_rel_error"],
                "final_psi_rad": s["eval_action"][0],
            }
        )
    return rows


def bench(full: bool = False) -> dict:
    """Run and print every benchmark of this module."""
    out = {"throughput": bench_throughput()}
    tp = out["throughput"]
    print(
        f"[rl] collection: Collector+ThrustEnv {tp['collector_steps_per_s'] / 1e3:.0f} k steps/s, raw "
        f"mujoco.batch {tp['raw_batch_steps_per_s'] / 1e3:.0f} k steps/s: {100 * tp['ratio']:.0f} % "
        f"(target >= 70 %), n_envs {tp['n_envs']}"
    )
    for prof in ("quick", "full") if full else ("quick",):
        rows = bench_gaits(profile=prof)
        out[f"gaits_{prof}"] = rows
        for r in rows:
            print(
                f"[rl] {prof:5s} F_d {r['target_N']:.1f} N: {r['wall_s']:6.1f} s, {r['iterations']} it, "
                f"F_a {r['final_force_N']:.3f} N ({100 * r['final_rel_error']:.1f} %), 5 % at {r['reached_5pct']}"
            )
    try:
        import sb3_contrib  # noqa: F401
    except ModuleNotFoundError:
        print("[rl] sb3-contrib comparison skipped: sb3_contrib is not installed (optional extra 'bench')")
    else:
        out["sb3"] = bench_sb3()
    return out


def bench_sb3(tasks=("Pendulum-v1", "Pendulum-v1/8envs", "thrust"), seeds=(0, 1, 2, 3, 4)) -> dict:
    """Ours vs sb3-contrib's TRPO, same budget and hyperparameters (:mod:`bcfrepl.rl.compare_sb3`;
    ~7 min on 2 quiet cores with the default budgets, 12 min under load); prints the side-by-side
    table."""
    from .compare_sb3 import compare

    r = compare(tasks=tasks, seeds=seeds, progress=False)
    return {"seeds": r["seeds"], "summary": r["summary"]}


if __name__ == "__main__":
    bench()

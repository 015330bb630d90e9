"""Our TRPO against sb3-contrib's, same budget and hyperparameters (a benchmark, not a test; Sec. 3.1).

``compare()`` trains both implementations on each task for the same number of
environment steps (policy decisions) with the same hyperparameters, for several seeds,
and reports the final return of the deterministic policy (its mean action) on a fixed
evaluation and the wall time of training, medians over seeds. ``make bench`` runs it
through :func:`bcfrepl.rl.bench.bench`; it needs the optional extra ``bench``
(``pip install -e .[bench]``; pinned in environment.lock).

Hyperparameters mapped one to one (ours :class:`TRPOConfig` -> sb3-contrib ``TRPO``):
``max_kl`` -> ``target_kl``; ``gamma``; ``gae_lambda``; ``cg_iters`` -> ``cg_max_steps``;
``cg_damping``; ``backtrack_coeff`` -> ``line_search_shrinking_factor``;
``max_backtracks`` -> ``line_search_max_iter``; ``vf_lr`` -> ``learning_rate``;
``vf_epochs`` -> ``n_critic_updates``; batch / ``vf_minibatches`` -> ``batch_size``;
``normalize_advantage``; network 2 x 64 tanh for policy and value (``net_arch``,
``activation_fn``); ``init_log_std`` -> ``log_std_init``. The batch of one update is
``n_envs x n_steps`` in both. Remaining differences, not hyperparameters: sb3 takes
KL(new || old) and ours KL(old || new) (equal to second order, the same trust region);
sb3's Adam has eps 1e-5. Both initialise the networks orthogonally (hidden gain sqrt(2),
policy head 0.01, value head 1: ours ``TRPOConfig.init``).

Tasks:

- ``"Pendulum-v1"`` (gymnasium): both sides step the same ``n_envs`` gymnasium envs in
  one process, one after the other (sb3: ``DummyVecEnv``; ours: :class:`GymBatchEnv`, a
  thin TorchRL ``EnvBase`` with ``batch_size=[n_envs]`` through TorchRL's ``Collector``).
  Two layouts of the same 2048-step batch: 32 envs x 64 steps (``"Pendulum-v1"``) and
  8 envs x 256 steps (``"Pendulum-v1/8envs"``, four times the TorchRL steps per sample).
  Hyperparameters: delta 0.01 and gamma 0.9 (sb3's default target_kl and the RL-zoo's
  Pendulum gamma: with the paper's delta 0.001 neither side learns Pendulum within the
  benchmark's budget), log-std 0. Evaluation: 10 episodes of 200 steps from fixed seeds,
  mean undiscounted return (about -1200 for a random policy, about -150 solved).
- ``"thrust"``: our thrust task with the paper's hyperparameters (delta 0.001, gamma 0.99,
  F_d = 1.8 N, one shared lag, one-decision episodes: :mod:`bcfrepl.rl.env`). sb3 sees the
  same batched :class:`bcfrepl.rl.env.ThrustEnv` (``n_envs`` models stepped natively in
  parallel by ``mujoco.batch``) through :class:`ThrustVecEnv`, an sb3 ``VecEnv`` adapter,
  so both pay the same physics cost and the difference is the learning side. Ours runs the
  same loop as on Pendulum (``Collector`` + :class:`TRPO` update; ``bcfrepl train`` adds a
  per-iteration evaluation for its stopping rule, which sb3 has no counterpart of). Evaluation: the deterministic
  decision from rest at the fixed initial lag of ``train.make_eval_env``; return
  -(F_d - F_a)^2 (N^2), F_a reported beside it.

Not a hyperparameter of sb3-contrib: ours shrinks a line-search trial rejected for its KL
to the fraction the quadratic model puts at 0.98 delta (``kl_rescale_margin``) instead of
by 0.8. The second-order step overshoots the exact KL(old || new) by a few % whenever the
std shrinks, and sb3 (which measures KL(new || old), below the quadratic model there)
rarely meets that case; shrinking by 0.8 there costs a step of the mean, so the rescaled
trial keeps the two implementations moving the mean at the same pace.

The results are computed, never typed here: notebook 03_1 runs ``compare`` in its profile's
budget and writes ``figures/table_trpo_vs_sb3.md`` (returns; ``make readme`` copies it into
docs/training.md) and ``figures/timings/trpo_vs_sb3.csv`` (wall times); ``make bench`` and
``compare(seeds=range(5))`` run the benchmark's tasks and seeds. On the thrust task both
sides step the same env, so the comparison of wall times there measures the learning side's
overhead only; the physics is the same.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

#: per task: TRPOConfig overrides, parallel envs, steps per env per update, default budget (env steps)
_PENDULUM = dict(gym_id="Pendulum-v1", trpo=dict(max_kl=0.01, gamma=0.9, init_log_std=0.0), budget_steps=65_536)
TASKS = {
    # batch 2048 = 32 envs x 64 steps: the batched regime the project's env is built for
    "Pendulum-v1": dict(_PENDULUM, n_envs=32, n_steps=64),
    # the same batch from 8 envs x 256 steps: 4 x more TorchRL steps per sample (overhead-bound)
    "Pendulum-v1/8envs": dict(_PENDULUM, n_envs=8, n_steps=256),
    "thrust": dict(trpo=dict(), n_envs=32, n_steps=1, budget_steps=32 * 60, target_N=1.8),
}
EVAL_SEEDS = tuple(range(10_000, 10_010))  #: Pendulum evaluation episodes (fixed, the same for both)


def _trpo_config(task: str, **overrides):
    from .trpo import TRPOConfig

    return TRPOConfig(**{**TASKS[task]["trpo"], **overrides})


def _thrust_train_config(seed: int = 0, n_envs: int | None = None, trpo=None):
    """The thrust task's TrainConfig in the comparison (``bcfrepl train``'s for F_d = 1.8 N)."""
    from .train import config_for

    spec = TASKS["thrust"]
    n = n_envs or spec["n_envs"]
    tc = config_for(spec["target_N"], "quick", seed)
    kw = dict(n_envs=n, env=tc.env.with_(n_envs=n))
    if trpo is not None:
        kw["trpo"] = trpo
    return dataclasses.replace(tc, **kw)


def _trpo_env_config(n_envs: int | None = None):
    """The thrust EnvConfig both sides train on."""
    return _thrust_train_config(0, n_envs).env


def sb3_kwargs(cfg, n_envs: int, n_steps: int) -> dict:
    """sb3-contrib ``TRPO`` keyword arguments equal to our :class:`TRPOConfig` (module doc)."""
    from torch import nn

    act = {"tanh": nn.Tanh, "relu": nn.ReLU}[cfg.activation]
    batch = n_envs * n_steps
    return dict(
        n_steps=n_steps,
        batch_size=max(1, batch // cfg.vf_minibatches),
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        target_kl=cfg.max_kl,
        cg_max_steps=cfg.cg_iters,
        cg_damping=cfg.cg_damping,
        line_search_shrinking_factor=cfg.backtrack_coeff,
        line_search_max_iter=cfg.max_backtracks,
        n_critic_updates=cfg.vf_epochs,
        learning_rate=cfg.vf_lr,
        normalize_advantage=cfg.normalize_advantage,
        policy_kwargs=dict(
            net_arch=dict(pi=list(cfg.hidden), vf=list(cfg.hidden)), activation_fn=act, log_std_init=cfg.init_log_std
        ),
    )


# --- a thin batched TorchRL env over gymnasium envs ------------------------------------------
def GymBatchEnv(env_id: str, n_envs: int, seed: int = 0):
    """``n_envs`` gymnasium envs as one TorchRL env with ``batch_size=[n_envs]`` (stepped in a loop,
    partial resets of the finished ones, time limits reported as ``truncated``)."""
    import gymnasium as gym
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase

    class _GymBatchEnv(EnvBase):
        batch_locked = True

        def __init__(self):
            super().__init__(device="cpu", batch_size=torch.Size([n_envs]))
            self.envs = [gym.make(env_id) for _ in range(n_envs)]
            osp, asp = self.envs[0].observation_space, self.envs[0].action_space
            B, f32 = n_envs, torch.float32
            self.obs_dim, self.action_dim = int(np.prod(osp.shape)), int(np.prod(asp.shape))
            self.action_spec = Bounded(
                low=torch.tensor(asp.low, dtype=f32).expand(B, -1).clone(),
                high=torch.tensor(asp.high, dtype=f32).expand(B, -1).clone(),
                shape=(B, self.action_dim),
                dtype=f32,
            )
            self.observation_spec = Composite(observation=Unbounded((B, self.obs_dim), dtype=f32), shape=(B,))
            self.reward_spec = Unbounded((B, 1), dtype=f32)
            self.done_spec = Composite(
                {k: Categorical(2, shape=(B, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")},
                shape=(B,),
            )
            self._obs = np.zeros((B, self.obs_dim), np.float32)
            self._seed = seed

        def _set_seed(self, s):
            self._seed = s

        def _reset(self, td=None, **kw):
            ids = range(n_envs)
            if td is not None and "_reset" in td.keys():
                ids = np.flatnonzero(td["_reset"].reshape(n_envs).numpy()) if td["_reset"].any() else ids
            for i in ids:
                s = None
                if self._seed is not None:  # the first reset after seeding: env i gets seed + i
                    s = int(self._seed) + int(i)
                o, _ = self.envs[i].reset(seed=s)
                self._obs[i] = o
            self._seed = None
            z = torch.zeros(n_envs, 1, dtype=torch.bool)
            return TensorDict(
                {
                    "observation": torch.as_tensor(self._obs.copy()),
                    "done": z,
                    "terminated": z.clone(),
                    "truncated": z.clone(),
                },
                [n_envs],
            )

        def _step(self, td):
            a = td["action"].numpy()
            r = np.zeros(n_envs, np.float32)
            term, trunc = np.zeros(n_envs, bool), np.zeros(n_envs, bool)
            for i, e in enumerate(self.envs):
                o, r[i], term[i], trunc[i], _ = e.step(a[i])
                self._obs[i] = o
            t, u = torch.as_tensor(term)[:, None], torch.as_tensor(trunc)[:, None]
            return TensorDict(
                {
                    "observation": torch.as_tensor(self._obs.copy()),
                    "reward": torch.as_tensor(r)[:, None],
                    "done": t | u,
                    "terminated": t,
                    "truncated": u,
                },
                [n_envs],
            )

    return _GymBatchEnv()


def ThrustVecEnv(env_config, seed: int = 0):
    """The batched :class:`bcfrepl.rl.env.ThrustEnv` as a stable-baselines3 ``VecEnv`` (one
    VecEnv slot per simulation; finished episodes reset at once, as sb3 expects)."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.vec_env import VecEnv
    from tensordict import TensorDict

    from .env import ThrustEnv

    class _ThrustVecEnv(VecEnv):
        def __init__(self):
            self.env = ThrustEnv(env_config, seed=seed)
            lo, hi = self.env.action_bounds()
            obs_space = gym.spaces.Box(-np.inf, np.inf, (self.env.obs_dim,), np.float32)
            act_space = gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
            super().__init__(env_config.n_envs, obs_space, act_space)
            self._a = None

        def reset(self):
            return self.env.reset()["observation"].numpy()

        def step_async(self, actions):
            self._a = np.asarray(actions, np.float32)

        def step_wait(self):
            n = self.num_envs
            nxt = self.env.step(TensorDict({"action": torch.as_tensor(self._a)}, [n]))["next"]
            obs = nxt["observation"].numpy().copy()
            rew = nxt["reward"][:, 0].numpy().copy()
            done = nxt["done"][:, 0].numpy().copy()
            infos = [{} for _ in range(n)]
            if done.any():
                for i in np.flatnonzero(done):
                    infos[i] = {"terminal_observation": obs[i].copy(), "TimeLimit.truncated": False}
                r = self.env.reset(TensorDict({"_reset": torch.as_tensor(done)[:, None]}, [n]))
                obs[done] = r["observation"].numpy()[done]
            return obs, rew, done, infos

        def seed(self, seed=None):
            if seed is not None:
                self.env.set_seed(int(seed), static_seed=True)
            return [seed] * self.num_envs

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.env, attr_name, None)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.env, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kw):
            return [getattr(self.env, method_name)(*args, **kw)] * len(self._get_indices(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

    return _ThrustVecEnv()


# --- evaluations (the same for both sides; policy: obs (B, n) float32 -> action (B, m)) --------
def eval_pendulum(policy, env_id: str = "Pendulum-v1", seeds=EVAL_SEEDS) -> float:
    """Mean undiscounted return of the deterministic ``policy`` over fixed-seed episodes."""
    import gymnasium as gym

    env = gym.make(env_id)
    lo, hi = env.action_space.low, env.action_space.high
    rets = []
    for s in seeds:
        o, _ = env.reset(seed=int(s))
        ret, done = 0.0, False
        while not done:
            a = np.clip(np.asarray(policy(o[None].astype(np.float32)), np.float64)[0], lo, hi)
            o, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        rets.append(ret)
    return float(np.mean(rets))


def eval_thrust(policy, train_config) -> dict:
    """Return -(F_d - F_a)^2 and F_a of the deterministic decision from rest (``make_eval_env``)."""
    import torch
    from tensordict import TensorDict

    from .train import make_eval_env

    env = make_eval_env(train_config)
    td = env.reset()
    a = np.asarray(policy(td["observation"].numpy()), np.float32)
    nxt = env.step(TensorDict({**td.to_dict(), "action": torch.as_tensor(a)}, td.batch_size))["next"]
    fa, fd = float(nxt["force_N"][0, 0]), float(env.target[0])
    return {"return": -((fd - fa) ** 2), "force_N": fa, "target_N": fd, "rel_error": abs(fa - fd) / abs(fd)}


def _mean_policy(actor):
    import torch
    from tensordict import TensorDict

    def f(obs):
        with torch.no_grad():
            o = torch.as_tensor(obs, dtype=torch.float32)
            return actor.module[0](TensorDict({"observation": o}, [o.shape[0]]))["loc"].numpy()

    return f


# --- one run per side -----------------------------------------------------------------------
def run_ours(task: str, seed: int, budget_steps: int, **trpo_overrides) -> dict:
    """Train our TRPO for ``budget_steps`` env steps; final deterministic return and wall time."""
    import torch
    from torchrl.collectors import Collector

    from .trpo import TRPO, make_actor, make_value

    spec = TASKS[task]
    cfg = _trpo_config(task, **trpo_overrides)
    n_envs, n_steps = spec["n_envs"], spec["n_steps"]
    iters = max(1, budget_steps // (n_envs * n_steps))
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if task == "thrust":
        from .env import ThrustEnv

        tc = _thrust_train_config(seed, n_envs, cfg)
        env = ThrustEnv(tc.env, seed=seed)
    else:
        env = GymBatchEnv(spec["gym_id"], n_envs, seed)
    torch.manual_seed(seed)
    actor = make_actor(env.obs_dim, env.action_dim, cfg, spec=env.action_spec)
    trpo = TRPO(actor, make_value(env.obs_dim, cfg), cfg)
    col = Collector(
        env,
        actor,
        frames_per_batch=n_envs * n_steps,
        total_frames=-1,
        reset_at_each_iter=False,
        auto_register_policy_transforms=False,
        device="cpu",
    )
    for _ in range(iters):
        trpo.update(col.rollout())
        col.update_policy_weights_()
    col.shutdown()
    wall = time.perf_counter() - t0
    physics_s = env.physics_s if task == "thrust" else None
    ev = (
        eval_thrust(_mean_policy(actor), tc)
        if task == "thrust"
        else {"return": eval_pendulum(_mean_policy(actor), spec["gym_id"])}
    )
    return {
        "impl": "ours",
        "task": task,
        "seed": seed,
        "env_steps": iters * n_envs * n_steps,
        "wall_s": wall,
        "physics_s": physics_s,
        **ev,
    }


def run_sb3(task: str, seed: int, budget_steps: int, **trpo_overrides) -> dict:
    """Train sb3-contrib's TRPO with the same budget and hyperparameters (module doc)."""
    import torch
    from sb3_contrib import TRPO as SB3TRPO

    spec = TASKS[task]
    cfg = _trpo_config(task, **trpo_overrides)
    n_envs, n_steps = spec["n_envs"], spec["n_steps"]
    iters = max(1, budget_steps // (n_envs * n_steps))
    steps = iters * n_envs * n_steps
    torch.set_num_threads(1)
    kw = sb3_kwargs(cfg, n_envs, n_steps)
    t0 = time.perf_counter()
    if task == "thrust":
        tc = _thrust_train_config(seed, n_envs, cfg)
        venv = ThrustVecEnv(tc.env, seed=seed)
    else:
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(spec["gym_id"], n_envs=n_envs, seed=seed)
    model = SB3TRPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **kw)
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    physics_s = venv.env.physics_s if task == "thrust" else None

    def pol(obs):
        return model.predict(obs, deterministic=True)[0]

    ev = eval_thrust(pol, tc) if task == "thrust" else {"return": eval_pendulum(pol, spec["gym_id"])}
    return {
        "impl": "sb3-contrib",
        "task": task,
        "seed": seed,
        "env_steps": steps,
        "wall_s": wall,
        "physics_s": physics_s,
        **ev,
    }


def compare(
    tasks=("Pendulum-v1", "thrust"), seeds=(0, 1, 2, 3, 4), budget_steps=None, progress: bool = True, **trpo_overrides
) -> dict:
    """Both TRPOs on every task and seed, interleaved (ours, sb3, ours, ...) so machine load hits both
    alike; returns the runs and the per-task medians over seeds, and prints the side-by-side table.

    ``budget_steps``: env steps per run (None: the task's default in ``TASKS``; a dict maps task -> steps).
    """
    runs = []
    for task in tasks:
        if task not in TASKS:
            raise ValueError(f"task must be one of {tuple(TASKS)}, got {task!r}")
    todo = [(t, s, impl) for t in tasks for s in seeds for impl in ("ours", "sb3")]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="TRPO vs sb3-contrib", unit="run")
    warm = set()
    for task, seed, impl in todo:
        if task not in warm:  # one untimed iteration of each side first: imports, first-call costs
            warm.add(task)
            one = TASKS[task]["n_envs"] * TASKS[task]["n_steps"]
            run_ours(task, seed, one, **trpo_overrides)
            run_sb3(task, seed, one, **trpo_overrides)
        b = budget_steps.get(task) if isinstance(budget_steps, dict) else budget_steps
        b = TASKS[task]["budget_steps"] if b is None else int(b)
        runs.append((run_ours if impl == "ours" else run_sb3)(task, seed, b, **trpo_overrides))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(task=task, impl=impl, ret=f"{runs[-1]['return']:.3g}", s=f"{runs[-1]['wall_s']:.1f}")
    if bar is not None:
        bar.close()
    summary = []
    for task in tasks:
        row = {"task": task}
        for impl in ("ours", "sb3-contrib"):
            rs = [r for r in runs if r["task"] == task and r["impl"] == impl]
            row[impl] = {
                "median_return": float(np.median([r["return"] for r in rs])),
                "returns": [r["return"] for r in rs],
                "median_wall_s": float(np.median([r["wall_s"] for r in rs])),
                "env_steps": rs[0]["env_steps"],
            }
            row[impl]["walls_s"] = [r["wall_s"] for r in rs]
            if task == "thrust":
                row[impl]["median_rel_error"] = float(np.median([r["rel_error"] for r in rs]))
                row[impl]["rel_errors"] = [r["rel_error"] for r in rs]
                row[impl]["force_N"] = [r["force_N"] for r in rs]
                # the wall time outside the (identical) physics: the learning side and the plumbing
                row[impl]["median_nonphysics_s"] = float(np.median([r["wall_s"] - r["physics_s"] for r in rs]))
        row["wall_ratio_sb3_over_ours"] = row["sb3-contrib"]["median_wall_s"] / row["ours"]["median_wall_s"]
        summary.append(row)
    print(format_table(summary, seeds))
    return {"seeds": list(seeds), "runs": runs, "summary": summary}


def format_table(summary: list[dict], seeds) -> str:
    lines = [
        f"[rl] TRPO ours vs sb3-contrib, same budget and hyperparameters, median over seeds {tuple(seeds)}",
        f"  {'task':18s} {'steps':>7s} {'return ours':>12s} {'return sb3':>12s} {'wall ours':>10s} "
        f"{'wall sb3':>10s} {'sb3/ours':>8s}",
    ]
    for r in summary:
        o, s = r["ours"], r["sb3-contrib"]
        lines.append(
            f"  {r['task']:18s} {o['env_steps']:7d} {o['median_return']:12.4g} {s['median_return']:12.4g} "
            f"{o['median_wall_s']:9.1f}s {s['median_wall_s']:9.1f}s {r['wall_ratio_sb3_over_ours']:8.2f}"
        )
        if "median_rel_error" in o:
            lines.append(
                f"  {'':18s} {'':7s} |F_a-F_d|/F_d ours {100 * o['median_rel_error']:.1f} %, "
                f"sb3 {100 * s['median_rel_error']:.1f} %; time outside physics ours "
                f"{o['median_nonphysics_s']:.2f} s, sb3 {s['median_nonphysics_s']:.2f} s"
            )
    lines.append("  per seed (return ours / sb3, wall ours / sb3):")
    for r in summary:
        o, s = r["ours"], r["sb3-contrib"]
        cells = [
            f"{a:.4g}/{b:.4g} {c:.1f}/{d:.1f}s"
            for a, b, c, d in zip(o["returns"], s["returns"], o["walls_s"], s["walls_s"])
        ]
        lines.append(f"    {r['task']:18s} " + "; ".join(cells))
    return "\n".join(lines)


if __name__ == "__main__":
    compare()

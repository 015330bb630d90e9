"""Training the gaits with TRPO on the batched thrust environment (paper Sec. 3.4, 5.1, Algorithm I).

``train(TrainConfig(...), out_dir)`` runs TRPO (:mod:`bcfrepl.rl.trpo`) on
:class:`bcfrepl.rl.env.ThrustEnv` with TorchRL's ``Collector``. Each iteration:
collect ``n_envs x episode_steps x episodes_per_iter`` decisions, one TRPO update, then
evaluate the deterministic policy (its mean action) on the evaluation targets and
record F_a and the relative error |F_a - F_d| / |F_d|.

Run directory ``out_dir``: ``config.json`` (the whole config, written at the start),
``checkpoint.pt`` (every ``checkpoint_every`` iterations and at the end: networks, value
optimiser, history), ``history.jsonl`` is inside the checkpoint, ``summary.json`` at the
end. ``resume=True`` continues a killed run from its last checkpoint; the result is the
same as an uninterrupted run because every iteration's randomness is seeded from
(seed, iteration) alone (tests/test_rl_train.py).

Stopping (``stop_reason`` in the summary), the first of:

- ``"converged"``: the profile's ``stop_rel_error`` (quick 5 %, full 1 %) reached by every
  evaluation target on ``stop_patience`` consecutive iterations;
- ``"plateau"``: every evaluation target has settled (:func:`plateau_reached`): its best
  force error min |F_d - F_a| so far has improved by no more than ``min_improvement_N``
  over the last ``plateau_patience_iters`` iterations, or it is already within
  ``stop_rel_error`` on the last ``stop_patience`` iterations. A target the model cannot
  produce (F_d beyond the largest F_a of any lag) ends here instead of spending the whole
  budget, once the reachable targets beside it are reached; the summary's
  ``out_of_reach_N`` names the targets still outside ``stop_rel_error`` and
  ``best_force_N`` the closest F_a the run reached for each;
- ``"max_iterations"``: the budget spent.

Hyperparameters (paper value where given; TRPO's own in :class:`TRPOConfig`):

====================== ======================================================= ==========================
field                  meaning                                                 value
====================== ======================================================= ==========================
target_force_N         F_d, a number or a (low, high) range per episode (goal) 1.8 N
n_envs                 simulations per TorchRL step                            32
episodes_per_iter      episodes per env per iteration (batch = n_envs x this)  1
max_iterations         TRPO iterations at most                                 quick 300, full 600
stop_rel_error         stop when every eval target is this close               quick 0.05, full 0.01
plateau_patience_iters stop when every target is reached or its best          quick 30, full 60
                       |F_d - F_a| improved by at most min_improvement_N in
                       this many iterations
min_improvement_N      the plateau rule's tolerance                            quick 0.01 N, full 0.002 N
trpo.max_kl            delta, KL trust region (paper 0.001)                    0.001
trpo.gamma             discount (paper 0.99)                                   0.99
scale_goal_obs         goal mode: the networks see F_d scaled to [-1, 1]       True
env.*                  see :class:`EnvConfig`                                  --
====================== ======================================================= ==========================
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from .. import paper
from ..params import RobotParams, check_named_set, params_from_dict
from .env import EnvConfig, ThrustEnv
from .run_files import CHECKPOINT
from .trpo import TRPO, TRPOConfig, make_actor, make_value

PROFILES = ("smoke", "quick", "full")
PAPER_TARGETS_N = tuple(paper.FORCE_TARGETS_N.values())  #: F_d of the three gaits (Sec. 5.1, bcfrepl.paper)


@dataclass(frozen=True)
class TrainConfig:
    """One training run; every field is saved in ``config.json``."""

    target_force_N: tuple = (1.8, 1.8)  #: F_d (low, high); equal values = a fixed target
    seed: int = 0  #: seeds every random draw (env initial lags and targets, policy sampling, init)
    profile: str = "quick"  #: smoke | quick | full (sets the defaults below)
    n_envs: int = 32  #: simulations per TorchRL step (32: the same iterations as 64 at half the time)
    episodes_per_iter: int = 1  #: episodes per env per iteration
    max_iterations: int = 300  #: iteration budget
    stop_rel_error: float = 0.05  #: stop when every eval target has |F_a - F_d| <= this x |F_d| ...
    stop_patience: int = 3  #: ... on this many consecutive iterations (0: never stop early)
    #: Plateau rule: stop when every evaluation target is reached (``stop_rel_error`` on the
    #: last ``stop_patience`` iterations) or its best force error min |F_d - F_a| so far has
    #: improved by no more than ``min_improvement_N`` over the last ``plateau_patience_iters``
    #: iterations (0 or None: off; see :func:`plateau_reached`). Chosen from the learning
    #: curves (notebook 03_1's convergence figure): a target out of reach (the paper's 4.2 N
    #: on the default set) puts the lag at its bound psi = 0, the most force, from the first
    #: iterations on, so its error is constant and the rule ends the run after
    #: ``plateau_patience_iters + 1`` iterations; runs to reachable targets gain far more than
    #: the tolerance in every window of this length, the slow first iterations (the lag
    #: leaving its bound) included, so they end as before, by ``stop_rel_error``. The
    #: tolerance is about a tenth of the stop band of the smallest paper target
    #: (``stop_rel_error`` x 1.8 N): quick 30 iterations and 0.01 N, full (a band five times
    #: narrower, approached more slowly) 60 iterations and 0.002 N.
    plateau_patience_iters: int | None = 30
    min_improvement_N: float = 0.01  #: the plateau rule's tolerance on the best |F_d - F_a|, N
    eval_targets_N: tuple = ()  #: targets the deterministic policy is scored on ((): the training target)
    checkpoint_every: int = 10  #: iterations between checkpoints
    env: EnvConfig = field(default_factory=EnvConfig)
    trpo: TRPOConfig = field(default_factory=TRPOConfig)
    torch_threads: int = 1  #: torch intra-op threads (the networks are tiny; MuJoCo gets the cores)
    #: goal mode: the networks see F_d centred on the range and divided by its half-width
    #: ((F_d - mid) / half, in [-1, 1]) instead of in N (a fixed input scaling in front of
    #: both MLPs; the env's observation is unchanged). In N, F_d in [1.5, 4.3] is mostly a
    #: second bias and the gait's dependence on it a small, ill-conditioned direction.
    #: No effect for a fixed target.
    scale_goal_obs: bool = True

    @classmethod
    def make(cls, target_force_N=1.8, profile: str = "quick", seed: int = 0, **kw) -> TrainConfig:
        """A config from a target (number or (low, high)) and a profile; ``kw`` overrides fields,
        ``env_kw`` / ``trpo_kw`` override the sub-configs."""
        if profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {profile!r}")
        t = (float(target_force_N),) * 2 if np.ndim(target_force_N) == 0 else tuple(float(x) for x in target_force_N)
        base = {
            "smoke": dict(n_envs=16, max_iterations=3, stop_patience=0, checkpoint_every=2),
            "quick": dict(max_iterations=300, stop_rel_error=0.05),
            "full": dict(max_iterations=600, stop_rel_error=0.01, plateau_patience_iters=60, min_improvement_N=0.002),
        }[profile]
        env_kw = dict(kw.pop("env_kw", {}) or {})
        trpo_kw = dict(kw.pop("trpo_kw", {}) or {})
        base.update(kw)
        n_envs = base.get("n_envs", 32)
        env = EnvConfig(n_envs=n_envs, target_force_N=t, **env_kw)
        return cls(target_force_N=t, seed=int(seed), profile=profile, env=env, trpo=TRPOConfig(**trpo_kw), **base)

    @property
    def goal_conditioned(self) -> bool:
        return self.target_force_N[1] > self.target_force_N[0]

    def eval_targets(self) -> tuple:
        if self.eval_targets_N:
            return tuple(self.eval_targets_N)
        lo, hi = self.target_force_N
        return (lo,) if hi == lo else (lo, 0.5 * (lo + hi), hi)

    def to_dict(self) -> dict:
        """The whole config as JSON-ready values; the parameter set whole, its digest beside it."""
        d = asdict(self)
        d["env"]["params_digest"] = self.env.params.digest()
        return d

    @classmethod
    def from_dict(cls, d: dict, params: RobotParams | None = None, what: str = "the run") -> TrainConfig:
        """The config a run saved (``to_dict``), on the parameter set it stored.

        ``params``: a set given by name where the run is loaded (``--params``): refused with both
        digests when it is another robot than the stored one (``ValueError``). A run saved before
        runs stored their set (its config names it only) needs it: it is the set that run is then
        evaluated or resumed on."""
        d = dict(d)
        env = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d["env"].items()}
        digest = env.pop("params_digest", None)
        stored = env.get("params", "default")
        if isinstance(stored, str):  # saved before runs stored the whole set
            if params is None:
                raise ValueError(
                    f"{what} records its parameter set only by name ({stored!r}, saved before runs stored the "
                    f"whole set): give --params NAME (the set it was trained on) to load it"
                )
            env["params"] = params
        else:
            env["params"] = params_from_dict(d["env"]["params"], digest, f"{what}'s parameter set")
            if params is not None:
                check_named_set(env["params"], params, what, digest)
        d["env"] = EnvConfig(**env)
        trpo = {"kl_rescale_margin": 0.0, "init": "pytorch", **d["trpo"]}  # runs saved before these fields
        d["trpo"] = TRPOConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in trpo.items()})
        for k in ("target_force_N", "eval_targets_N"):
            d[k] = tuple(d[k])
        d.setdefault("scale_goal_obs", False)  # runs saved before the field existed saw F_d in N
        d.setdefault("plateau_patience_iters", 0)  # runs saved before the plateau rule ran without it
        return cls(**d)


def config_for(
    target_N, profile: str = "quick", seed: int = 0, n_lags: int = 1, params: RobotParams | None = None, **env_kw
) -> TrainConfig:
    """The config ``bcfrepl train`` uses for a target (number, or (low, high) for one
    goal-conditioned policy). A negative target is the backward mode (Sec. 6.3): head-ward
    waves (lags in [-pi, 0]) and the small head. A range adds a second decision per episode
    with a new F_d drawn from the running gait, so the policy learns to switch."""
    lo, hi = (float(target_N),) * 2 if np.ndim(target_N) == 0 else tuple(float(x) for x in target_N)
    kw = {"n_lags": n_lags} if params is None else {"n_lags": n_lags, "params": params}
    if lo < 0:
        kw.update(lag_bounds_rad=(-np.pi, 0.0), initial_lag_range_rad=(-np.pi / 2, 0.0), head="small")
    extra = {}
    if hi > lo:
        kw.update(episode_steps=2, retarget_each_step=True)
        in_range = tuple(t for t in PAPER_TARGETS_N if lo <= t <= hi)
        if in_range:
            extra["eval_targets_N"] = in_range  # scored on the paper's gaits that lie in the range
    extra.update({k: env_kw.pop(k) for k in list(env_kw) if k in TrainConfig.__dataclass_fields__})
    kw.update(env_kw)
    return TrainConfig.make((lo, hi), profile, seed, env_kw=kw, **extra)


def _iter_seed(seed: int, it: int) -> int:
    """The seed of iteration ``it`` (it = -1: the collector's first reset)."""
    return int(np.random.SeedSequence([seed, it + 1]).generate_state(1)[0])


def obs_scaling(config: TrainConfig, obs_dim: int):
    """(loc, scale) of the networks' input scaling (None, None: identity); see ``scale_goal_obs``."""
    if not (config.scale_goal_obs and config.goal_conditioned):
        return None, None
    lo, hi = config.target_force_N
    loc, scale = np.zeros(obs_dim), np.ones(obs_dim)
    loc[-1], scale[-1] = 0.5 * (lo + hi), 0.5 * (hi - lo)  # F_d is the observation's last entry
    return loc, scale


def build(config: TrainConfig):
    """(env, actor, value, trpo) for a config, the networks initialised from the seed."""
    env = ThrustEnv(config.env, seed=config.seed)
    torch.manual_seed(config.seed)
    loc, scale = obs_scaling(config, env.obs_dim)
    actor = make_actor(env.obs_dim, env.action_dim, config.trpo, spec=env.action_spec, obs_loc=loc, obs_scale=scale)
    value = make_value(env.obs_dim, config.trpo, obs_loc=loc, obs_scale=scale)
    return env, actor, value, TRPO(actor, value, config.trpo)


def make_eval_env(config: TrainConfig, targets=None, freq_hz=None) -> ThrustEnv:
    """One simulation per evaluation target; initial lags fixed at pi/4 (the middle of the
    training range) so the evaluation is deterministic."""
    targets = tuple(config.eval_targets() if targets is None else targets)
    kw = dict(n_envs=len(targets), log_joint_cmd=False, episode_steps=1)
    if freq_hz is not None:
        kw["freq_hz"] = float(freq_hz)
    env = ThrustEnv(config.env.with_(**kw), seed=0)
    env.fixed_targets = np.array(targets, float)
    env.fixed_initial_lags = np.full((len(targets), config.env.n_lags), np.pi / 4)
    return env


@torch.no_grad()
def deterministic_action(actor, td) -> torch.Tensor:
    """The policy's mean action for the observations in ``td``."""
    return actor.module[0](td.select("observation").clone(False))["loc"]


@torch.no_grad()
def evaluate_policy(actor, env: ThrustEnv) -> dict:
    """Run one decision of the mean policy in ``env``; F_a, F_d, relative error and action."""
    td = env.reset()
    lo, hi = env.action_bounds()
    a = deterministic_action(actor, td)
    td["action"] = a
    nxt = env.step(td)["next"]
    fa = nxt["force_N"][:, 0].double().numpy()
    fd = env.target.copy()
    return {
        "target_N": fd.tolist(),
        "force_N": fa.tolist(),
        "rel_error": (np.abs(fa - fd) / np.abs(fd)).tolist(),
        "action": np.clip(a.double().numpy(), lo, hi).tolist(),
    }


def force_errors_N(history: list[dict]) -> np.ndarray:
    """|F_d - F_a| of the mean policy, (iterations, evaluation targets)."""
    return np.array([np.abs(np.subtract(h["eval_force_N"], h["eval_target_N"])) for h in history])


def best_errors_N(history: list[dict], n: int | None = None) -> np.ndarray:
    """Per evaluation target, the smallest |F_d - F_a| of the first ``n`` iterations (all: None)."""
    return force_errors_N(history if n is None else history[:n]).min(axis=0)


def plateau_reached(
    history: list[dict],
    patience_iters: int | None,
    min_improvement_N: float,
    stop_rel_error: float | None = None,
    stop_patience: int = 0,
) -> bool:
    """True when every evaluation target has settled: its best |F_d - F_a| improved by no
    more than ``min_improvement_N`` over the last ``patience_iters`` iterations, or (with
    ``stop_rel_error`` and ``stop_patience`` >= 1) it is already within ``stop_rel_error``
    x |F_d| on each of the last ``stop_patience`` iterations. A target reached need not stop
    improving for the run to end on a target out of reach. False while fewer than
    ``patience_iters + 1`` iterations ran, and always when the rule is off (0 or None)."""
    if not patience_iters or len(history) <= patience_iters:
        return False
    gain_N = best_errors_N(history, len(history) - patience_iters) - best_errors_N(history)
    settled = gain_N <= min_improvement_N
    if stop_rel_error is not None and stop_patience >= 1:
        recent = history[-stop_patience:]
        band_N = stop_rel_error * np.abs(np.array([h["eval_target_N"] for h in recent], float))
        settled |= (force_errors_N(recent) <= band_N).all(axis=0)
    return bool(settled.all())


def _plateau_args(config: TrainConfig) -> tuple:
    return (config.plateau_patience_iters, config.min_improvement_N, config.stop_rel_error, config.stop_patience)


def _save(path: Path, obj) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def train(
    config: TrainConfig,
    out_dir: str | Path | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
) -> dict:
    """Train; returns the summary (also written to ``out_dir/summary.json``).

    ``stop_after``: end (with a checkpoint) after that many iterations of this call, as if
    killed (tests of ``resume``).
    """
    from torchrl.collectors import Collector

    torch.set_num_threads(config.torch_threads)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    env, actor, value, trpo = build(config)
    history: list[dict] = []
    start_it, elapsed0 = 0, 0.0
    if resume:
        if out is None or not (out / CHECKPOINT).exists():
            raise FileNotFoundError(f"nothing to resume: no {CHECKPOINT} in {out}")
        ck = torch.load(out / CHECKPOINT, weights_only=False)
        try:
            saved = TrainConfig.from_dict(ck["config"], params=config.env.params)
        except ValueError:
            saved = None
        if saved != config:
            raise ValueError("resume: the run directory was made with a different config")
        trpo.load_state_dict(ck["trpo"])
        history, start_it, elapsed0 = ck["history"], ck["iteration"], ck["elapsed_s"]
    elif out is not None:
        (out / "config.json").write_text(json.dumps(config.to_dict(), indent=1))
    eval_env = make_eval_env(config)
    episode_len = config.env.episode_steps
    frames = config.n_envs * episode_len * config.episodes_per_iter
    env.set_seed(_iter_seed(config.seed, start_it - 1), static_seed=True)
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames,
        total_frames=-1,
        reset_at_each_iter=False,
        auto_register_policy_transforms=False,
        device="cpu",
    )
    phys_steps_per_iter = config.n_envs * config.episodes_per_iter * (env.warmup_steps + episode_len * env.substeps)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=config.max_iterations, initial=start_it, desc="TRPO", unit="it")
    t0 = time.perf_counter() - elapsed0
    streak = 0
    for h in history[-config.stop_patience :] if config.stop_patience else []:
        streak = streak + 1 if h["max_rel_error"] <= config.stop_rel_error else 0
    it = start_it
    done_reason = "max_iterations"
    n_this_call = 0
    while it < config.max_iterations:
        if config.stop_patience and streak >= config.stop_patience:
            done_reason = "converged"
            break
        if plateau_reached(history, *_plateau_args(config)):
            done_reason = "plateau"
            break
        if stop_after is not None and n_this_call >= stop_after:
            done_reason = "stopped"
            break
        ti = time.perf_counter()
        s = _iter_seed(config.seed, it)
        env.set_seed(s, static_seed=True)
        torch.manual_seed(s)
        batch = collector.rollout()
        t_collect = time.perf_counter() - ti
        stats = trpo.update(batch)
        collector.update_policy_weights_()
        ev = evaluate_policy(actor, eval_env)
        rec = {
            "iteration": it + 1,
            "mean_return": float(batch["next", "reward"].sum(-2).mean()),
            "mean_force_N": float(batch["next", "force_N"][..., -1, 0].mean()),
            **{k: float(v) for k, v in stats.items()},
            "eval_target_N": ev["target_N"],
            "eval_force_N": ev["force_N"],
            "eval_action": ev["action"],
            "max_rel_error": float(max(ev["rel_error"])),
            "collect_s": t_collect,
            "iter_s": time.perf_counter() - ti,
            "physics_steps_per_s": phys_steps_per_iter / max(t_collect, 1e-9),
            "wall_s": time.perf_counter() - t0,
        }
        history.append(rec)
        streak = streak + 1 if rec["max_rel_error"] <= config.stop_rel_error else 0
        it += 1
        n_this_call += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(
                ret=f"{rec['mean_return']:.3f}",
                F_a=",".join(f"{f:.2f}" for f in ev["force_N"]),
                err=f"{rec['max_rel_error']:.3f}",
                kl=f"{rec['kl']:.1e}",
                sps=f"{rec['physics_steps_per_s'] / 1e3:.0f}k",
            )
        if out is not None and (it % config.checkpoint_every == 0):
            _checkpoint(out, config, trpo, history, it, time.perf_counter() - t0)
    else:
        if config.stop_patience and streak >= config.stop_patience:
            done_reason = "converged"
        elif plateau_reached(history, *_plateau_args(config)):
            done_reason = "plateau"
    if bar is not None:
        bar.close()
    collector.shutdown()
    elapsed = time.perf_counter() - t0
    if out is not None:
        _checkpoint(out, config, trpo, history, it, elapsed)
    summary = summarize(config, history, done_reason, elapsed)
    if done_reason == "plateau":
        _log_plateau(config, summary)
    if out is not None and done_reason != "stopped":
        (out / "summary.json").write_text(json.dumps(summary, indent=1))
    summary["actor"] = actor
    return summary


def _checkpoint(out: Path, config, trpo, history, it, elapsed):
    _save(
        out / CHECKPOINT,
        {
            "config": config.to_dict(),
            "trpo": trpo.state_dict(),
            "history": history,
            "iteration": it,
            "elapsed_s": elapsed,
        },
    )


def _log_plateau(config: TrainConfig, summary: dict) -> None:
    """One line on stderr: the plateau stop, the iterations run, the best force per target."""
    best = ", ".join(
        f"F_d {t:g} N: best F_a {f:.3f} N" + (" (out of reach)" if t in summary["out_of_reach_N"] else "")
        for t, f in zip(summary["eval_target_N"], summary["best_force_N"])
    )
    print(
        f"TRPO: stop_reason plateau after {summary['iterations']} iterations (every target "
        f"within {config.stop_rel_error:g} or its best |F_d - F_a| improved by at most "
        f"{config.min_improvement_N:g} N in {config.plateau_patience_iters} iterations); {best}",
        file=sys.stderr,
        flush=True,
    )


def summarize(config: TrainConfig, history: list[dict], reason: str, elapsed_s: float) -> dict:
    """Final errors, the wall time (and physics steps) to reach 5 % and 1 %, and per evaluation
    target the closest F_a of the run (``best_force_N``, ``best_abs_error_N``); after a plateau
    stop, ``out_of_reach_N``: the targets whose best error stayed above ``stop_rel_error``."""

    def first(tol):
        for h in history:
            if h["max_rel_error"] <= tol:
                return {"iteration": h["iteration"], "wall_s": h["wall_s"]}
        return None

    last = history[-1] if history else {}
    best_force, best_err, out_of_reach = None, None, []
    if history:
        err = force_errors_N(history)
        at = err.argmin(axis=0)  # per target, the iteration of its smallest error
        best_force = [float(history[i]["eval_force_N"][j]) for j, i in enumerate(at)]
        best_err = [float(err[i, j]) for j, i in enumerate(at)]
        if reason == "plateau":
            targets = last["eval_target_N"]
            out_of_reach = [t for t, e in zip(targets, best_err) if e > config.stop_rel_error * abs(t)]
    return {
        "target_force_N": list(config.target_force_N),
        "seed": config.seed,
        "profile": config.profile,
        "iterations": len(history),
        "stop_reason": reason,
        "wall_s": elapsed_s,
        "eval_target_N": last.get("eval_target_N"),
        "eval_force_N": last.get("eval_force_N"),
        "eval_action": last.get("eval_action"),
        "final_max_rel_error": last.get("max_rel_error"),
        "best_force_N": best_force,
        "best_abs_error_N": best_err,
        "out_of_reach_N": out_of_reach,
        "reached_5pct": first(0.05),
        "reached_1pct": first(0.01),
        "median_physics_steps_per_s": float(np.median([h["physics_steps_per_s"] for h in history]))
        if history
        else None,
    }


def outcome(summary: dict, target_N: float) -> str:
    """How training ended for one evaluation target, in the words of the notebooks' tables:
    "converged", "out of reach (best F_a ... N)" (stopped by the plateau rule outside
    ``stop_rel_error``), "reached" (within it when the plateau rule stopped the run),
    "budget spent" (``max_iterations``) or "stopped" (``stop_after``)."""
    reason = summary["stop_reason"]
    if reason == "plateau":
        j = int(np.argmin(np.abs(np.subtract(summary["eval_target_N"], target_N))))
        if any(np.isclose(target_N, t) for t in summary["out_of_reach_N"]):
            return f"out of reach (best F_a {summary['best_force_N'][j]:.3f} N)"
        return "reached"
    return {"converged": "converged", "max_iterations": "budget spent"}.get(reason, reason)


def load_run(run_dir: str | Path, params: RobotParams | None = None):
    """(config, actor, checkpoint dict) of a run directory, on the parameter set the run stored
    (``params``: see :meth:`TrainConfig.from_dict`)."""
    run_dir = Path(run_dir)
    ck = torch.load(run_dir / CHECKPOINT, weights_only=False)
    config = TrainConfig.from_dict(ck["config"], params, f"run {run_dir}")
    _, actor, value, trpo = build(dataclasses.replace(config, env=config.env.with_(n_envs=1)))
    trpo.load_state_dict(ck["trpo"])
    return config, actor, ck

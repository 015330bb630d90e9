"""``bcfrepl sweep``: train and evaluate over targets x seeds x frequencies (paper Sec. 5.1, 6.1).

Each (target, seed) pair is one training run (``bcfrepl.rl.train``); each trained gait is
then held while the frequency changes (``bcfrepl.rl.evaluate.eval_run``, Sec. 6: the
frequency changed after training). Locally the runs go one after the other (each already
uses every core through ``mujoco.batch``). Given a Ray address, each (target, seed) run is
a Ray task on the cluster; Ray is an optional dependency (not in the lock: it is large)
and is imported only then.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import UsageError


def _one(target_N: float, seed: int, freqs: list, profile: str, out_dir: str, n_lags: int) -> list[dict]:
    """Train one gait, evaluate it at every frequency; rows of the sweep table."""
    from .cli import _train_config
    from .evaluate import eval_run
    from .train import train
    config = _train_config((target_N, target_N), profile, seed, n_lags, "default")
    run = Path(out_dir) / f"thrust__{target_N:g}N__{profile}__seed{seed}"
    s = train(config, run, progress=False)
    rows = []
    for f in freqs:
        r = eval_run(run, target_N, f, iso_force=False)
        r.update(seed=seed, run_dir=str(run), train_wall_s=s["wall_s"], train_iterations=s["iterations"],
                 train_reached_5pct=s["reached_5pct"])
        rows.append(r)
    return rows


def sweep(targets, seeds, freqs, profile: str = "quick", out_dir="runs/sweep", address: str | None = None,
          n_lags: int = 1, progress: bool = True) -> list[dict]:
    """All (target, seed) runs, each evaluated at every frequency; also written to out_dir/sweep.json."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(float(t), int(s)) for t in targets for s in seeds]
    rows: list[dict] = []
    if address:
        try:
            import ray
        except ModuleNotFoundError:
            raise UsageError("--address: Ray is not installed (pip install ray); run without --address "
                             "to sweep locally") from None
        ray.init(address=None if address == "local" else address, ignore_reinit_error=True)
        remote = ray.remote(_one)
        futures = [remote.remote(t, s, list(freqs), profile, str(out), n_lags) for t, s in jobs]
        for res in ray.get(futures):
            rows.extend(res)
    else:
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=len(jobs), desc="sweep", unit="run")
        for t, s in jobs:
            rows.extend(_one(t, s, list(freqs), profile, str(out), n_lags))
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
    (out / "sweep.json").write_text(json.dumps(rows, indent=1, allow_nan=True))
    return rows

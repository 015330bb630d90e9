"""``bcfrepl sweep``: train and evaluate over targets x seeds x frequencies, locally or on Ray (Sec. 5.1, 6.1).

Each (target, seed) pair is one job: a training run (``bcfrepl.rl.train``), then the
trained gait held while the frequency changes (``bcfrepl.rl.evaluate.eval_run``, Sec. 6:
the frequency changed after training). Locally the jobs run one after the other, each
stepping MuJoCo on every core. Given ``address``, each job is a Ray task:

- ``"local"``: a private Ray instance on this machine (``num_cpus`` limited to this
  process's cores, no dashboard, its own temporary directory, removed afterwards);
- ``"auto"`` or ``HOST:PORT``: an existing cluster (``ray start --head`` on the head node;
  the run directories are written on the workers' file systems). An address that does not
  answer is a one-line :class:`~bcfrepl.errors.UsageError` (exit code 2), not Ray's
  minutes of retries.

A Ray task reserves ``cpus_per_job`` CPUs and steps MuJoCo on that many threads. A job's
rows do not depend on where it runs: every random draw is seeded from (seed, iteration)
and ``mujoco.batch`` is bit-identical at any thread count, so Ray and local rows agree
to the last digit except the wall times and run directories (tests/test_rl_sweep.py).
Rows come back in job order whatever order the jobs finish in; the progress bar counts
jobs as they finish (``ray.wait``). Ray is imported only when ``address`` is given.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path

from ..errors import UsageError

#: row fields that depend on where and when a job ran (excluded when comparing sweeps)
MACHINE_FIELDS = ("run_dir", "train_wall_s", "job_wall_s")


def run_job(
    target_N: float,
    seed: int,
    freqs: list,
    profile: str,
    out_dir: str,
    n_lags: int = 1,
    nthread: int = 0,
    params=None,
) -> list[dict]:
    """Train one gait, evaluate it at every frequency; the sweep table's rows for this job.

    ``nthread``: MuJoCo threads for training and evaluation (0: every core); results do
    not depend on it.
    """
    from .evaluate import eval_run
    from .train import config_for, train

    t0 = time.perf_counter()
    config = config_for((target_N, target_N), profile, seed, n_lags, params, nthread=int(nthread))
    run = Path(out_dir) / f"thrust__{target_N:g}N__{profile}__seed{seed}"
    s = train(config, run, progress=False)
    rows = []
    for f in freqs:
        r = eval_run(run, target_N, f, iso_force=False, nthread=nthread)
        r.update(
            seed=seed,
            run_dir=str(run),
            train_wall_s=s["wall_s"],
            train_iterations=s["iterations"],
            train_reached_5pct=s["reached_5pct"],
        )
        rows.append(r)
    wall = time.perf_counter() - t0
    for r in rows:
        r["job_wall_s"] = wall
    return rows


def _available_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _check_reachable(address: str, timeout_s: float = 3.0) -> str:
    """HOST:PORT of a cluster address ('auto' resolved the way Ray does), or UsageError
    when nothing answers there."""
    if address.startswith("ray://"):
        raise UsageError(
            f"--address {address}: Ray Client (ray://) needs ray[client], which is not installed; "
            "give the head node's HOST:PORT (the GCS port, 6379 by default)"
        )
    if address == "auto":
        from ray._private import services

        try:
            address = services.canonicalize_bootstrap_address("auto")
        except (ConnectionError, ValueError) as e:
            raise UsageError(f"--address auto: no running Ray cluster found ({str(e).splitlines()[0]})") from None
        if address is None:
            raise UsageError("--address auto: no running Ray cluster found (start one with `ray start --head`)")
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise UsageError(f"--address: expected 'local', 'auto' or HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as e:
        raise UsageError(f"--address {address}: no Ray cluster reachable ({e.strerror or e})") from None
    return address


def _import_ray():
    try:
        import ray
    except ModuleNotFoundError:
        raise UsageError(
            "--address: Ray is not installed (pip install ray); run without --address to sweep locally"
        ) from None
    return ray


def _sweep_ray(jobs, freqs, profile, out, n_lags, params, address, cpus_per_job, ray_num_cpus, bar) -> list:
    ray = _import_ray()
    if ray.is_initialized():  # someone else's instance (a notebook): use it, leave it running
        owned, tmp = False, None
    else:
        owned = True
        tmp = None
        if address == "local":
            tmp = tempfile.mkdtemp(prefix="bcfray-")  # short: Ray's socket paths must fit in 107 bytes
            ncpu = int(ray_num_cpus or _available_cpus())
            if cpus_per_job > ncpu:
                raise UsageError(f"--cpus-per-job {cpus_per_job}: the local Ray instance has only {ncpu} CPUs")
            ray.init(
                num_cpus=ncpu,
                include_dashboard=False,
                _temp_dir=tmp,
                log_to_driver=False,
                logging_level="ERROR",
                object_store_memory=100 * 1024**2,
            )
        else:
            # a port that answers but is not Ray's GCS: give up after ~5 s, not Ray's 20
            saved = os.environ.get("RAY_gcs_server_port_wait_time_s")
            os.environ.setdefault("RAY_gcs_server_port_wait_time_s", "5")
            try:
                ray.init(address=address, log_to_driver=False, logging_level="ERROR")
            except (ConnectionError, RuntimeError) as e:
                raise UsageError(
                    f"--address {address}: not a Ray cluster, or it did not answer ({str(e).splitlines()[0][:120]})"
                ) from None
            finally:
                if saved is None:
                    os.environ.pop("RAY_gcs_server_port_wait_time_s", None)
    try:
        task = ray.remote(num_cpus=cpus_per_job, max_retries=0)(run_job)
        futures = {
            task.remote(t, s, list(freqs), profile, str(out), n_lags, cpus_per_job, params): i
            for i, (t, s) in enumerate(jobs)
        }
        results: list = [None] * len(jobs)
        pending = list(futures)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    results[futures[ref]] = ray.get(ref)
                except ray.exceptions.RayTaskError as e:  # re-raise the job's own exception
                    t, s = jobs[futures[ref]]
                    cause = e.as_instanceof_cause() if hasattr(e, "as_instanceof_cause") else e
                    raise RuntimeError(f"sweep job target {t:g} N seed {s} failed on Ray: {cause}") from None
                if bar is not None:
                    bar.update(1)
        return results
    finally:
        if owned:
            ray.shutdown()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def sweep(
    targets,
    seeds,
    freqs,
    profile: str = "quick",
    out_dir="runs/sweep",
    address: str | None = None,
    n_lags: int = 1,
    progress: bool = True,
    cpus_per_job: int = 1,
    ray_num_cpus: int | None = None,
    params=None,
) -> list[dict]:
    """All (target, seed) jobs, each evaluated at every frequency; also written to out_dir/sweep.json.

    ``address``: None runs locally (one job after the other, MuJoCo on every core); else
    see the module doc. ``cpus_per_job``: CPUs a Ray task reserves and MuJoCo threads it
    uses. ``ray_num_cpus``: CPUs of the ``"local"`` instance (default: this process's cores).
    ``params``: the :class:`~bcfrepl.params.RobotParams` every job trains on (None: the set
    ``default`` names when the sweep starts, fixed for all its jobs); each run stores it whole and
    each row carries its digest (``params_digest``).
    """
    if int(cpus_per_job) < 1:
        raise UsageError(f"--cpus-per-job: must be >= 1, got {cpus_per_job}")
    if address and address != "local" and not _import_ray().is_initialized():
        address = _check_reachable(address)  # before anything is built: a bad address is one line
    if params is None:
        from ..params import PRESETS

        params = PRESETS["default"]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(float(t), int(s)) for t in targets for s in seeds]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(jobs), desc="sweep" + (f" (ray {address})" if address else ""), unit="job")
    try:
        if address:
            per_job = _sweep_ray(
                jobs, freqs, profile, out, n_lags, params, address, int(cpus_per_job), ray_num_cpus, bar
            )
        else:
            per_job = []
            for t, s in jobs:
                per_job.append(run_job(t, s, list(freqs), profile, str(out), n_lags, 0, params))
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    rows = [r for job_rows in per_job for r in job_rows]
    (out / "sweep.json").write_text(json.dumps(rows, indent=1, allow_nan=True))
    return rows


def comparable(rows: list[dict]) -> list[dict]:
    """The rows without the fields that depend on where and when a job ran (also the
    ``wall_s`` inside ``train_reached_5pct``)."""

    def strip(v):
        return (
            {k: strip(x) for k, x in v.items() if k not in MACHINE_FIELDS + ("wall_s",)} if isinstance(v, dict) else v
        )

    return [strip(r) for r in rows]

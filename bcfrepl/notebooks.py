"""Run the notebook suite with papermill: ``python -m bcfrepl.notebooks run [--profile quick]``.

The notebooks' source of truth are jupytext percent scripts, ``notebooks/NN_name.py``
(reviewable in git). ``sync`` writes a plain ``notebooks/NN_name.ipynb`` beside each
(untracked), so ``papermill notebooks/NN_name.ipynb out.ipynb -p profile quick`` works for
any single notebook; ``run`` executes them all in order into ``build/``, stops at the
first failure naming the notebook and the cell, and ends with a summary of the figures
written. Order: the numbered notebooks (01, 03_1, ...) by number, then the hardware
notebooks (hw_01, ...).

Every notebook has a cell tagged ``parameters`` with at least ``profile`` (smoke | quick
| full) and ``seed``.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

from . import paths
from .provenance import git_state

PROFILES = ("smoke", "quick", "full")


def _order(p: Path):
    name = p.stem
    hw = name.startswith("hw_")
    nums = [int(x) for x in re.findall(r"\d+", name)]
    return (hw, nums, name)


def sources(only: list[str] | None = None) -> list[Path]:
    files = sorted((f for f in paths.NOTEBOOKS.glob("*.py") if re.match(r"^(\d|hw_)", f.name)), key=_order)
    if only:
        files = [f for f in files if any(f.stem.startswith(o) or f.name == o for o in only)]
    return files


def sync(files: list[Path] | None = None) -> list[Path]:
    """Write notebooks/NAME.ipynb from each jupytext source (when the source is newer)."""
    import jupytext

    out = []
    for src in files or sources():
        nb_path = src.with_suffix(".ipynb")
        if not nb_path.exists() or nb_path.stat().st_mtime < src.stat().st_mtime:
            nb = jupytext.read(src)
            nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
            jupytext.write(nb, nb_path, fmt="ipynb")
        out.append(nb_path)
    return out


#: Notebooks that train and evaluate TRPO policies (bcfrepl.rl) and read or write nothing of
#: another notebook's (their cache entries are their own, no other notebook imports bcfrepl.rl;
#: tests/test_notebooks.py checks both): with ``jobs`` >= 2 they run as a second lane beside the
#: others, which keep their order. MuJoCo's batched rollouts give the same numbers at any
#: thread count, so the results do not depend on the lanes (``make verify`` compares).
TRAINING_LANE = ("03_1_trpo", "03_4_training")


def lanes(files: list[Path], jobs: int) -> list[list[Path]]:
    """The notebooks in the lanes they run in: one lane in order (``jobs`` 1), or the
    training lane beside the rest."""
    if jobs <= 1:
        return [list(files)]
    training = [f for f in files if f.stem in TRAINING_LANE]
    rest = [f for f in files if f.stem not in TRAINING_LANE]
    return [lane for lane in (training, rest) if lane]


#: How much more work the full profile does than quick, per notebook, read off each notebook's
#: ``parameters``-driven settings (1 where the two profiles run the same); the estimate of a full run
#: scales quick's recorded durations by these until a full run of its own is recorded.
FULL_WORK_VS_QUICK = {
    "01_bcf_locomotion": 81 / 33,  # 81 lags on the continuum, not 33
    "03_1_trpo": 3 * 2.0,  # three seeds, not one; up to 600 TRPO iterations to 1 %, not 300 to 5 %
    "03_4_training": 2.0 * 1.5,  # up to 600 iterations to 1 %; the DRL-only baseline 300 iterations, not 60
    "04_calibration": 81 / 33,  # 81-point maps, 25-point grids, 8 restarts: each about 2 - 2.5x
    "05_2_testing_results": 4 * 4 / 3,  # 1280 x 720 for 4 s, not 640 x 360 for 3 s
    "hw_01_thrust": 15 / 8,  # 15 s per trial, not 8
    "hw_02_swim": 15 / 8,
    "hw_03_turn": 15 / 8,
    "hw_04_backward": 15 / 8,
    "hw_05_fit_twin": 3.0,  # longer trials, a fourth swim, twice the screen, 3 starts of 4 iterations
}


def durations_record(profile: str) -> dict | None:
    """The last recorded run of ``profile`` on this machine (``build/durations.json``, when it is of
    that profile), else the one kept with the code (``data/profiles/durations_<profile>.json``, a
    run on the project's 2-core machines), else None."""
    import json

    for f in (paths.BUILD / "durations.json", paths.DATA / "profiles" / f"durations_{profile}.json"):
        if f.exists():
            try:
                d = json.loads(f.read_text())
            except ValueError:
                continue
            if d.get("profile") == profile and d.get("durations"):
                return {**d, "source": str(f.relative_to(paths.ROOT) if f.is_relative_to(paths.ROOT) else f)}
    return None


def estimate(profile: str, files: list[Path], jobs: int = 1) -> dict | None:
    """How long a run of ``files`` will take: each notebook's duration from the last recorded run of
    the profile (:func:`durations_record`), or for a full profile never recorded, quick's scaled by
    :data:`FULL_WORK_VS_QUICK`; the wall clock is the longest lane's sum (:func:`lanes`). None when
    nothing is recorded."""
    rec, how = durations_record(profile), "recorded"
    if rec is None and profile == "full":
        rec, how = durations_record("quick"), "quick's record x the declared work factors"
    if rec is None:
        return None
    dur = rec["durations"]
    scale = FULL_WORK_VS_QUICK if how != "recorded" else {}
    known = [f for f in files if f.stem in dur]
    per = {f.stem: float(dur[f.stem]) * scale.get(f.stem, 1.0) for f in known}
    wall = max((sum(per.get(f.stem, 0.0) for f in lane) for lane in lanes(files, jobs)), default=0.0)
    return {
        "wall_s": wall,
        "per_notebook_s": per,
        "unknown": [f.stem for f in files if f.stem not in dur],
        "how": how,
        "source": rec["source"],
        "commit": rec.get("commit"),
    }


def estimate_line(profile: str, files: list[Path], jobs: int = 1) -> str:
    """One line saying :func:`estimate`'s answer (or that there is none) before a run."""
    e = estimate(profile, files, jobs)
    if e is None:
        return f"estimate: none (no recorded run of profile {profile} or quick on this machine)"
    extra = f"; {len(e['unknown'])} notebook(s) never timed" if e["unknown"] else ""
    return (
        f"estimate: about {e['wall_s'] / 60:.0f} min wall for {len(files)} notebooks, profile {profile} "
        f"({e['how']}: {e['source']}{', ' + e['commit'] if e.get('commit') else ''}{extra}; machines differ up to 2x)"
    )


class _Failed(Exception):
    pass


def tree_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a process tree has used: the process with its threads, the
    children it has waited for, and its descendants still running."""
    import psutil

    root = psutil.Process(pid)
    total = 0.0
    for proc in (root, *root.children(recursive=True)):
        try:
            t = proc.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += t.user + t.system + t.children_user + t.children_system
    return total


def _cpu_recording_kernel_manager(record: dict):
    """A kernel manager class for nbclient that stores, just before it shuts its kernel down,
    the CPU seconds of the kernel's process tree in ``record['cpu_s']`` (:func:`tree_cpu_s`):
    the notebook's computing, whatever the lanes beside it did."""
    import psutil
    from jupyter_client import AsyncKernelManager

    class CPURecordingKernelManager(AsyncKernelManager):
        async def shutdown_kernel(self, now: bool = False, restart: bool = False) -> None:
            try:
                record["cpu_s"] = tree_cpu_s(self.provisioner.process.pid)
            except (AttributeError, psutil.Error):  # no kernel process (left already): nothing to record
                pass
            await super().shutdown_kernel(now=now, restart=restart)

    return CPURecordingKernelManager


def _execute(src: Path, nb: Path, profile: str, seed: int, extra: dict | None) -> tuple[float, float | None]:
    """One notebook with papermill into build/; its duration and its kernel's CPU seconds (None
    when not measured), or _Failed naming the cell."""
    import papermill as pm
    from papermill.exceptions import PapermillExecutionError

    out = paths.BUILD / f"{src.stem}.ipynb"
    record: dict = {}
    t0 = time.time()
    print(f"[{src.stem}] running (profile={profile}) ...", flush=True)
    try:
        pm.execute_notebook(
            str(nb),
            str(out),
            parameters={"profile": profile, "seed": seed, **(extra or {})},
            kernel_name="python3",
            cwd=str(paths.NOTEBOOKS),
            progress_bar=False,
            log_output=False,
            # the kernel's start-up warning about its local TCP transport, once per notebook, says
            # nothing about the notebook: the kernel logs errors only
            extra_arguments=["--IPKernelApp.log_level=ERROR"],
            kernel_manager_class=_cpu_recording_kernel_manager(record),
        )
    except PapermillExecutionError as e:
        raise _Failed(
            f"FAILED: notebook {src.relative_to(paths.ROOT)}, cell {e.exec_count} "
            f"(index {e.cell_index}): {e.ename}: {e.evalue}\nexecuted copy with the traceback: {out}"
        ) from None
    dt = time.time() - t0
    cpu = record.get("cpu_s")
    print(f"[{src.stem}] done in {dt:.1f} s" + ("" if cpu is None else f" ({cpu:.0f} CPU s)"), flush=True)
    return dt, cpu


def _probe() -> float | None:
    """µs per physics step now (:func:`bcfrepl.bench.physics_probe_us`), rounded; None if it fails."""
    from .bench import physics_probe_us

    try:
        return round(physics_probe_us(), 2)
    except Exception as e:  # a probe must not cost the suite's results
        print(f"machine-speed probe failed: {type(e).__name__}: {e}", file=sys.stderr)
        return None


def kernel_pythonpath() -> str:
    """The ``PYTHONPATH`` the notebooks' kernels get: this tree's root first, then what was set."""
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(paths.ROOT)]
    return os.pathsep.join([str(paths.ROOT), *rest])


def run(
    profile: str = "quick", only: list[str] | None = None, seed: int = 0, extra: dict | None = None, jobs: int = 1
) -> int:
    """Every notebook (or those of ``only``) with papermill into build/; ``jobs`` >= 2 runs the
    training lane beside the rest (:data:`TRAINING_LANE`). Stops at the first failure (a lane
    running beside it ends its current notebook first); 0, or 1 on a failure."""
    from concurrent.futures import ThreadPoolExecutor

    if profile not in PROFILES:
        print(f"unknown profile {profile!r}; one of {PROFILES}", file=sys.stderr)
        return 2
    os.environ.setdefault("MUJOCO_GL", "egl")
    # the kernels run this tree's package: the kernel's own path has the notebooks' folder, not the
    # tree, and an editable install of another clone in the same environment would win otherwise
    os.environ["PYTHONPATH"] = kernel_pythonpath()
    paths.ensure(paths.BUILD, paths.FIGURES)
    files = sources(only)
    if not files:
        print("no notebooks found", file=sys.stderr)
        return 2
    nbs = dict(zip(files, sync(files)))
    print(estimate_line(profile, files, jobs), flush=True)
    cache_entries = sum(1 for _ in paths.CACHE.iterdir()) if paths.CACHE.is_dir() else 0
    probe = {"start": _probe()} if not only else {}
    # what else the machine did: its load average and this run's niceness (a wall clock beside other
    # work, or niced under it, is longer than alone; the CPU seconds are not)
    load = {"start": round(os.getloadavg()[0], 2)}
    t_start = time.time()
    durations: dict[str, float] = {}
    cpu_s: dict[str, float] = {}
    errors: list[str] = []  # a lane's failure: the other lane ends after its current notebook

    def run_lane(lane: list[Path]) -> None:
        for src in lane:
            if errors:
                return
            try:
                durations[src.stem], cpu = _execute(src, nbs[src], profile, seed, extra)
            except _Failed as e:
                errors.append(str(e))
                return
            if cpu is not None:
                cpu_s[src.stem] = cpu

    groups = lanes(files, jobs)
    with ThreadPoolExecutor(max_workers=len(groups)) as pool:
        for f in [pool.submit(run_lane, lane) for lane in groups]:
            f.result()
    if errors:
        print("\n".join(errors), file=sys.stderr)
        return 1
    durations = {f.stem: durations[f.stem] for f in files}  # in the suite's order
    wall_s = time.time() - t_start
    if probe:
        probe["end"] = _probe()
    load["end"] = round(os.getloadavg()[0], 2)
    import json

    f = paths.BUILD / "durations.json"
    runs = {k: round(v, 1) for k, v in durations.items()}
    cpus = {k: round(cpu_s[k], 1) for k in durations if k in cpu_s}
    last = json.loads(f.read_text()) if only and f.exists() else None
    if last is None or (last.get("profile"), last.get("seed")) == (profile, seed):
        # a partial run updates the record of the same profile and seed, and leaves another's alone
        runs = {**(last or {}).get("durations", {}), **runs}
        cpus = {**(last or {}).get("cpu_s", {}), **cpus}
        f.write_text(
            json.dumps(
                {
                    "profile": profile,
                    "seed": seed,
                    "durations": runs,
                    # each notebook's kernel process tree, CPU seconds (user + system; what the
                    # machine's cores did for it, whatever ran beside it)
                    "cpu_s": {k: cpus[k] for k in runs if k in cpus},
                    # the whole suite's wall clock, lanes and cache (a partial run knows only its own)
                    **(
                        {}
                        if only
                        else {
                            "jobs": len(groups),
                            "wall_s": round(wall_s, 1),
                            "cache_entries_at_start": cache_entries,
                            # the machine's speed before and after (bcfrepl.bench.physics_probe_us)
                            "probe_us_per_step": probe,
                            "load_average_1min": load,
                            "nice": os.nice(0),
                        }
                    ),
                    "commit": git_state().label(),
                    "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
                }
            )
        )
    if not only:  # the whole suite ran: build the report
        from .report import build

        print(f"report: {build()}")
    written = sorted(f for f in paths.FIGURES.glob("*") if f.is_file() and f.stat().st_mtime >= t_start - 1)
    print(
        f"\n{len(files)} notebooks in {time.time() - t_start:.1f} s (profile {profile}, {len(groups)} lane(s)); "
        f"{len(written)} figures/tables written:"
    )
    for f in written:
        print(f"  {f.relative_to(paths.ROOT) if f.is_relative_to(paths.ROOT) else f}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bcfrepl.notebooks")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--profile", default="quick", choices=PROFILES)
    r.add_argument("--only", nargs="*", help="notebook name prefixes")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="2: the TRPO notebooks (03_1, 03_4) as a lane beside the others (default 1: one at a time)",
    )
    sub.add_parser("sync")
    sub.add_parser("list")
    e = sub.add_parser("estimate", help="how long a run would take, from the recorded runs (nothing is run)")
    e.add_argument("--profile", default="quick", choices=PROFILES)
    e.add_argument("--only", nargs="*", help="notebook name prefixes")
    e.add_argument("--jobs", type=int, default=1, metavar="N")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        return run(args.profile, args.only, args.seed, jobs=args.jobs)
    if args.cmd == "estimate":
        print(estimate_line(args.profile, sources(args.only), args.jobs))
        return 0
    if args.cmd == "sync":
        for p in sync():
            print(p)
        return 0
    for p in sources():
        print(p.relative_to(paths.ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())

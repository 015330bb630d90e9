"""Benchmarks (``make bench``), each measured side by side in one run; not tests.

Timings on the project's machines are noisy: every figure is the median of several
interleaved repetitions, and ratios are taken between runs made in the same loop.

Parts: the physics path of the dm_control ``thrust`` task against raw MuJoCo stepping of
the same model and commands; the gait evaluator's throughput against single-thread raw
stepping; then whatever the other packages register (``bench()`` in
``bcfrepl.<pkg>.bench`` modules: rl, video, logs, fluid), when present.
"""

from __future__ import annotations

import importlib
import os
import statistics
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

os.environ.setdefault("MUJOCO_GL", "egl")


def _median(xs):
    return statistics.median(xs)


def bench_task_vs_raw(reps: int = 11, episodes: int = 5, episode_s: float = 4.0) -> dict:
    """Physics steps/s: thrust task through dm_control vs one native rollout of the same commands.

    The task runs whole episodes (reset, one control step per tail beat, observation and
    reward from the last cycle); the raw reference steps the same model from the same state
    with the same joint commands in one ``mujoco.rollout`` call, recording the same sensors
    (what the task needs: the load cell and joint angles at every step). Repetitions are
    interleaved; the ratio is the median of the per-repetition ratios, by wall clock and by
    process CPU time (the latter is less disturbed by other processes on a shared machine).
    """
    from . import tasks
    from .cpg import CPG

    env = tasks.load("thrust", task_kwargs={"random": 0, "initial_lag_rad": 0.8})
    m = env.physics.model.ptr
    n_phys = int(round(episode_s / m.opt.timestep))
    cpg = CPG(1, 4)
    cpg.set(psi_rad=0.8)
    cpg.reset()
    cmds = cpg.rollout(n_phys, m.opt.timestep)
    ctrl = np.zeros((1, n_phys, m.nu))
    ctrl[0, :, :4] = cmds[0]
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    roll = mj_rollout.Rollout(nthread=0)
    sens = np.empty((1, n_phys, m.nsensordata))
    sub = round(env.control_timestep() / m.opt.timestep)
    task_rate, raw_rate, ratios, cpu_ratios = [], [], [], []
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        steps = 0
        for _ in range(episodes):
            ts = env.reset()
            while not ts.last():
                ts = env.step(np.full(3, 0.8))
                steps += 1
        t_task, c_task = time.perf_counter() - w0, time.process_time() - c0
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(episodes):
            roll.rollout(m, d, s0[None], ctrl, sensordata=sens)
        t_raw, c_raw = time.perf_counter() - w0, time.process_time() - c0
        task_rate.append(steps * sub / t_task)
        raw_rate.append(episodes * n_phys / t_raw)
        ratios.append(task_rate[-1] / raw_rate[-1])
        cpu_ratios.append((steps * sub / c_task) / (episodes * n_phys / c_raw))
    return {
        "task_steps_per_s": _median(task_rate),
        "raw_steps_per_s": _median(raw_rate),
        "ratio": _median(ratios),
        "ratio_cpu_time": _median(cpu_ratios),
        "reps": reps,
        "ratio_quartiles": [float(np.percentile(ratios, 25)), float(np.percentile(ratios, 75))],
    }


def bench_gait_map(n_gaits: int = 128, reps: int = 3) -> dict:
    """Gait evaluator (mount + free swim, both cores) vs single-thread raw stepping of the same model."""
    from .gaits import EvalConfig, Gait, evaluate
    from .model import make_model
    from .params import load_params

    params = load_params("default")
    gaits = [Gait.make(p) for p in np.linspace(0.0, 2.0, n_gaits)]
    cfg = EvalConfig()
    steps_per_gait = int(round(cfg.mount_cycles / 0.002)) + int(round(cfg.swim_cycles / 0.002))
    m = make_model(params, "swim")
    d = mujoco.MjData(m)
    d.ctrl[:4] = 0.2
    rates, raw, gpm = [], [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        evaluate(gaits, params, cfg)
        dt = time.perf_counter() - t0
        rates.append(n_gaits * steps_per_gait / dt)
        gpm.append(n_gaits / dt * 60)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, 20000)
        raw.append(20000 / (time.perf_counter() - t0))
    return {
        "gaits_per_min": _median(gpm),
        "steps_per_s_all_cores": _median(rates),
        "raw_steps_per_s_one_thread": _median(raw),
        "ratio_vs_one_thread": _median(rates) / _median(raw),
        "n_gaits": n_gaits,
        "nthread": os.cpu_count(),
    }


def physics_probe_us(nsteps: int = 2500, reps: int = 5) -> float:
    """The machine's speed now: median microseconds per physics step of the default thrust model
    driven by its CPG (one simulation, one thread, the EBT plugin in the step), over ``reps``
    runs of ``nsteps`` steps after one untimed run. About a second in all; the notebook runner
    records it before and after the suite, so that wall clocks of different runs or machines
    can be read against what the machine could do at the time (a shared machine's speed drifts)."""
    from .cpg import CPGConfig
    from .params import load_params
    from .sim import BatchSim

    sim = BatchSim(load_params("default"), "thrust", nsim=1, nthread=1, cpg_config=CPGConfig())
    sim.cpg.set(freq_hz=1.0, psi_rad=np.full((1, sim.n_joints - 1), 0.8), amp_rad=0.3, offset_rad=0.0)
    sim.cpg.reset()
    sim.run(nsteps)
    per_step = []
    for _ in range(reps):
        t0 = time.perf_counter()
        sim.run(nsteps)
        per_step.append((time.perf_counter() - t0) / nsteps * 1e6)
    return _median(per_step)


PLUGINS = ("bcfrepl.rl.bench", "bcfrepl.video.bench", "bcfrepl.rig.bench", "bcfrepl.speed_limits.bench")


def rl_lines(record: dict) -> dict:
    """README lines from ``bcfrepl.rl.bench.bench()``'s nested record (collection, training, sb3)."""
    out = {}
    tp = record.get("throughput")
    if tp:
        out["rl collection"] = (
            f"Collector + ThrustEnv {tp['collector_steps_per_s'] / 1e3:.0f} k steps/s vs raw "
            f"mujoco.batch {tp['raw_batch_steps_per_s'] / 1e3:.0f} k steps/s: "
            f"{100 * tp['ratio']:.0f} % (target >= 70 %), {tp['n_envs']} robots"
        )
    for prof in ("quick", "full"):
        rows = record.get(f"gaits_{prof}")
        if rows:
            out[f"rl {prof} training"] = "; ".join(
                f"{r['target_N']:g} N: {r['wall_s']:.1f} s ({r['iterations']} it, {100 * r['final_rel_error']:.1f} %)"
                for r in rows
            )
    sb3 = record.get("sb3")
    if sb3:
        parts = []
        for row in sb3["summary"]:
            o, r = row["ours"], row["sb3-contrib"]
            ret = (
                f"error {100 * o['median_rel_error']:.1f} % vs {100 * r['median_rel_error']:.1f} %"
                if "median_rel_error" in o
                else f"return {o['median_return']:.0f} vs {r['median_return']:.0f}"
            )
            parts.append(f"{row['task']}: {ret}, wall {o['median_wall_s']:.1f} s vs {r['median_wall_s']:.1f} s")
        out[f"TRPO ours vs sb3-contrib (medians of {len(sb3['seeds'])} seeds)"] = "; ".join(parts)
    return out


def main(argv=None) -> int:
    import json

    from . import paths

    print(
        f"bcfrepl bench on {os.cpu_count()} cores, mujoco {mujoco.__version__} (medians of repeated, interleaved runs)"
    )
    lines, records = {}, {}
    r = bench_task_vs_raw()
    lines["thrust task through dm_control vs raw MuJoCo"] = (
        f"{r['task_steps_per_s']:,.0f} vs {r['raw_steps_per_s']:,.0f} physics steps/s (one native rollout of the "
        f"same model, commands and recorded sensors): ratio {r['ratio']:.2f} by wall clock (quartiles "
        f"{r['ratio_quartiles'][0]:.2f}-{r['ratio_quartiles'][1]:.2f}), {r['ratio_cpu_time']:.2f} by CPU time "
        f"(target >= 0.9)"
    )
    g = bench_gait_map()
    lines["gait map"] = (
        f"{g['gaits_per_min']:,.0f} gaits/min (mount 3 cycles + free swim 12 cycles each): 1,000 gaits in "
        f"{1000 / g['gaits_per_min']:.1f} min (target <= 5); {g['steps_per_s_all_cores']:,.0f} physics steps/s on "
        f"{g['nthread']} cores vs {g['raw_steps_per_s_one_thread']:,.0f} raw single-thread mj_step "
        f"(x{g['ratio_vs_one_thread']:.2f})"
    )
    for k, v in lines.items():
        print(f"[{k}] {v}")
    for modname in PLUGINS:
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as e:
            if e.name and modname.startswith(e.name):
                continue
            raise
        print(f"\n[{modname}]", flush=True)
        out = mod.bench()
        if isinstance(out, dict):  # one compact line per package; nested records stay in "records"
            flat = [
                f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                for k, v in out.items()
                if isinstance(v, (int, float, str)) and not str(v).startswith("/")
            ]
            if flat:
                lines[modname] = ", ".join(flat)
            if modname == "bcfrepl.rl.bench":
                lines.update(rl_lines(out))
            records[modname] = out
    paths.ensure(paths.BUILD)
    (paths.BUILD / "bench.json").write_text(
        json.dumps(
            {"date": time.strftime("%Y-%m-%d"), "cores": os.cpu_count(), "lines": lines, "records": records},
            indent=1,
            default=str,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

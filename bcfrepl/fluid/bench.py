"""Benchmark of the reactive-force plugin (``make bench``): cost per physics step, ebt against quasisteady.

Both models step the same commands (4 gaits x 5000 steps) through ``mujoco.rollout`` on the
calling thread, at the same 2 ms step, interleaved (the order alternates between repetitions).
Each repetition is timed twice: by the thread's CPU time (``time.thread_time``: what a step
costs, not counting the time the thread waits while other processes hold the cores) and by wall
clock. The figures are medians over the repetitions of the per-repetition ratio ebt / quasisteady.
"""
from __future__ import annotations

import statistics
import time

import numpy as np

TARGET_RATIO = 1.3


def bench(reps: int = 7, nsteps: int = 5000, nsim: int = 4) -> dict:
    import mujoco
    from mujoco import rollout as mj_rollout

    from ..cpg import CPG
    from ..model import make_model
    from ..params import load_params
    if reps < 1 or nsteps < 1 or nsim < 1:
        raise ValueError(f"bench: reps, nsteps and nsim must be >= 1, got {reps}, {nsteps}, {nsim}")
    out = {}
    roll = mj_rollout.Rollout(nthread=0)  # the calling thread: thread_time measures the stepping
    for mount in ("thrust", "swim"):
        models = {fm: make_model(load_params("default", fluid_model=fm), mount) for fm in ("quasisteady", "ebt")}
        cpg = CPG(nsim, 4)
        cpg.set(psi_rad=np.linspace(0.2, 1.0, nsim)[:, None])
        cpg.reset()
        cmds = cpg.rollout(nsteps, 0.002)
        cpu = {fm: [] for fm in models}
        wall = {fm: [] for fm in models}
        for r in range(reps):
            for fm in (("quasisteady", "ebt") if r % 2 == 0 else ("ebt", "quasisteady")):
                m = models[fm]
                d = mujoco.MjData(m)
                spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
                s0 = np.empty(mujoco.mj_stateSize(m, spec))
                mujoco.mj_getState(m, d, s0, spec)
                ctrl = np.zeros((nsim, nsteps, m.nu))
                ctrl[..., :4] = cmds
                c0, w0 = time.thread_time(), time.perf_counter()
                roll.rollout([m] * nsim, [d], np.tile(s0, (nsim, 1)), ctrl)
                cpu[fm].append((time.thread_time() - c0) / (nsim * nsteps) * 1e6)
                wall[fm].append((time.perf_counter() - w0) / (nsim * nsteps) * 1e6)
        rc = statistics.median(e / q for e, q in zip(cpu["ebt"], cpu["quasisteady"]))
        rw = statistics.median(e / q for e, q in zip(wall["ebt"], wall["quasisteady"]))
        qs_us, ebt_us = statistics.median(cpu["quasisteady"]), statistics.median(cpu["ebt"])
        out.update({f"{mount}_us_per_step_quasisteady_cpu": qs_us, f"{mount}_us_per_step_ebt_cpu": ebt_us,
                    f"{mount}_ratio_cpu": rc, f"{mount}_ratio_wall": rw})
        print(f"  {mount:6s}: quasisteady {qs_us:.2f} us/step, ebt {ebt_us:.2f} us/step (CPU time): "
              f"ratio {rc:.2f}x by CPU time, {rw:.2f}x by wall clock (target <= {TARGET_RATIO}x)", flush=True)
    out["target_ratio"] = TARGET_RATIO
    out["met"] = "yes" if all(out[f"{mt}_ratio_cpu"] <= TARGET_RATIO for mt in ("thrust", "swim")) else "no"
    return out


if __name__ == "__main__":
    bench()

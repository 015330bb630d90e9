"""Benchmark of the reactive-force plugin (``make bench``): cost per physics step, ebt against quasisteady.

Both models step the same commands (4 gaits x 5000 steps, from rest) through ``mujoco.rollout``
on the calling thread, at the same 2 ms step, interleaved gait by gait (one gait of one model,
then the same gait of the other; the order alternates), ``reps`` times. Each rollout is timed
twice: by the thread's CPU time (``time.thread_time``: what a step costs, without the time the
thread waits while other processes hold the cores) and by wall clock. The figures are medians
over the reps x gaits pairs of the ratio ebt / quasisteady, and median us per step.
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
    base = load_params("default")  # a benchmark main: the set is resolved here, once
    for mount in ("thrust", "swim"):
        models = {fm: make_model(base.replace(fluid_model=fm), mount) for fm in ("quasisteady", "ebt")}
        cpg = CPG(nsim, 4)
        cpg.set(psi_rad=np.linspace(0.2, 1.0, nsim)[:, None])
        cpg.reset()
        cmds = cpg.rollout(nsteps, 0.002)
        cpu = {fm: [] for fm in models}
        wall = {fm: [] for fm in models}
        setup = {}
        for fm, m in models.items():
            d = mujoco.MjData(m)
            spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
            s0 = np.empty(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, s0, spec)
            ctrl = np.zeros((nsim, nsteps, m.nu))
            ctrl[..., :4] = cmds
            setup[fm] = (m, d, s0[None], ctrl)
        # pairs as short as one gait (nsteps steps), so that both sides of a ratio see the same load
        for r in range(reps):
            for g in range(nsim):
                for fm in ("quasisteady", "ebt") if (r * nsim + g) % 2 == 0 else ("ebt", "quasisteady"):
                    m, d, s0, ctrl = setup[fm]
                    c0, w0 = time.thread_time(), time.perf_counter()
                    roll.rollout([m], [d], s0, ctrl[g : g + 1])
                    cpu[fm].append((time.thread_time() - c0) / nsteps * 1e6)
                    wall[fm].append((time.perf_counter() - w0) / nsteps * 1e6)
        rc = statistics.median(e / q for e, q in zip(cpu["ebt"], cpu["quasisteady"]))
        rw = statistics.median(e / q for e, q in zip(wall["ebt"], wall["quasisteady"]))
        qs_us, ebt_us = statistics.median(cpu["quasisteady"]), statistics.median(cpu["ebt"])
        out.update(
            {
                f"{mount}_us_per_step_quasisteady_cpu": qs_us,
                f"{mount}_us_per_step_ebt_cpu": ebt_us,
                f"{mount}_ratio_cpu": rc,
                f"{mount}_ratio_wall": rw,
            }
        )
        print(
            f"  {mount:6s}: quasisteady {qs_us:.2f} us/step, ebt {ebt_us:.2f} us/step (CPU time): "
            f"ratio {rc:.2f}x by CPU time, {rw:.2f}x by wall clock (target <= {TARGET_RATIO}x)",
            flush=True,
        )
    out["target_ratio"] = TARGET_RATIO
    out["met"] = "yes" if all(out[f"{mt}_ratio_cpu"] <= TARGET_RATIO for mt in ("thrust", "swim")) else "no"
    return out


if __name__ == "__main__":
    bench()

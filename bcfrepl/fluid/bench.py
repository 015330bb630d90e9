"""Benchmark of the reactive-force plugin (``make bench``): cost per physics step, ebt against quasisteady.

Both models step the same commands through ``mujoco.rollout`` on one thread, interleaved,
at the same 2 ms step; the figure is the median ratio of several repetitions.
"""
from __future__ import annotations

import statistics
import time

import numpy as np


def bench(reps: int = 5, nsteps: int = 5000, nsim: int = 4) -> dict:
    import mujoco
    from mujoco import rollout as mj_rollout

    from ..cpg import CPG
    from ..model import make_model
    from ..params import load_params
    out = {}
    for mount in ("thrust", "swim"):
        models = {fm: make_model(load_params("default", fluid_model=fm), mount) for fm in ("quasisteady", "ebt")}
        cpg = CPG(nsim, 4)
        cpg.set(psi_rad=np.linspace(0.2, 1.0, nsim)[:, None])
        cpg.reset()
        cmds = cpg.rollout(nsteps, 0.002)
        us = {fm: [] for fm in models}
        for _ in range(reps):
            for fm, m in models.items():
                d = mujoco.MjData(m)
                spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
                s0 = np.empty(mujoco.mj_stateSize(m, spec))
                mujoco.mj_getState(m, d, s0, spec)
                ctrl = np.zeros((nsim, nsteps, m.nu))
                ctrl[..., :4] = cmds
                roll = mj_rollout.Rollout(nthread=1)
                t0 = time.perf_counter()
                roll.rollout([m] * nsim, [mujoco.MjData(m)], np.tile(s0, (nsim, 1)), ctrl)
                us[fm].append((time.perf_counter() - t0) / (nsim * nsteps) * 1e6)
        med = {fm: statistics.median(v) for fm, v in us.items()}
        ratios = [e / q for e, q in zip(us["ebt"], us["quasisteady"])]
        out[mount] = {"us_per_step_quasisteady": med["quasisteady"], "us_per_step_ebt": med["ebt"],
                      "ratio_median": statistics.median(ratios)}
        print(f"  {mount:6s}: quasisteady {med['quasisteady']:.2f} us/step, ebt {med['ebt']:.2f} us/step, "
              f"ratio {out[mount]['ratio_median']:.2f}x (target <= 1.3x)")
    return out


if __name__ == "__main__":
    bench()

"""`make bench`'s measurement of the dm_control task against raw MuJoCo runs and is well formed
(the figures themselves are benchmarks, not tests)."""

import math

from bcfrepl.bench import bench_task_vs_raw


def test_task_vs_raw_bench_runs():
    r = bench_task_vs_raw(reps=2, episodes=1)
    assert r["task_steps_per_s"] > 1000 and r["raw_steps_per_s"] > 1000
    for k in ("ratio", "ratio_cpu_time"):
        assert math.isfinite(r[k]) and 0.05 < r[k] < 5

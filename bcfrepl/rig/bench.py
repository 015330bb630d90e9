"""Benchmarks of the trial logs and the rig's twin (``make bench`` calls :func:`bench`); not tests.

- writer throughput: our crash-safe TrialWriter (chunks closed every 0.25 s, fsync) against
  MCAP's default chunked Writer, same JSON messages, interleaved, medians of 5;
- reader throughput of :func:`bcfrepl.logs.read_log` + arrays;
- the simulated twin: trial seconds per wall second with logging (``bcfrepl.rig.trials.bench``).
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path


def _msgs(n):
    return [{"frame_id": "mount", "force_N": {"x": 0.001 * i, "y": -0.5, "z": 0.0}} for i in range(n)]


def bench(n: int = 20000, reps: int = 5) -> dict:
    from mcap.writer import Writer

    from ..logs.mcap_io import TrialWriter, read_log

    msgs = _msgs(n)
    ours, default, read = [], [], []
    with tempfile.TemporaryDirectory() as d:
        for r in range(reps):
            p = Path(d) / f"ours{r}.mcap"
            t0 = time.perf_counter()
            with TrialWriter(p, epoch_s=0.0) as w:
                for i, m in enumerate(msgs):
                    w.write("/mount/force", m, i * 0.002)
            ours.append(n / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            log = read_log(p)
            log.arrays("/mount/force")
            read.append(n / (time.perf_counter() - t0))
            p2 = Path(d) / f"default{r}.mcap"
            t0 = time.perf_counter()
            with open(p2, "wb") as f:
                w2 = Writer(f)
                w2.start()
                cid = w2.register_channel(
                    "/mount/force", "json", w2.register_schema("bcfrepl.Force", "jsonschema", b"{}")
                )
                for i, m in enumerate(msgs):
                    body = {"timestamp": {"sec": 0, "nsec": i}, **m}
                    w2.add_message(
                        cid, log_time=i, publish_time=i, data=json.dumps(body, separators=(",", ":")).encode()
                    )
                w2.finish()
            default.append(n / (time.perf_counter() - t0))
    out = {
        "trialwriter_msgs_per_s": statistics.median(ours),
        "default_mcap_writer_msgs_per_s": statistics.median(default),
        "read_log_arrays_msgs_per_s": statistics.median(read),
    }
    out["trialwriter_vs_default_ratio"] = out["trialwriter_msgs_per_s"] / out["default_mcap_writer_msgs_per_s"]
    for k, v in out.items():
        print(f"  {k:36s} {v:12.3g}")
    from .trials import bench as rig_bench

    out.update(rig_bench())
    return out


if __name__ == "__main__":
    bench()

"""A recording process killed with SIGKILL: what survives (bcfrepl.logs.mcap_io).

A child process writes load-cell-like messages at 500 Hz, stamped with the wall clock, and
prints each second how far it got; the parent kills it ~2.6 s in and reads the file.
Measured side by side: MCAP's default chunked writer + its seeking reader (recovers
nothing), and our TrialWriter + read_log (everything older than ~1 s must be there).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

CHILD = textwrap.dedent("""
    import sys, time, json
    kind, path = sys.argv[1], sys.argv[2]
    t0 = time.time()
    if kind == "ours":
        from bcfrepl.logs import TrialWriter
        w = TrialWriter(path, {"what": "crash test"}, epoch_s=0.0)
        put = lambda i, t: w.write("/mount/force", {"frame_id": "mount",
                                                    "force_N": {"x": float(i), "y": 0.0, "z": 0.0}}, stamp_s=t)
    else:
        from mcap.writer import Writer
        f = open(path, "wb"); w = Writer(f); w.start()
        sid = w.register_schema("bcfrepl.Force", "jsonschema", b"{}")
        cid = w.register_channel("/mount/force", "json", sid)
        put = lambda i, t: w.add_message(cid, log_time=int(t * 1e9), publish_time=int(t * 1e9),
                                         data=json.dumps({"i": i}).encode())
    print("started", flush=True)
    i = 0
    while True:
        t = time.time()
        put(i, t)
        i += 1
        time.sleep(max(0.0, t0 + i * 0.002 - time.time()))
""")


def _record_and_kill(kind: str, path, run_s: float = 2.6):
    env = dict(os.environ, MUJOCO_GL="egl")
    p = subprocess.Popen([sys.executable, "-c", CHILD, kind, str(path)], stdout=subprocess.PIPE, env=env, text=True)
    assert p.stdout.readline().strip() == "started"
    time.sleep(run_s)
    t_kill = time.time()
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    assert p.returncode == -signal.SIGKILL
    return t_kill


def test_default_mcap_writer_loses_the_open_chunk(tmp_path):
    """The baseline the issue describes: the seeking reader recovers nothing."""
    from mcap.reader import make_reader

    from bcfrepl.logs import LogError, read_log

    path = tmp_path / "default.mcap"
    _record_and_kill("default", path)
    with open(path, "rb") as f:
        with pytest.raises(Exception):  # noqa: B017 (whatever the seeking reader raises on a cut file)
            list(make_reader(f).iter_messages())
    # and our streaming reader finds no message either: ~2.6 s of data (~1300 messages,
    # well under the 1 MiB chunk) sat in the writer's memory; not even the header (held in
    # Python's file buffer) reached the disk
    size = path.stat().st_size
    print(f"\ndefault mcap Writer, SIGKILL after 2.6 s: file of {size} bytes")
    if size >= 8:
        log = read_log(path)
        assert not log.complete and log.count("/mount/force") == 0
    else:
        with pytest.raises(LogError, match="empty file|not an MCAP file"):
            read_log(path)


def test_trial_writer_keeps_everything_older_than_one_second(tmp_path):
    from bcfrepl.logs import read_log

    path = tmp_path / "ours.mcap"
    t_kill = _record_and_kill("ours", path)
    log = read_log(path)
    assert not log.complete
    assert log.metadata["trial"]["what"] == "crash test"
    a = log.arrays("/mount/force")
    n = len(a["time_s"])
    # a contiguous prefix: messages 0..n-1, in order
    assert n > 500
    assert (a["force_N.x"] == range(n)).all()
    lost_s = t_kill - a["time_s"][-1]
    print(
        f"\nSIGKILL after {a['time_s'][-1] - a['time_s'][0]:.2f} s of recording: {n} messages recovered, "
        f"last one {lost_s:.3f} s before the kill"
    )
    assert lost_s < 1.0

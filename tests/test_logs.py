"""Trial logs: round trip, schemas, readers, CLI `bcfrepl log info|export`, standard readers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from bcfrepl import paths
from bcfrepl.cli import main
from bcfrepl.logs import LogError, TrialWriter, read_log
from bcfrepl.logs import schemas as S

SAMPLES = sorted((paths.DATA / "logs").glob("*.mcap"))


def _write(path, n=200, gap_at=None):
    with TrialWriter(path, {"kind": "test", "params": {"a": 1}}, epoch_s=1_700_000_000.0) as w:
        for i in range(n):
            t = i * 0.002 + (0.5 if gap_at is not None and i >= gap_at else 0.0)
            w.write("/mount/force", {"frame_id": "mount", "force_N": {"x": 0.01 * i, "y": -1.0, "z": 0.0}}, t)
            if i % 5 == 0:
                w.write(
                    "/mocap/head",
                    {
                        "frame_id": "pool",
                        "pose": {
                            "position": {"x": 1.0, "y": 2.0, "z": 0.0},
                            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                        },
                    },
                    t,
                    log_time_s=t + 0.015,
                )
                w.write("/servo/joints", {"command_rad": [0.1, 0.2, 0.3, 0.4], "measured_rad": [0.0, 0.1, 0.2, 0.3]}, t)
        w.log("INFO", "trial start", 0.0)
        w.log("ERROR", "fault: test", n * 0.002)
    return path


def test_round_trip_arrays_frames_events(tmp_path):
    log = read_log(_write(tmp_path / "a.mcap"))
    assert log.complete and log.truncation is None
    assert log.metadata["trial"]["params"] == {"a": 1} and log.metadata["trial"]["kind"] == "test"
    a = log.arrays("/mount/force")
    assert np.allclose(a["time_s"], np.arange(200) * 0.002, atol=1e-9)  # integer-ns epoch: no float blur
    assert np.allclose(a["force_N.x"], 0.01 * np.arange(200)) and (a["force_N.y"] == -1).all()
    m = log.arrays("/mocap/head")
    assert np.allclose(m["log_time_s"] - m["time_s"], 0.015, atol=1e-9)  # latency kept
    j = log.arrays("/servo/joints")
    assert j["command_rad"].shape == (40, 4) and np.allclose(j["measured_rad"][0], [0, 0.1, 0.2, 0.3])
    df = log.frame("/servo/joints")
    assert {"command_rad.0", "command_rad.3", "measured_rad.3", "time_s"} <= set(df.columns)
    assert [e[1:] for e in log.events()] == [("INFO", "trial start"), ("ERROR", "fault: test")]


def test_writer_rejects_unknown_topic_and_bad_message(tmp_path):
    with TrialWriter(tmp_path / "x.mcap", validate=True) as w:
        with pytest.raises(ValueError, match="unknown topic"):
            w.write("/nope", {}, 0.0)
        with pytest.raises(ValueError, match="force_N: missing"):
            w.write("/mount/force", {"frame_id": "mount"}, 0.0)


def test_schema_names_are_foxglove_well_known():
    assert S.TOPICS["/mocap/head"]["title"] == "foxglove.PoseInFrame"
    assert S.TOPICS["/events"]["title"] == "foxglove.Log"
    assert S.TOPICS["/mount/force"]["title"].startswith("bcfrepl.")  # custom, documented
    for topic, sc in S.TOPICS.items():
        assert sc.get("description"), topic
        assert "timestamp" in sc["required"], topic


def _raw_mcap(path, schema_name, data: bytes, topic="/weird"):
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(schema_name, "jsonschema", b"{}")
        cid = w.register_channel(topic, "json", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=data)
        w.finish()
    return path


def test_unknown_schema_names_the_topic(tmp_path, capsys):
    p = _raw_mcap(tmp_path / "u.mcap", "acme.Thing", b'{"a": 1}')
    log = read_log(p)
    with pytest.raises(LogError, match=r"topic '/weird': unknown schema 'acme.Thing'"):
        log.arrays("/weird")
    assert main(["log", "info", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "/weird" in err[0] and "Traceback" not in err[0]
    assert main(["log", "export", str(p), "--csv", str(tmp_path / "csv")]) == 2


def test_malformed_message_names_topic_and_field(tmp_path, capsys):
    p = _raw_mcap(
        tmp_path / "m.mcap",
        "bcfrepl.Force",
        json.dumps({"timestamp": {"sec": 1, "nsec": 0}, "frame_id": "mount", "force_N": {"x": 1.0}}).encode(),
        topic="/mount/force",
    )
    with pytest.raises(LogError, match=r"'/mount/force'.*force_N.y: missing"):
        read_log(p).arrays("/mount/force")
    p2 = _raw_mcap(tmp_path / "j.mcap", "bcfrepl.Force", b"{not json", topic="/mount/force")
    assert main(["log", "info", str(p2)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_not_an_mcap_file(tmp_path, capsys):
    p = tmp_path / "n.mcap"
    p.write_bytes(b"hello world, not mcap")
    assert main(["log", "info", str(p)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert main(["log", "info", str(tmp_path / "missing.mcap")]) == 2


def test_truncated_file_recovers_a_prefix(tmp_path):
    p = _write(tmp_path / "t.mcap", n=3000)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    full, part = read_log(p), read_log(cut)
    assert not part.complete and part.truncation
    n = part.count("/mount/force")
    assert 0 < n < full.count("/mount/force")
    assert np.array_equal(part.arrays("/mount/force")["force_N.x"], full.arrays("/mount/force")["force_N.x"][:n])


def test_info_counts_rates_and_gaps(tmp_path, capsys):
    p = _write(tmp_path / "g.mcap", n=400, gap_at=200)
    info = read_log(p).info()
    row = {r["topic"]: r for r in info["topics"]}["/mount/force"]
    assert row["count"] == 400 and row["gaps"] == 1 and row["max_gap_s"] == pytest.approx(0.502, abs=1e-6)
    assert main(["log", "info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "/mount/force" in out and "bcfrepl.Force" in out and "complete" in out
    assert main(["log", "info", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["messages"] == info["messages"]


def test_export_csv(tmp_path):
    import pandas as pd

    p = _write(tmp_path / "e.mcap")
    out = tmp_path / "csv"
    assert main(["log", "export", str(p), "--csv", str(out)]) == 0
    df = pd.read_csv(out / "mount_force.csv")
    assert len(df) == 200 and np.allclose(df["force_N.x"], 0.01 * np.arange(200))
    assert (out / "servo_joints.csv").exists() and (out / "events.csv").exists()
    assert json.loads((out / "metadata.json").read_text())["trial"]["kind"] == "test"


def test_sample_logs_ship_and_are_small():
    assert len(SAMPLES) >= 4, "data/logs/ should hold the sample trial logs"
    assert sum(p.stat().st_size for p in SAMPLES) < 4 * 2**20


def test_sample_log_opens_with_the_plain_mcap_reader_without_our_code():
    """Foxglove-compatible: the mcap package alone reads schemas, channels, summary, messages."""
    code = r"""
import json, sys
from mcap.reader import make_reader
for path in sys.argv[1:]:
    with open(path, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        names = {sc.name for sc in s.schemas.values()}
        assert {"foxglove.PoseInFrame", "foxglove.Log"} <= names, names
        assert s.statistics.message_count > 100 and s.chunk_indexes
        n = 0
        for schema, channel, msg in r.iter_messages(topics=["/mocap/head"]):
            d = json.loads(msg.data)
            assert set(d) >= {"timestamp", "frame_id", "pose"} and set(d["pose"]["orientation"]) == set("xyzw")
            n += 1
        assert n > 50
        md = {m.name for m in r.iter_metadata()}
        assert "trial" in md, md
assert "bcfrepl" not in sys.modules
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code, *map(str, SAMPLES)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr

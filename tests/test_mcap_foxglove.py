"""Every MCAP file the suite ships or writes, read with Foxglove's own TypeScript reader
(@mcap/core from npm, run by node; tests/node/read_mcap.mjs), as Foxglove Studio opens them.

The files: the sample logs in data/logs/, a trial the simulated rig writes now, and a
recording SIGKILLed mid-run (tests/test_logs_crash.py makes one). For each: the streaming
reader (always) and the indexed reader (where the file has a summary) must see the same
topics, message counts and schema names as our Python reader (bcfrepl.logs.read_log), the
schema names must be the ones bcfrepl.logs.schemas declares, and every JSON payload must
parse. ``make test`` installs the reader with ``npm ci --prefix tests/node`` (package-lock.json
pins it and its dependencies by hash).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bcfrepl import paths
from bcfrepl.logs import read_log
from bcfrepl.logs import schemas as S

NODE_DIR = Path(__file__).resolve().parent / "node"
SCRIPT = NODE_DIR / "read_mcap.mjs"
SAMPLES = sorted((paths.DATA / "logs").glob("*.mcap"))


def _node() -> str:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: Foxglove's TypeScript MCAP reader cannot run")
    if not (NODE_DIR / "node_modules" / "@mcap" / "core" / "package.json").exists():
        pytest.skip("tests/node/node_modules is missing: run `npm ci --prefix tests/node` (make test does)")
    return node


def _foxglove(files: list[Path]) -> dict[str, dict]:
    r = subprocess.run(
        [_node(), str(SCRIPT), *map(str, files)], capture_output=True, text=True, timeout=120, cwd=NODE_DIR
    )
    assert r.returncode == 0, r.stderr
    out = [json.loads(line) for line in r.stdout.splitlines()]
    return {o["path"]: o for o in out}


def _python_view(path: Path) -> dict:
    log = read_log(path)
    return {
        "complete": log.complete,
        "topics": {t: (log.count(t), tp.schema_name, tp.message_encoding) for t, tp in log.topics.items()},
    }


def _foxglove_view(r: dict) -> dict:
    return {t: (v["count"], v["schema"], v["encoding"]) for t, v in r["topics"].items()}


def _assert_agrees(path: Path, fox: dict):
    py = _python_view(path)
    s = fox["streaming"]
    assert s["error"] is None, f"{path.name}: {s['error']}"
    assert s["bad_json"] == 0, f"{path.name}: {s['bad_json']} JSON payloads do not parse"
    assert _foxglove_view(s) == py["topics"], path.name
    assert s["complete"] == py["complete"], path.name
    for topic, (n, schema, enc) in py["topics"].items():
        assert n > 0 and enc == S.ENCODING and schema in S.BY_NAME, (path.name, topic, schema)
        assert S.TOPICS[topic]["title"] == schema, (path.name, topic)
    ix = fox["indexed"]
    if py["complete"]:
        assert ix["available"], f"{path.name}: {ix.get('reason')}"
        assert ix["bad_json"] == 0 and _foxglove_view(ix) == py["topics"], path.name
        assert ix["statistics_messages"] == sum(n for n, _, _ in py["topics"].values())
        assert ix["chunks"] >= 1
    else:
        assert not ix["available"], f"{path.name}: a file without footer read as indexed"


def test_shipped_sample_logs_read_by_foxglove():
    assert len(SAMPLES) >= 4
    fox = _foxglove(SAMPLES)
    for p in SAMPLES:
        _assert_agrees(p, fox[str(p)])
    names = {t["schema"] for r in fox.values() for t in r["streaming"]["topics"].values()}
    assert {"foxglove.PoseInFrame", "foxglove.Log", "bcfrepl.Force"} <= names
    thrust = next(r for k, r in fox.items() if "thrust" in Path(k).name)
    assert {"trial", "start", "end"} <= set(thrust["streaming"]["metadata"])


def test_written_and_killed_trials_read_by_foxglove(tmp_path):
    _node()
    from test_logs_crash import _record_and_kill

    trial = tmp_path / "trial.mcap"
    env = dict(os.environ, MUJOCO_GL="egl")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcfrepl.cli",
            "rig",
            "run",
            "thrust",
            "--backend",
            "sim",
            "--gait",
            "anguilliform",
            "--freq",
            "1.0",
            "--seconds",
            "2",
            "--out",
            str(trial),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    killed = tmp_path / "killed.mcap"
    _record_and_kill("ours", killed, run_s=1.5)
    fox = _foxglove([trial, killed])
    _assert_agrees(trial, fox[str(trial)])
    k = fox[str(killed)]
    _assert_agrees(killed, k)
    assert not k["streaming"]["complete"] and k["streaming"]["topics"]["/mount/force"]["count"] > 300

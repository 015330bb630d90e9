"""``bcfrepl log info FILE`` and ``bcfrepl log export FILE --csv DIR``: trial logs from the shell."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from ..errors import UsageError


def cmd_info(args) -> int:
    from .mcap_io import read_log

    log = read_log(args.file)
    info = log.info()
    problems = log.problems()
    if args.json:
        info["problems"] = problems
        print(json.dumps(info, allow_nan=True))
    else:
        state = (
            "complete"
            if info["complete"]
            else f"INCOMPLETE (recovered up to the cut: {info['truncation'] or 'no footer'})"
        )
        print(f"file      {info['file']}  ({info['size_bytes'] / 1024:.1f} KiB, {state})")
        meta = ", ".join(info["metadata"]) or "none"
        print(f"messages  {info['messages']} over {info['duration_s']:.3f} s; metadata: {meta}")
        md = log.metadata.get("trial", {})
        if md:
            g = md.get("gait") or {}
            print(
                f"trial     {md.get('kind')} on {md.get('backend')}, gait {g.get('name')} psi {g.get('psi_rad')}, "
                f"f {md.get('freq_hz')} Hz, commit {md.get('commit')}"
            )
        end = log.metadata.get("end")
        if end:
            print(f"stop      {end.get('stop_reason')} after {end.get('duration_s', float('nan')):.2f} s")
        print(
            f"{'topic':16s} {'schema':22s} {'count':>7s} {'start s':>9s} {'end s':>9s} {'rate Hz':>9s} "
            f"{'max gap s':>10s} {'gaps':>5s}"
        )
        for r in info["topics"]:
            f = lambda k, r=r: r.get(k, math.nan)  # noqa: E731
            print(
                f"{r['topic']:16s} {r['schema']:22s} {r['count']:7d} {f('start_s'):9.3f} {f('end_s'):9.3f} "
                f"{f('rate_hz'):9.2f} {f('max_gap_s'):10.4f} {r.get('gaps', 0):5d}"
            )
        print("gaps: intervals longer than 3x the topic's median interval")
    if problems:
        raise UsageError(problems[0] + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return 0


def cmd_export(args) -> int:
    from .mcap_io import read_log

    if not args.csv:
        raise UsageError("--csv DIR is required")
    log = read_log(args.file)
    out = Path(args.csv)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--csv: {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic in log.topics:
        df = log.frame(topic)  # raises LogError naming the topic
        name = re.sub(r"[^A-Za-z0-9]+", "_", topic).strip("_") or "root"
        path = out / f"{name}.csv"
        df.to_csv(path, index=False)
        written.append((path, len(df)))
    (out / "metadata.json").write_text(json.dumps(log.metadata, indent=1, allow_nan=True))
    for p, n in written:
        print(f"{p}  ({n} rows)")
    print(f"{out / 'metadata.json'}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("log", help="inspect and export MCAP trial logs")
    s = p.add_subparsers(dest="log_cmd", required=True)
    i = s.add_parser("info", help="topics, message counts, duration, rates and gaps of a log")
    i.add_argument("file")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(func=cmd_info)
    e = s.add_parser("export", help="one CSV per topic (fields flattened) and metadata.json")
    e.add_argument("file")
    e.add_argument("--csv", metavar="DIR", help="output directory")
    e.set_defaults(func=cmd_export)

"""``make verify``: are the suite's numbers reproducible? Two runs from an empty cache, compared.

Runs the notebook suite twice (``python -m bcfrepl.notebooks run --profile quick``), each in
a fresh process from an empty cache, writing its cache, figures and executed notebooks into
its own directories under build/verify/ (``BCFREPL_CACHE``, ``BCFREPL_FIGURES``,
``BCFREPL_BUILD``), so neither sees the other's results nor the user's data/cache and
figures/. Then compares every table under the two figures directories (CSV and markdown) byte for
byte and every number of the two replication tables (the PNG figures are counted apart), and writes build/verify.json:

- ``identical``: every table byte-identical (and the same set of files);
- ``identical_except_timings``: the same, but for columns of wall-clock timings;
- ``differing``: per differing file, which columns differ and by how much;
- ``n_numbers`` / ``n_numbers_differing``: the replication table's numeric cells.

The report (``make report``) and docs/reproducibility.md (``make readme``) show the result.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
#: columns that hold wall-clock timings (training time, time to reach a tolerance): they are
#: expected to differ between two runs and are reported apart from the numeric results
TIMING_COLUMN = re.compile(r"wall|reached at \(s\)|elapsed|seconds", re.I)
OUT = ROOT / "build" / "verify"


def run_once(name: str, profile: str, seed: int) -> tuple[Path, float]:
    base = OUT / name
    shutil.rmtree(base, ignore_errors=True)
    dirs = {k: base / k for k in ("cache", "figures", "build")}
    for d in dirs.values():
        d.mkdir(parents=True)
    env = dict(
        os.environ,
        BCFREPL_CACHE=str(dirs["cache"]),
        BCFREPL_FIGURES=str(dirs["figures"]),
        BCFREPL_BUILD=str(dirs["build"]),
        MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"),
    )
    env.pop("BCFREPL_NO_CACHE", None)
    t0 = time.time()
    cmd = [sys.executable, "-m", "bcfrepl.notebooks", "run", "--profile", profile, "--seed", str(seed)]
    print(f"[verify] run {name}: {' '.join(cmd)}", flush=True)
    with open(base / "log.txt", "w") as log:
        r = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    if r.returncode != 0:
        raise SystemExit(f"[verify] run {name} failed (exit {r.returncode}); see {base / 'log.txt'}")
    dt = time.time() - t0
    print(f"[verify] run {name}: {dt:.0f} s", flush=True)
    return dirs["figures"], dt


def read_table(path: Path) -> pd.DataFrame:
    """A CSV file, or a markdown table (figures/*.md) with its numeric columns as numbers."""
    if path.suffix != ".md":
        return pd.read_csv(path)
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith("|")]
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines]
    df = pd.DataFrame(rows[2:], columns=rows[0])
    for c in df.columns:
        num = pd.to_numeric(df[c], errors="coerce")
        if num.notna().all():
            df[c] = num
    return df


def describe_difference(a: Path, b: Path) -> tuple[str, bool]:
    """Which columns of two tables (CSV or markdown) differ, and by how much; and whether only
    timing columns (:data:`TIMING_COLUMN`) differ."""
    try:
        da, db = read_table(a), read_table(b)
    except Exception as e:  # not a table pandas reads
        return f"bytes differ ({e.__class__.__name__} reading as a table)", False
    if list(da.columns) != list(db.columns) or da.shape != db.shape:
        return f"shape or columns differ: {da.shape} {list(da.columns)[:8]} vs {db.shape} {list(db.columns)[:8]}", False
    parts, cols = [], []
    for c in da.columns:
        x, y = da[c], db[c]
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
            xv, yv = x.to_numpy(float), y.to_numpy(float)
            same = (xv == yv) | (np.isnan(xv) & np.isnan(yv))
            if not same.all():
                rel = np.abs(xv - yv) / np.maximum(np.abs(xv), 1e-300)
                parts.append(
                    f"{c}: {int((~same).sum())} of {len(same)} values, max relative {np.nanmax(rel[~same]):.2g}"
                )
                cols.append(c)
        else:
            same = (x.astype(str) == y.astype(str)).to_numpy()
            if not same.all():
                parts.append(f"{c}: {int((~same).sum())} of {len(same)} cells")
                cols.append(c)
    timing_only = bool(cols) and all(TIMING_COLUMN.search(str(c)) for c in cols)
    return ("; ".join(parts) or "bytes differ, values equal (formatting)") + (
        " (timings only)" if timing_only else ""
    ), (timing_only or not cols)


def numbers(df: pd.DataFrame) -> np.ndarray:
    return df.select_dtypes("number").to_numpy(float).ravel()


def compare(fa: Path, fb: Path) -> dict:
    """Every table (CSV and markdown) of two figures directories compared byte for byte, the
    replication table number by number; the figures (PNG) are counted apart."""
    a = {p.relative_to(fa).as_posix() for ext in ("*.csv", "*.md") for p in fa.rglob(ext)}
    b = {p.relative_to(fb).as_posix() for ext in ("*.csv", "*.md") for p in fb.rglob(ext)}
    diffs = {f: describe_difference(fa / f, fb / f) for f in sorted(a & b) if not filecmp.cmp(fa / f, fb / f, False)}
    differing = {f: d for f, (d, _) in diffs.items()}
    out = {
        "n_files": len(a | b),
        "files": sorted(a | b),
        "differing": differing,
        "only_in_first": sorted(a - b),
        "only_in_second": sorted(b - a),
    }
    rep = "table_replication.csv"
    if rep in a & b:
        x, y = numbers(pd.read_csv(fa / rep)), numbers(pd.read_csv(fb / rep))
        same = (x == y) | (np.isnan(x) & np.isnan(y)) if x.shape == y.shape else np.zeros(max(len(x), len(y)), bool)
        out["n_numbers"] = int(len(x))
        out["n_numbers_differing"] = int((~same).sum())
    pa = {p.relative_to(fa).as_posix() for p in fa.rglob("*.png")}
    pb = {p.relative_to(fb).as_posix() for p in fb.rglob("*.png")}
    out["n_csv"] = sum(f.endswith(".csv") for f in a | b)
    out["n_png"] = len(pa | pb)
    out["png_identical"] = sum(filecmp.cmp(fa / f, fb / f, False) for f in pa & pb)
    same_files = not out["only_in_first"] and not out["only_in_second"]
    out["identical"] = not differing and same_files
    out["identical_except_timings"] = same_files and all(ok for _, ok in diffs.values())
    return out


def _suite_seconds(log: Path) -> float | None:
    """The notebook runner's own total ("16 notebooks in 503.2 s") from a run's log."""
    m = re.findall(r"(\d+) notebooks in ([\d.]+) s", log.read_text()) if log.exists() else []
    return float(m[-1][1]) if m else None


def _commit() -> str:
    r = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    d = subprocess.run(
        ["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
    )
    changed = [ln[3:] for ln in d.stdout.splitlines() if ln.strip()]
    return r.stdout.strip() + (f" (with uncommitted changes to {', '.join(changed)})" if changed else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/verify.py", description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compare-only", action="store_true", help="compare the last two runs' figures again")
    args = ap.parse_args(argv)
    if args.compare_only:
        fa, fb, ta, tb = OUT / "a" / "figures", OUT / "b" / "figures", None, None
    else:
        fa, ta = run_once("a", args.profile, args.seed)
        fb, tb = run_once("b", args.profile, args.seed)
    result = compare(fa, fb)
    result.update(
        {
            "profile": args.profile,
            "seed": args.seed,
            "date": time.strftime("%Y-%m-%d"),
            "commit": _commit(),
            "machine": platform.platform(),
            "cores": os.cpu_count(),
            "run_seconds": [round(t) for t in (ta, tb) if t is not None],
            "notebook_seconds": [_suite_seconds(OUT / r / "log.txt") for r in ("a", "b")],
        }
    )
    previous = ROOT / "build" / "verify.json"
    if args.compare_only and previous.exists():  # keep the provenance of the runs themselves
        last = json.loads(previous.read_text())
        result.update({k: last[k] for k in ("date", "commit", "machine", "cores", "run_seconds") if k in last})
    (ROOT / "build").mkdir(exist_ok=True)
    (ROOT / "build" / "verify.json").write_text(json.dumps(result, indent=1))
    if result["identical"]:
        print(f"[verify] identical: {result['n_files']} tables, {result.get('n_numbers', 0)} replication numbers")
    else:
        print(f"[verify] {len(result['differing'])} of {result['n_files']} tables differ:")
        for f, why in result["differing"].items():
            print(f"  {f}: {why}")
        for f in result["only_in_first"] + result["only_in_second"]:
            print(f"  {f}: written by one run only")
    print(f"[verify] wrote {ROOT / 'build' / 'verify.json'}")
    return 0 if result["identical_except_timings"] else 1


if __name__ == "__main__":
    sys.exit(main())

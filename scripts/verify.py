"""``make verify``: are the suite's numbers reproducible? Two runs from an empty cache, compared.

Runs the notebook suite twice (``python -m bcfrepl.notebooks run --profile quick``), each in
a fresh process from an empty cache, writing its cache, figures and executed notebooks into
its own directories under build/verify/ (``BCFREPL_CACHE``, ``BCFREPL_FIGURES``,
``BCFREPL_BUILD``), so neither sees the other's results nor the user's data/cache and
figures/. Then compares every result table under the two figures directories (CSV and
markdown) byte for byte, every number of the two replication tables, and the PNG figures;
and writes build/verify.json:

- ``identical``: every result table byte-identical (and the same set of files);
- ``differing``: per differing result table, which columns differ and by how much;
- ``n_numbers`` / ``n_numbers_differing``: the replication table's numeric cells;
- ``timings``: the wall-clock tables under figures/timings/ (training times, times to a
  tolerance), which differ from run to run by nature: compared and described, never counted
  as results. A timing column in a result table makes that table differ: that is the rule
  that keeps timings apart.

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
sys.path.insert(0, str(ROOT))

from bcfrepl import paths  # noqa: E402
from bcfrepl.provenance import git_state  # noqa: E402

#: the folder of figures/ that holds wall-clock timings (they differ between two runs by nature)
TIMINGS = paths.TIMINGS.name
OUT = ROOT / "build" / "verify"


def run_once(name: str, profile: str, seed: int, tree: Path = ROOT, jobs: int = 1) -> tuple[Path, float]:
    """The notebooks of the source tree ``tree`` (this one, or a worktree of another commit)
    from an empty cache, into build/verify/NAME/ (``jobs``: this tree's lanes; another commit's
    runner is called as it was written, without the option)."""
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
    if tree != ROOT:  # the other commit's package and notebooks, run by this environment
        env.update(BCFREPL_ROOT=str(tree), PYTHONPATH=os.pathsep.join(filter(None, [str(tree), env.get("PYTHONPATH")])))
    t0 = time.time()
    cmd = [sys.executable, "-m", "bcfrepl.notebooks", "run", "--profile", profile, "--seed", str(seed)]
    if tree == ROOT:
        cmd += ["--jobs", str(jobs)]
    print(f"[verify] run {name}: {' '.join(cmd)}" + (f" in {tree}" if tree != ROOT else ""), flush=True)
    with open(base / "log.txt", "w") as log:
        r = subprocess.run(cmd, cwd=tree, env=env, stdout=log, stderr=subprocess.STDOUT)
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


def describe_difference(a: Path, b: Path) -> str:
    """Which columns of two tables (CSV or markdown) differ, and by how much."""
    try:
        da, db = read_table(a), read_table(b)
    except Exception as e:  # not a table pandas reads
        return f"bytes differ ({e.__class__.__name__} reading as a table)"
    if len(da) != len(db):
        return f"shape differs: {da.shape} {list(da.columns)[:8]} vs {db.shape} {list(db.columns)[:8]}"
    parts = [f"column {c!r} in one only" for c in list(da.columns) + list(db.columns) if (c in da) != (c in db)]
    for c in [c for c in da.columns if c in db.columns]:
        x, y = da[c], db[c]
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
            xv, yv = x.to_numpy(float), y.to_numpy(float)
            same = (xv == yv) | (np.isnan(xv) & np.isnan(yv))
            if not same.all():
                rel = np.abs(xv - yv) / np.maximum(np.abs(xv), 1e-300)
                parts.append(
                    f"{c}: {int((~same).sum())} of {len(same)} values, max relative {np.nanmax(rel[~same]):.2g}"
                )
        else:
            same = (x.astype(str) == y.astype(str)).to_numpy()
            if not same.all():
                parts.append(f"{c}: {int((~same).sum())} of {len(same)} cells")
    return "; ".join(parts) or "bytes differ, values equal (formatting)"


def numbers(df: pd.DataFrame) -> np.ndarray:
    return df.select_dtypes("number").to_numpy(float).ravel()


def _tables(d: Path, timings: bool) -> set[str]:
    """The tables (CSV and markdown) under a figures directory: the results, or the timings."""
    out = {p.relative_to(d).as_posix() for ext in ("*.csv", "*.md") for p in d.rglob(ext)}
    return {f for f in out if f.startswith(TIMINGS + "/") == timings}


def compare(fa: Path, fb: Path) -> dict:
    """Every result table (CSV and markdown) of two figures directories compared byte for byte,
    the replication table number by number, the figures (PNG) counted; the timing tables
    (figures/timings/) described apart."""
    a, b = _tables(fa, False), _tables(fb, False)
    differing = {
        f: describe_difference(fa / f, fb / f) for f in sorted(a & b) if not filecmp.cmp(fa / f, fb / f, False)
    }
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
    ta, tb = _tables(fa, True), _tables(fb, True)
    out["timings"] = {
        f: ("identical" if filecmp.cmp(fa / f, fb / f, False) else describe_difference(fa / f, fb / f))
        if f in ta & tb
        else "written by one run only"
        for f in sorted(ta | tb)
    }
    pa = {p.relative_to(fa).as_posix() for p in fa.rglob("*.png")}
    pb = {p.relative_to(fb).as_posix() for p in fb.rglob("*.png")}
    out["n_csv"] = sum(f.endswith(".csv") for f in a | b)
    out["n_png"] = len(pa | pb)
    out["png_identical"] = sum(filecmp.cmp(fa / f, fb / f, False) for f in pa & pb)
    out["identical"] = not differing and not out["only_in_first"] and not out["only_in_second"]
    return out


def worktree(rev: str) -> tuple[Path, str]:
    """A detached git worktree of ``rev`` under build/verify/ with its native kernels and
    fluid plugin built (the .so files are not in git); (path, full commit hash)."""
    sha = subprocess.run(
        ["git", "rev-parse", "--verify", f"{rev}^{{commit}}"], cwd=ROOT, capture_output=True, text=True
    )
    if sha.returncode != 0:
        raise SystemExit(f"[verify] --against {rev}: not a commit of this repository")
    sha = sha.stdout.strip()
    tree = OUT / f"tree-{sha[:10]}"
    if not tree.exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), sha], cwd=ROOT, check=True)
    build = (
        "from bcfrepl import native; [native.build(k, force=True) for k in ('cpg', 'cycle')]; "
        "from bcfrepl.fluid import plugin_library; plugin_library(force=True)"
    )
    env = dict(os.environ, BCFREPL_ROOT=str(tree), PYTHONPATH=str(tree))
    subprocess.run([sys.executable, "-c", build], cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)
    return tree, sha


def print_differences(result: dict, first: str, second: str) -> None:
    """The differing tables of a comparison, and those written by one side only (named)."""
    for f, why in result["differing"].items():
        print(f"  {f}: {why}")
    for f in result["only_in_first"]:
        print(f"  {f}: written by {first} only")
    for f in result["only_in_second"]:
        print(f"  {f}: written by {second} only")


def _suite_seconds(log: Path) -> float | None:
    """The notebook runner's own total ("16 notebooks in 503.2 s") from a run's log."""
    m = re.findall(r"(\d+) notebooks in ([\d.]+) s", log.read_text()) if log.exists() else []
    return float(m[-1][1]) if m else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/verify.py", description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--compare-only", action="store_true", help="compare the last two runs' figures again")
    ap.add_argument(
        "--against",
        metavar="REV",
        help="compare this tree with another commit instead (each from an empty cache; the other in a "
        "git worktree, run by this environment): did a change of code change a result? -> build/verify_against.json",
    )
    ap.add_argument("--jobs", type=int, default=1, help="this tree's notebook lanes (as make figures JOBS=)")
    args = ap.parse_args(argv)
    if args.against:
        return against(args.against, args.profile, args.seed, args.jobs)
    if args.compare_only:
        fa, fb, ta, tb = OUT / "a" / "figures", OUT / "b" / "figures", None, None
    else:
        fa, ta = run_once("a", args.profile, args.seed, jobs=args.jobs)
        fb, tb = run_once("b", args.profile, args.seed, jobs=args.jobs)
    result = compare(fa, fb)
    result.update(
        {
            "profile": args.profile,
            "seed": args.seed,
            "date": time.strftime("%Y-%m-%d"),
            "commit": git_state().label(files=True),
            "machine": platform.platform(),
            "cores": os.cpu_count(),
            "jobs": args.jobs,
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
        for f, why in result["timings"].items():
            print(f"  (timings, expected to differ) {f}: {why}")
    else:
        print(f"[verify] {len(result['differing'])} of {result['n_files']} tables differ:")
        print_differences(result, "one run", "one run")
    print(f"[verify] wrote {ROOT / 'build' / 'verify.json'}")
    return 0 if result["identical"] else 1


def against(rev: str, profile: str, seed: int, jobs: int = 1) -> int:
    """This tree's tables against commit ``rev``'s (``--against``): run "a" is ``rev``, run
    "b" this tree; written to build/verify_against.json, not to verify.json (the report's)."""
    tree, sha = worktree(rev)
    fa, ta = run_once("a", profile, seed, tree=tree)
    fb, tb = run_once("b", profile, seed, jobs=jobs)
    result = compare(fa, fb)
    result.update(
        {
            "against": sha,
            "jobs": jobs,
            "profile": profile,
            "seed": seed,
            "date": time.strftime("%Y-%m-%d"),
            "commit": git_state().label(files=True),
            "run_seconds": [round(ta), round(tb)],
        }
    )
    out = ROOT / "build" / "verify_against.json"
    out.write_text(json.dumps(result, indent=1))
    same = len(result["files"]) - len(result["differing"]) - len(result["only_in_first"] + result["only_in_second"])
    print(f"[verify] {sha[:10]} -> {result['commit']}: {same} of {result['n_files']} result tables byte-identical")
    print_differences(result, sha[:10], "this tree")
    subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, check=False)
    print(f"[verify] wrote {out}")
    return 0 if result["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())

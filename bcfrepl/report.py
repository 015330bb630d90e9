"""The replication report: one HTML page a person opens in a browser (build/report/index.html).

Built from the executed notebooks in build/ (each converted with nbconvert's HTML exporter,
code hidden) and the figures and tables they wrote: an index with the provenance (commit,
environment.lock hash, seeds, machine, durations), the replication table, every figure,
and links to each notebook's page. ``python -m bcfrepl.report`` (``make report``; run at the
end of ``make figures``).
"""
from __future__ import annotations

import base64
import hashlib
import html
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from . import paths


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(paths.ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


def provenance() -> dict:
    lock = paths.ROOT / "environment.lock"
    runs = {}
    f = paths.BUILD / "durations.json"
    if f.exists():
        runs = json.loads(f.read_text())
    return {"commit": _commit(), "environment.lock sha256": hashlib.sha256(lock.read_bytes()).hexdigest()[:16]
            if lock.exists() else "missing", "python": sys.version.split()[0], "machine": platform.platform(),
            "cores": os.cpu_count(), "built": time.strftime("%Y-%m-%d %H:%M:%S"), "profile": runs.get("profile", "?"),
            "seed": runs.get("seed", "?"), "notebook durations (s)": runs.get("durations", {})}


def _md_table_to_html(md: str) -> str:
    lines = [ln for ln in md.strip().splitlines() if ln.startswith("|")]
    if len(lines) < 2:
        return f"<pre>{html.escape(md)}</pre>"
    def cells(ln):
        return [c.strip() for c in ln.strip("|").split("|")]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cells(lines[0]))
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells(ln)) + "</tr>" for ln in lines[2:])
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def build(out_dir: Path | None = None, figures_dir: Path | None = None, build_dir: Path | None = None) -> Path:
    """Write the report (from ``build_dir``'s executed notebooks and ``figures_dir``'s figures and
    tables, by default build/ and figures/); returns the index page's path."""
    from nbconvert import HTMLExporter
    import nbformat

    figures = Path(figures_dir or paths.FIGURES)
    built = Path(build_dir or paths.BUILD)
    out_dir = out_dir or built / "report"
    out_dir.mkdir(parents=True, exist_ok=True)
    exporter = HTMLExporter()
    exporter.exclude_input = True
    pages = []
    for nb_path in sorted(built.glob("*.ipynb")):
        body, _ = exporter.from_notebook_node(nbformat.read(nb_path, as_version=4))
        (out_dir / f"{nb_path.stem}.html").write_text(body)
        pages.append(nb_path.stem)
    prov = provenance()
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>bcfrepl replication report</title>",
             "<style>body{font-family:sans-serif;max-width:1400px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:3px 6px}"
             "img{max-width:100%;border:1px solid #eee}</style></head><body>",
             "<h1>Replication report: Hameed et al. (2025), DRL + CPG for a BCF robot</h1>",
             "<h2>Provenance</h2><table>" + "".join(
                 f"<tr><th>{html.escape(k)}</th><td>{html.escape(json.dumps(v) if isinstance(v, dict) else str(v))}</td></tr>"
                 for k, v in prov.items()) + "</table>"]
    rep = figures / "table_replication.md"
    parts.append("<h2 id='replication-table'>Replication table</h2>")
    parts.append(_md_table_to_html(rep.read_text()) if rep.exists() else "<p>(notebook 07 has not run)</p>")
    parts.append("<h2>Notebooks</h2><ul>" + "".join(f"<li><a href='{p}.html'>{p}</a></li>" for p in pages) + "</ul>")
    parts.append("<h2>Figures</h2>")
    for f in sorted(figures.glob("*.png")):
        b64 = base64.b64encode(f.read_bytes()).decode()
        parts.append(f"<h3>{html.escape(f.name)}</h3><img alt='{html.escape(f.name)}' src='data:image/png;base64,{b64}'>")
    parts.append("<h2>Tables</h2>")
    for f in sorted(figures.glob("*.md")):
        if f.name == "table_replication.md":
            continue
        parts.append(f"<h3>{html.escape(f.name)}</h3>" + _md_table_to_html(f.read_text()))
    parts.append("</body></html>")
    index = out_dir / "index.html"
    index.write_text("\n".join(parts))
    return index


if __name__ == "__main__":
    print(build())

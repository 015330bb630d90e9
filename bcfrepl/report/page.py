"""The report's HTML page (build/report/index.html): its styles, tables, sections and provenance (:func:`build`).

The page reads the replication table through :mod:`bcfrepl.report.table` and draws its opening figure
with :mod:`bcfrepl.report.figure`; :mod:`bcfrepl.report` describes the layout.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

from .. import paths
from ..claims import quantity_verdict
from .figure import replication_figure
from .table import (
    _SKIP_TABLES,
    OTHER,
    SECTIONS,
    VERDICTS,
    _cell_number,
    _default_name,
    best_model,
    claim_set,
    held_out_sets,
    models_of,
    paper_sim_sentence,
    provenance,
    quantity_groups,
    section_of_claim,
    section_of_file,
    sig,
    verdict_counts,
    verify_sentence,
    why_by_model,
)

# --- HTML ---------------------------------------------------------------------------------

_CSS = """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;line-height:1.45;color:#222;
 max-width:1180px;margin:0 auto;padding:16px 20px;overflow-wrap:break-word}
h1{font-size:1.6em;margin:.4em 0}h2{border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
h3{font-size:1.05em;margin:1.2em 0 .4em}
nav ul{columns:2;padding-left:1.2em;margin:.3em 0}
ul.cols{columns:3}
table{border-collapse:collapse;font-size:13px;margin:.5em 0;max-width:100%}
td,th{border:1px solid #d5d5d5;padding:3px 6px;vertical-align:top;text-align:left;overflow-wrap:break-word}
th{background:#f4f4f4;overflow-wrap:anywhere}
td.num{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}
.wide{width:100%}
.scroll{max-width:100%;overflow-x:auto}
.scroll table{font-size:12px}.scroll td,.scroll th{padding:2px 4px}.scroll th{word-break:break-all}
table.many{font-size:11px}
.badge{display:inline-block;padding:0 6px;border-radius:9px;font-size:12px;white-space:nowrap;color:#fff}
.badge.reproduced{background:#2e7d32}.badge.partly{background:#b26a00}.badge.not{background:#c62828}
.badge.none{background:#888}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:14px}
figure{margin:0;border:1px solid #eee;padding:6px;min-width:0}
figure.wide-fig{grid-column:1/-1}
figure img{display:block;max-width:100%;height:auto;margin:auto}
figcaption{font-size:12px;color:#555;overflow-wrap:anywhere}
.why{font-size:13px;color:#333}
.lead{font-size:1.05em}
"""


def _e(x) -> str:
    return html.escape(str(x))


def _badge(v) -> str:
    v = "" if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
    cls = v if v in VERDICTS else "none"
    return f"<span class='badge {cls}'>{_e(v or 'n/a')}</span>"


def _table(head: list[str], rows: list[list[str]], cls: str = "", num_cols: set[int] = frozenset()) -> str:
    """A table from already-escaped cell HTML."""
    h = "".join(f"<th>{c}</th>" for c in head)
    body = "".join(
        "<tr>"
        + "".join(f"<td class='num'>{c}</td>" if i in num_cols else f"<td>{c}</td>" for i, c in enumerate(r))
        + "</tr>"
        for r in rows
    )
    return f"<table class='{cls}'><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _md_table_to_html(md: str) -> str:
    lines = [ln for ln in md.strip().splitlines() if ln.startswith("|")]
    if len(lines) < 2:
        return f"<pre>{_e(md)}</pre>"

    def cells(ln):
        return [c.strip() for c in ln.strip().strip("|").split("|")]

    def brk(t: str) -> str:  # identifiers (servo_winding_resistance_ohm) may wrap after an underscore
        return _e(t).replace("_", "_<wbr>")

    head = [brk(c) for c in cells(lines[0])]
    rows = [[brk(_cell_number(c)) for c in cells(ln)] for ln in lines[2:]]
    return "<div class='scroll'>" + _table(head, rows, cls="many" if len(head) > 14 else "") + "</div>"


def _opening_figure_html(table) -> str:
    png = replication_figure(table, _default_name())
    if png is None:
        return ""
    b64 = base64.b64encode(png).decode()
    return (
        "<section id='at-a-glance'><h2>At a glance</h2><figure class='wide-fig'>"
        f"<img alt='ours over the paper per claim' src='data:image/png;base64,{b64}'>"
        "<figcaption>One dot per claim and model: ours over the paper's value (log scale; the band is "
        "+-20 %, the verdict's tolerance), grouped by the default's independent quantities, the claims its "
        "fit used up apart; marker = set (validation, test, fitted).</figcaption></figure></section>"
    )


def _summary_html(table) -> str:
    ms = models_of(table)
    counts = verdict_counts(table)
    sets = held_out_sets(table)
    all_sets = claim_set(table)
    n_held = int(all_sets.isin(sets).sum())
    parts = ["<section id='summary'><h2>Summary</h2>"]
    if not ms or not sets:
        parts.append("<p>The replication table has no held-out claims.</p></section>")
        return "".join(parts)
    best = best_model(table)
    default = _default_name()
    lead_default = default in ms  # the chosen default leads (the rule puts the physical checks first)
    if lead_default:
        best, top = default, best
    b = counts[(counts["model"] == best) & (counts["set"].isin(sets))]
    rep, part, no = int(b["reproduced"].sum()), int(b["partly"].sum()), int(b["not"].sum())
    qrep, qpart, qno = int(b["q_reproduced"].sum()), int(b["q_partly"].sum()), int(b["q_not"].sum())
    n_held = int(b["n"].sum())  # the best model's own held-out claims (a fit may use one up)
    q_held = int(b["q_n"].sum())
    first_set = f" {sets[0]} quantities" if len(sets) > 1 else " quantities"
    own_sets = claim_set(table, best)  # the best model's own split (its fit may use up a held-out claim)
    split = ", ".join(f"{int(own_sets.eq(s).sum())} {s}" for s in sets) if len(sets) > 1 else ""
    parts.append(
        f"<p class='lead'>The paper's <b>{n_held}</b> held-out quantitative claims"
        f"{' (' + split + ')' if split else ''} form <b>{q_held}</b> independent quantities: claims whose "
        "observables are tied by a declared relation (a fin track is its swim's speed over f, a CoT cell power "
        "over speed, every power cell goes through the one fitted power model, a gait's speeds are one level "
        "where the model makes speed proportional to f; bcfrepl.claims) "
        + (
            f"count as one. The chosen default, <b>{_e(best)}</b> (the model-selection rule: every physical check "
            f"first, then the share of validation quantities), reproduces "
            if lead_default
            else f"count as one. The model that reproduces the largest share of{first_set}, <b>{_e(best)}</b>, "
            "reproduces "
        )
        + f"<b>{qrep}</b> quantities within 20 %, <b>{qpart}</b> partly and <b>{qno}</b> not (claims: <b>{rep}</b> "
        f"within 20 %, <b>{part}</b> partly, i.e. within 40 % or a factor of 2 with the same sign, <b>{no}</b> "
        f"not). A quantity is reproduced when all its claims are, not when none is even partly. A held-out claim "
        f"is one no fit looked at; the fitted claims are counted apart."
        + (f" The largest share of{first_set} is {_e(top)}'s." if lead_default and top != best else "")
        + " Counts per model, quantities and (claims):</p>"
    )
    sim = paper_sim_sentence()
    if sim:
        parts.append(f"<p class='paper-sim'>{_e(sim)}</p>")
    fitted = (counts["set"] == "fitted").any()

    def _n(s):  # the claims of a set, when every model has the same number of them
        ns = counts.loc[counts["set"] == s, "n"].unique()
        return f" ({int(ns[0])})" if len(ns) == 1 else ""

    head = ["model"] + [f"{_e(s)}{_n(s)}" for s in sets] + (["fitted (apart)"] if fitted else [])
    rows = []
    for m in ms:
        cells = [_e(m)]
        for s in [*sets, *(["fitted"] if fitted else [])]:
            r = counts[(counts["model"] == m) & (counts["set"] == s)].iloc[0]
            claims = (
                f"{_badge('reproduced')} {r.reproduced} &nbsp;{_badge('partly')} {r.partly} &nbsp;"
                f"{_badge('not')} {r['not']} <small>of {r.n}</small>"
            )
            if s == "fitted":
                cells.append(claims)
            else:
                cells.append(
                    f"{_badge('reproduced')} {r.q_reproduced} &nbsp;{_badge('partly')} {r.q_partly} &nbsp;"
                    f"{_badge('not')} {r.q_not} <small>of {r.q_n} quantities</small><br><small>claims:</small> "
                    + claims
                )
        rows.append(cells)
    parts.append(_table(head, rows, cls="counts"))
    others = sorted(set(all_sets) - set(sets) - {"fitted", ""})
    if others:
        parts.append(
            "<p>Not counted: "
            + ", ".join(f"{int(all_sets.eq(o).sum())} {_e(o)}" for o in others)
            + " (derived from the fit, or equal to the paper's value by construction).</p>"
        )
    held = table[own_sets.isin(sets)]
    parts.append(
        f"<h3>What {_e(best)} reproduces, what it does not, and why</h3>"
        "<p>The held-out claims grouped by quantity (all frequencies and gaits of a quantity in one row), in the "
        "paper's order; the cause is the one the replication table gives for this model (every model's, per "
        "section below).</p>"
    )
    parts.append(_families_html(held, best, table))
    parts.append("</section>")
    return "".join(parts)


def _families_html(held, model: str, table) -> str:
    """The held-out claims grouped by quantity, with ``model``'s verdicts and its own causes."""
    col = f"verdict ({model})"
    why_col = "why (where known)" if "why (where known)" in table.columns else None
    ms = models_of(table)
    fams: dict[str, dict] = {}
    for (_, r), grp in zip(held.iterrows(), quantity_groups(held, model)):
        f = fams.setdefault(grp, {"n": 0, **{k: 0 for k in VERDICTS}, "why": [], "v": []})
        f["v"].append(r[col])
        f["n"] += 1
        f[r[col] if r[col] in VERDICTS else "not"] += 1
        w = str(r[why_col]) if why_col and isinstance(r[why_col], str) else ""
        parts = why_by_model(w, ms)
        own = parts.get(model) or parts.get("", "")
        tag = own.split("]")[0] + "]" if own.startswith("[cause ") else own  # a cause once per quantity
        if own and tag not in f.setdefault("tags", set()):
            f["tags"].add(tag)
            f["why"].append(own)
    rows = []
    for name, f in fams.items():
        counts = " ".join(f"{_badge(k)} {f[k]}" for k in VERDICTS if f[k])
        rows.append([_e(name), _badge(quantity_verdict(f["v"])), str(f["n"]), counts, _e("; ".join(f["why"]))])
    return _table(
        [
            "quantity",
            f"quantity verdict ({_e(model)})",
            "claims",
            f"claim verdicts ({_e(model)})",
            f"why, for {_e(model)} (where known)",
        ],
        rows,
        cls="wide families",
        num_cols={2},
    )


def _section_causes_html(rows, ms: list[str], why_col: str) -> str:
    """The causes of a section's claims: per quantity, per model, every distinct phrase of the
    why column over the quantity's rows (gaits)."""
    causes: dict[str, dict[str, list[str]]] = {}
    for q, why in zip(rows["quantity"], rows[why_col].fillna("").astype(str)):
        for m, t in why_by_model(why, ms).items():
            if t and t not in causes.setdefault(q, {}).setdefault(m, []):
                causes[q][m].append(t)
    items = []
    for q, per in causes.items():
        sub = "".join(f"<li>{_e(m + ': ' if m else '')}{_e('; '.join(ts))}</li>" for m, ts in per.items())
        items.append(f"<li>{_e(q)}<ul>{sub}</ul></li>")
    return "<ul class='why'>" + "".join(items) + "</ul>" if items else ""


def _claims_table(rows, ms: list[str], full: bool = False) -> str:
    head = ["quantity", "gait", "paper"] + [_e(m) for m in ms]
    has_set = "set" in rows.columns
    if full:
        head += ["set" if has_set else "kind"]
    body = []
    for _, r in rows.iterrows():
        cells = [_e(r["quantity"]), _e(r["gait"]), _e(sig(r["paper"]))]
        cells += [f"{_e(sig(r[m]))} {_badge(r[f'verdict ({m})'])}" for m in ms]
        if full:
            cells.append(_e(r["set"] if has_set else r["kind"]))
        body.append(cells)
    return _table(head, body, cls="wide claims", num_cols=set(range(2, 3 + len(ms))))


def png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) in pixels from a PNG's header, or None if it is not a PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or len(data) < 24:
        return None
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _figure_html(f: Path) -> str:
    data = f.read_bytes()
    b64 = base64.b64encode(data).decode()
    size = png_size(data)
    wide = size is not None and size[0] > 1.6 * size[1]  # multi-panel strips get the whole row
    return (
        f"<figure{' class=wide-fig' if wide else ''}><img class='fig' alt='{_e(f.name)}' loading='eager' "
        f"src='data:image/png;base64,{b64}'>"
        f"<figcaption>{_e(f.name)}</figcaption></figure>"
    )


def _provenance_html(prov: dict, verify: dict | None, figures: Path | None = None) -> str:
    rows = [[_e(k), _e(v)] for k, v in prov.items() if k != "notebook durations (s)"]
    out = ["<section id='provenance'><h2>Provenance</h2>", _table(["what", "value"], rows, cls="prov")]
    d = prov.get("notebook durations (s)") or {}
    if d:
        rows = [[_e(k), _e(f"{float(v):.1f}")] for k, v in d.items()]
        rows.append(["<b>total</b>", f"<b>{sum(float(v) for v in d.values()):.1f}</b>"])
        out.append("<h3>Notebook durations</h3>" + _table(["notebook", "seconds"], rows, cls="durations", num_cols={1}))
    if figures is not None:
        out.append(timing_tables_html(figures))
    out.append("<h3 id='verify'>Reproducibility (make verify)</h3>")
    if verify:
        out.append(f"<p>{_e(verify_sentence(verify))}</p>")
        if verify.get("differing"):
            out.append(
                _table(
                    ["file", "what differs"],
                    [[_e(k), _e(v)] for k, v in verify["differing"].items()]
                    + [[_e(k), "written by one run only"] for k in verify.get("only_in_first", [])]
                    + [[_e(k), "written by one run only"] for k in verify.get("only_in_second", [])],
                    cls="verify",
                )
            )
    else:
        out.append("<p>Not run on this build (<code>make verify</code> writes build/verify.json).</p>")
    out.append("</section>")
    return "".join(out)


def timing_tables_html(figures: Path) -> str:
    """The wall-clock timing tables (figures/timings/*.csv), for the provenance section."""
    import pandas as pd

    out = []
    for f in sorted((figures / paths.TIMINGS.name).glob("*.csv")):
        df = pd.read_csv(f)
        rows = [[_e(sig(v) if isinstance(v, float) else v) for v in r] for r in df.itertuples(index=False)]
        out.append(f"<h4>{_e(f.name)}</h4>" + _table([_e(c) for c in df.columns], rows, cls="timings"))
    if not out:
        return ""
    return (
        "<h3 id='timings'>Wall-clock timings</h3><p>Measured on the machine that ran the notebooks "
        "(figures/timings/); they differ from run to run and are not results.</p>" + "".join(out)
    )


def build(out_dir: Path | None = None, figures_dir: Path | None = None, build_dir: Path | None = None) -> Path:
    """Write the report (from ``build_dir``'s executed notebooks and ``figures_dir``'s figures and
    tables, by default build/ and figures/); returns the index page's path."""
    import pandas as pd

    figures = Path(figures_dir or paths.FIGURES)
    built = Path(build_dir or paths.BUILD)
    out_dir = Path(out_dir or built / "report")
    out_dir.mkdir(parents=True, exist_ok=True)
    pages = []
    nbs = sorted(built.glob("*.ipynb"))
    if nbs:
        import nbformat
        from nbconvert import HTMLExporter

        exporter = HTMLExporter()
        exporter.exclude_input = True
        for nb_path in nbs:
            body, _ = exporter.from_notebook_node(nbformat.read(nb_path, as_version=4))
            (out_dir / f"{nb_path.stem}.html").write_text(body)
            pages.append(nb_path.stem)
    prov = provenance(built)
    vf = built / "verify.json"
    verify = json.loads(vf.read_text()) if vf.exists() else None
    csv = figures / "table_replication.csv"
    table = pd.read_csv(csv, keep_default_na=False, na_values=[""]) if csv.exists() else None

    pngs = sorted(figures.glob("*.png"))
    mds = sorted(f for f in figures.glob("*.md") if f.name not in _SKIP_TABLES)
    sections = [*SECTIONS, OTHER]
    by_sec = {s.id: {"claims": None, "figs": [], "tables": []} for s in sections}
    if table is not None:
        sec_ids = (
            table["section"].astype(str).tolist()
            if "section" in table.columns  # the registry's section of each claim (bcfrepl.claims)
            else [section_of_claim(q).id for q in table["quantity"].astype(str)]
        )
        for s in sections:
            rows = table[[i == s.id for i in sec_ids]]
            by_sec[s.id]["claims"] = rows if len(rows) else None
    for f in pngs:
        by_sec[section_of_file(f.name).id]["figs"].append(f)
    for f in mds:
        by_sec[section_of_file(f.name).id]["tables"].append(f)
    shown = [
        s for s in sections if by_sec[s.id]["claims"] is not None or by_sec[s.id]["figs"] or by_sec[s.id]["tables"]
    ]

    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>bcfrepl replication report</title><style>{_CSS}</style></head><body>",
        "<h1>Replication of Hameed et al. (2025): deep reinforcement learning enabling a BCFbot to learn "
        "various undulatory patterns</h1>",
        f"<p>Ocean Engineering 2025, doi 10.1016/j.oceaneng.2025.120322. Results of commit "
        f"{_e(prov['commit of the results (notebooks run)'])}, "
        f"profile {_e(prov['profile'])}, seed {_e(prov['seed'])}; provenance at the end.</p>",
    ]
    if table is not None:
        parts.append(_opening_figure_html(table))
    parts.append(
        _summary_html(table)
        if table is not None
        else "<section id='summary'><h2>Summary</h2><p>Notebook 07 has not run: no replication table.</p></section>"
    )
    rel = figures / "table_replication_relations.md"
    if rel.exists():
        parts.append(
            "<div id='relations'><h3>Which declared relations hold in each model</h3>"
            "<p>Where a gait's speed is proportional to f, its speeds over the frequencies count as one level "
            "and its growth as the frequency ratio (bcfrepl.claims.RELATIONS).</p>"
            + _md_table_to_html(rel.read_text())
            + "</div>"
        )
    parts.append(
        "<nav><ul>"
        + "".join(f"<li><a href='#{s.id}'>{_e(s.title)}</a></li>" for s in shown)
        + "<li><a href='#replication-table'>The full replication table</a></li>"
        + "<li><a href='#provenance'>Provenance</a></li></ul></nav>"
    )
    ms = models_of(table) if table is not None else []
    why_col = "why (where known)"
    for s in shown:
        d = by_sec[s.id]
        parts.append(f"<section class='paper-section' id='{s.id}'><h2>{_e(s.title)}</h2>")
        if d["claims"] is not None:
            parts.append(_claims_table(d["claims"], ms))
            if why_col in table.columns:
                parts.append(_section_causes_html(d["claims"], ms, why_col))
        if d["figs"]:
            parts.append("<div class='figs'>" + "".join(_figure_html(f) for f in d["figs"]) + "</div>")
        for f in d["tables"]:
            parts.append(f"<h3>{_e(f.name)}</h3>" + _md_table_to_html(f.read_text()))
        parts.append("</section>")
    parts.append("<section id='replication-table'><h2>The full replication table</h2>")
    if table is not None:
        parts.append(
            "<p>Every quantitative claim, the paper's value and ours per model (3 significant figures) with its "
            "verdict: <i>reproduced</i> within 20 %, <i>partly</i> within 40 % or a factor of 2 with the same "
            "sign, <i>not</i> otherwise. From figures/table_replication.csv (notebook 07).</p>"
        )
        parts.append(_claims_table(table, ms, full=True))
    else:
        parts.append("<p>(notebook 07 has not run)</p>")
    parts.append("</section>")
    if pages:
        parts.append(
            "<section id='notebooks'><h2>Notebooks</h2><p>Each executed notebook as a page (code hidden):</p>"
            "<ul class='cols'>"
            + "".join(f"<li><a href='{_e(p)}.html'>{_e(p)}</a></li>" for p in pages)
            + "</ul></section>"
        )
    parts.append(_provenance_html(prov, verify, figures))
    parts.append("</body></html>")
    index = out_dir / "index.html"
    index.write_text("\n".join(parts))
    return index

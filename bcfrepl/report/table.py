"""Reading the replication table for the report and the README: verdict counts, sections, numbers, provenance.

The table's columns are read generically (see :mod:`bcfrepl.report`); every function here returns data or
plain text (Markdown, one sentence), none of them HTML.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

from .. import paths
from ..claims import tally
from ..provenance import git_state, lock_sha256, machine

VERDICTS = ("reproduced", "partly", "not")
HELD_OUT_SETS = ("validation", "test")


# --- reading the replication table -------------------------------------------------------


def models_of(table) -> list[str]:
    """The models of a replication table, in column order (from its ``verdict (<model>)`` columns)."""
    return [c[len("verdict (") : -1] for c in table.columns if c.startswith("verdict (") and c.endswith(")")]


def claim_set(table, model: str | None = None):
    """Each row's set: for ``model``, its ``set (<model>)`` column where there is one (a claim one
    model's fit used up), else the ``set`` column where there is one, else ``held out`` /
    ``fitted`` / ``derived`` from ``kind``."""
    if model is not None and f"set ({model})" in table.columns:
        return table[f"set ({model})"].fillna("").astype(str)
    if "set" in table.columns:
        return table["set"].fillna("").astype(str)
    return table["kind"].fillna("").astype(str)


def held_out_sets(table) -> list[str]:
    """The held-out sets present, in order: validation, test (or the single ``held out``)."""
    s = set(claim_set(table))
    if "set" in table.columns:
        return [x for x in HELD_OUT_SETS if x in s]
    return ["held out"] if "held out" in s else []


def quantity_groups(table, model: str | None = None):
    """Each row's quantity: for ``model``, its ``quantity (<model>)`` column where there is one (the
    independent quantity under that model's fit and relations, :func:`bcfrepl.claims.quantities`),
    else the ``quantity group`` column, else the quantity without its frequency or min / max (:func:`family`)."""
    if model is not None and f"quantity ({model})" in table.columns:
        return table[f"quantity ({model})"].fillna("").astype(str)
    if "quantity group" in table.columns:
        return table["quantity group"].fillna("").astype(str)
    return table["quantity"].astype(str).map(family)


def verdict_counts(table):
    """Counts per model and set: a DataFrame with one row per (model, set) for the held-out sets,
    then ``fitted`` (counted apart), with columns model, set, n, reproduced, partly, not (claims)
    and q_n, q_reproduced, q_partly, q_not (quantities), each model's from
    :func:`bcfrepl.claims.tally` (the one count) over its own sets and quantities."""
    import pandas as pd

    rows = []
    for m in models_of(table):
        groups = quantity_groups(table, m)
        sets = claim_set(table, m)
        keys = list(range(len(table)))
        verdicts = dict(zip(keys, table[f"verdict ({m})"]))
        held = held_out_sets(table)
        t = tally(dict(zip(keys, sets)), {k: g or "-" for k, g in zip(keys, groups)}, verdicts)
        for s in [*held, "fitted"]:
            if s == "fitted":
                x = t["fitted"]
                if not x["n"]:
                    continue
                q = {"n": 0, **{k: 0 for k in VERDICTS}}
            elif s in t:
                x, q = t[s], t[s]["quantities"]
            else:  # a table without validation / test: its single held-out set
                single = tally(
                    {k: "validation" if v == s else "" for k, v in zip(keys, sets)}, dict(zip(keys, groups)), verdicts
                )
                x, q = single["validation"], single["validation"]["quantities"]
            rows.append(
                {
                    "model": m,
                    "set": s,
                    "n": x["n"],
                    **{k: x[k] for k in VERDICTS},
                    "q_n": q["n"],
                    **{f"q_{k}": q[k] for k in VERDICTS},
                }
            )
    return pd.DataFrame(rows, columns=["model", "set", "n", *VERDICTS, "q_n", *[f"q_{k}" for k in VERDICTS]])


def best_model(table) -> str | None:
    """The model with the largest fraction of quantities reproduced on the first held-out set
    (validation when the table has one), then of claims reproduced, then of claims partly
    reproduced, then by column order."""
    c = verdict_counts(table)
    sets = held_out_sets(table)
    if c.empty or not sets:
        return None
    first = c[c["set"] == sets[0]]
    order = {m: i for i, m in enumerate(models_of(table))}

    def frac(a, b):
        return a / b if b else 0.0

    return max(
        first.itertuples(),
        key=lambda r: (
            frac(r.q_reproduced, r.q_n),
            frac(r.reproduced, r.n),
            frac(r.partly, r.n),
            -order[r.model],
        ),
    ).model


def summary_markdown(table) -> str:
    """The verdict summary as markdown (README and docs): one row per model, a column per
    held-out set with the quantities reproduced / partly / not and the claims beside, and one
    for the fitted claims."""
    c = verdict_counts(table)
    sets = [*held_out_sets(table), *(["fitted"] if (c["set"] == "fitted").any() else [])]
    head = ["model", *[f"{s}: independent quantities (claims)" if s != "fitted" else "fitted: claims" for s in sets]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in models_of(table):
        cells = [m]
        for s in sets:
            r = c[(c["model"] == m) & (c["set"] == s)].iloc[0]
            claims = f"{r.reproduced} / {r.partly} / {r['not']} of {r.n}"
            cells.append(
                claims if s == "fitted" else f"{r.q_reproduced} / {r.q_partly} / {r.q_not} of {r.q_n} ({claims} claims)"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- numbers ------------------------------------------------------------------------------


def sig(v, digits: int = 3) -> str:
    """A number rounded to ``digits`` significant figures, without exponent for the magnitudes
    of this suite (1420, 0.937, -0.00034); text passes through."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "" if v is None else str(v)
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "0"
    if abs(x) >= 1e7 or abs(x) < 1e-5:
        return f"{x:.{digits - 1}e}"
    decimals = digits - 1 - math.floor(math.log10(abs(x)))
    r = round(x, decimals)
    if r != 0 and math.floor(math.log10(abs(r))) != math.floor(math.log10(abs(x))):
        decimals -= 1  # 9.996 -> 10.0
        r = round(x, decimals)
    return f"{r:.{max(decimals, 0)}f}"


def _cell_number(text: str) -> str:
    """Round a markdown table cell that is a plain decimal number to 3 significant figures when
    it has more; one written with fewer (0.003) keeps what it carries."""
    t = text.strip()
    m = re.fullmatch(r"[-+]?(\d+\.\d*|\.\d+|\d+)([eE][-+]?\d+)?", t)
    if not m or not ("." in t or "e" in t.lower()):
        return t
    digits = m.group(1).replace(".", "").lstrip("0")
    return sig(t) if len(digits) > 3 else t


# --- paper sections -----------------------------------------------------------------------


@dataclass(frozen=True)
class Section:
    """One section of the report: the paper's section, the claims (by quantity) and the figures
    and tables (by file name) that belong to it."""

    id: str
    title: str
    claims: str  #: regex on the replication table's ``quantity``
    files: str  #: regex on a figure or table's file name


SECTIONS = (
    Section("sec1", "Sec. 1: BCF locomotion and the DRL-only baseline", r"(?!)", r"^(fig01|sec1_)"),
    Section(
        "sec3",
        "Sec. 3: TRPO, the robot model, the CPG and training",
        r"(?!)",
        r"^(fig02|fig03|sec3_|table_model_parameters|table_trpo)",
    ),
    Section(
        "sec4",
        "Sec. 4: calibration and model selection",
        r"posture lag|shared lag",
        r"^(fig_calibration|fig_iso_force|fig_model_selection|fig_pareto|table_calibration|table_sensitivity"
        r"|table_model_selection)",
    ),
    Section(
        "sec5_1",
        "Sec. 5.1: simulation results (Fig. 5)",
        r"^sim |^track wavelength ratio",
        r"^(fig05|sec5_1|table_sec5_1)",
    ),
    Section(
        "sec5_2",
        "Sec. 5.2: testing results on the rig (Fig. 4, 6, 7)",
        r"rig|hw |combined force|mean thrust",
        r"^(fig04|fig06|fig07|sec5_2|table_sec5_2)",
    ),
    Section(
        "sec6_1",
        "Sec. 6.1: straight swimming (Fig. 8a, Table 1 CoT)",
        r"^speed|^CoT \(",
        r"^(fig08a|sec6_1|table1_cot(?!u))",
    ),
    Section(
        "sec6_2",
        "Sec. 6.2: turning (Fig. 8b, c, Table 1 CoTu)",
        r"turning|^CoTu",
        r"^(fig08b|fig08c|sec6_2|table1_cotu)",
    ),
    Section("sec6_3", "Sec. 6.3: backward and free swimming (Fig. 9, 10)", r"backward", r"^(fig09|fig10|sec6_3)"),
    Section(
        "sec6_4",
        "What limits the speed (fluid models, head, servos)",
        r"(?!)",
        r"^(fig_speed_limits|table_speed_limits|table_held_out_per_fluid|sec6_4)",
    ),
)
OTHER = Section("other", "Other claims, figures and tables", r".", r".")
_SKIP_TABLES = {"table_replication.md", "table_replication_summary.md", "table_replication_relations.md"}


def section_of_claim(quantity: str) -> Section:
    for s in SECTIONS:
        if re.search(s.claims, quantity):
            return s
    return OTHER


def section_of_file(name: str) -> Section:
    for s in SECTIONS:
        if re.search(s.files, name):
            return s
    return OTHER


# --- provenance ---------------------------------------------------------------------------


def provenance(build_dir: Path | None = None) -> dict:
    """Commit, environment.lock hash, Python, machine, profile, seed and the notebooks'
    durations (build/durations.json, written by ``python -m bcfrepl.notebooks run``)."""
    built = Path(build_dir or paths.BUILD)
    runs = {}
    f = built / "durations.json"
    if f.exists():
        runs = json.loads(f.read_text())
    here = machine()
    return {
        "commit of the results (notebooks run)": runs.get("commit", "not recorded"),
        "notebooks finished": runs.get("finished", "not recorded"),
        "commit of the report": git_state().label(),
        "environment.lock sha256": lock_sha256(),
        **{k: here[k] for k in ("python", "machine", "cores")},
        "built": time.strftime("%Y-%m-%d %H:%M:%S"),
        "profile": runs.get("profile", "?"),
        "seed": runs.get("seed", "?"),
        "notebook durations (s)": runs.get("durations", {}),
    }


def _default_name() -> str | None:
    """The chosen default parameter set's name (bcfrepl.params), or None where it cannot be read."""
    try:
        from ..params import default_name

        return default_name()
    except Exception:  # the report still builds from its tables alone
        return None


def paper_sim_sentence() -> str:
    """One sentence on whether the paper's simulation section (Sec. 5.1: forces and fin tracks together)
    can hold in each fluid model family within its bounds (bcfrepl.selection's third fit set, from the
    stored study), or "" before that stage ran."""
    try:
        from ..params import SELECTION_FILE

        sim = json.loads(SELECTION_FILE.read_text()).get("paper_sim") or {}
    except (OSError, ValueError, ImportError):
        return ""
    fams = sim.get("families") or {}
    if not fams:
        return ""

    def _v(r):  # the verdict over the seeds where the stage has seeds, else the one search's
        return (r.get("over_seeds") or r["verdict"])["verdict"]

    parts = [
        f"{r['label']} {_v(r)} (the best set's worst claim {r['verdict']['best_max_claim_error']:.0%} off)"
        for r in fams.values()
    ]
    held = [r["label"] for r in fams.values() if _v(r) == "holds"]
    return (
        "Can the paper's simulation section (Sec. 5.1: the three forces and the three fin tracks together) hold "
        "in a fluid model family within its bounds? "
        + ("Yes in " + ", ".join(held) if held else "In none of them within 20 %")
        + ": "
        + "; ".join(parts)
        + " (the model-selection study's third fit set, section 4)."
    )


def family(quantity: str) -> str:
    """A claim's quantity without its frequency or min / max: ``CoT (J/m) at 1.0 Hz`` -> ``CoT (J/m)``."""
    q = re.sub(r"\s+at \d+(\.\d+)? Hz", "", quantity)
    return re.sub(r",\s*(min|max)$", "", q).strip()


def why_by_model(why: str, models: list[str]) -> dict[str, str]:
    """A replication-table "why" cell split per model: ``"a: x; y; b: z"`` -> ``{"a": "x; y", "b": "z"}``
    (a model's own phrase may hold "; "); text with no model prefix is kept under ``""``."""
    if not why:
        return {}
    names = sorted(models, key=len, reverse=True)  # "calibrated-ebt-speed" before "calibrated-ebt"
    pat = re.compile(r"(?:^|;\s+)(" + "|".join(re.escape(m) for m in names) + r"): ") if names else None
    marks = list(pat.finditer(why)) if pat else []
    if not marks:
        return {"": why}
    out = {"": why[: marks[0].start()].strip("; ")} if marks[0].start() > 0 else {}
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(why)
        out[m.group(1)] = why[m.end() : end].strip()
    return out


def verify_sentence(v: dict) -> str:
    """One sentence for the result of ``make verify`` (build/verify.json)."""
    n = v.get("n_files", 0)
    when = f"on {v.get('date', '?')}, commit {v.get('commit', '?')}, profile {v.get('profile', '?')}"
    nums = (
        f"{v.get('n_numbers_differing', '?')} of the {v.get('n_numbers', '?')} numbers of the replication table differ"
    )
    pngs = f" {v['png_identical']} of the {v['n_png']} figures (PNG) are byte-identical too." if "n_png" in v else ""
    t = v.get("timings") or {}
    timings = (
        f" The {len(t)} wall-clock timing tables (figures/timings/) are kept apart: they differ by nature "
        f"({sum(d != 'identical' for d in t.values())} of {len(t)} did)."
        if t
        else ""
    )
    if v.get("identical"):
        return (
            f"Two runs from an empty cache {when} gave byte-identical outputs: all {n} result tables under figures/ "
            f"(CSV and markdown) and all {v.get('n_numbers', 0)} numbers of the replication table.{pngs}{timings}"
        )
    d = len(v.get("differing", {})) + len(v.get("only_in_first", [])) + len(v.get("only_in_second", []))
    return (
        f"Two runs from an empty cache {when}: {d} of the {n} result tables under figures/ differ (listed); "
        f"{nums}.{pngs}{timings}"
    )

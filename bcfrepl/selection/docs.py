"""The model-selection study's report: its tables and the generated blocks of docs/model_selection.md.

Everything here reads a stored study (``data/params/model_selection.json``) and types no number:
:func:`candidate_table` and :func:`paper_sim_table` (also printed by the command line and used by
notebook 04_2), :func:`markdown_blocks` (the page's blocks, also shown in README.md by
``scripts/update_readme.py``) and :func:`write_docs`, which fills the page through
:func:`bcfrepl.blocks.fill_file`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import blocks, paper, paths
from .design import PAPER_SIM_TARGETS, PROTOCOL_CHANGES
from .study import load_selection


def _worst_claim(v: dict) -> str:
    """The claim of Sec. 5.1 farthest from the paper in a :func:`paper_sim_verdict`'s best set."""
    errs = {}
    for g in paper.GAITS:
        t_f, t_v = PAPER_SIM_TARGETS["forces_N"][g], PAPER_SIM_TARGETS["speeds_cm_s"][g]
        errs[f"{g} force {v['its_forces_N'][g]:.2f} N (paper {t_f:g})"] = abs(v["its_forces_N"][g] - t_f) / t_f
        errs[f"{g} speed {v['its_speeds_cm_s'][g]:.1f} cm/s (paper {t_v:g})"] = abs(v["its_speeds_cm_s"][g] - t_v) / t_v
    return max(errs, key=errs.get)


def _over_seeds_cell(seeds: dict | None) -> str:
    """A :func:`bcfrepl.selection.search.stable_verdict` in one cell: the verdict, each seed's best
    largest claim error and their relative spread; "-" for a study stored before it had seeds."""
    if not seeds:
        return "- (one seed)"
    b = seeds["best_max_claim_error"]
    per = " / ".join(f"{x:.0%}" for x in b["per_seed"].values())
    return f"{seeds['verdict']} (seeds' best {per}, spread {b['rel_spread']:.0%})"


def paper_sim_table(sel: dict) -> pd.DataFrame:
    """One row per family of the paper-simulation fit set: the verdict, its best set, its candidate's
    scores on the robot's claims and its checks."""
    rows = []
    for r in (sel.get("paper_sim") or {}).get("families", {}).values():
        v = r["verdict"]
        seeds = r.get("over_seeds")
        rows.append(
            {
                "family": r["label"],
                "Sec. 5.1 within the bounds, over the seeds": _over_seeds_cell(seeds),
                "best of all evaluated": v["verdict"],
                "best set: largest error of the six claims": f"{v['best_max_claim_error']:.0%}",
                "its speeds at 1 Hz (cm/s)": " / ".join(f"{x:.1f}" for x in v["its_speeds_cm_s"].values()),
                "its forces (N)": " / ".join(f"{x:.2f}" for x in v["its_forces_N"].values()),
                "its worst claim": _worst_claim(v),
                "fit optimum (force, speed residual)": f"{r['fit']['force_residual']:.0%}, "
                f"{r['fit']['speed_residual']:.0%}",
                "on a bound": ", ".join(r["at_bound"]) or "-",
                "robot's claims, validation": _score_cell(r["validation"]),
                "robot's claims, test": _score_cell(r["test"]),
                "checks failed": ", ".join(k for k, ok in r["checks"].items() if not ok) or "-",
                "preset": f"`{r['name']}`",
            }
        )
    return pd.DataFrame(rows)


def _score_cell(v: dict) -> str:
    """``quantities reproduced / partly / not of n (claims ... of n)`` of one held-out set's score."""
    q = v.get("quantities")
    if "partly" not in v:  # a study stored before the claims' partly / not counts
        return f"{v['reproduced']} of {v['n']} claims reproduced"
    claims = f"{v['reproduced']} / {v['partly']} / {v['not']} of {v['n']} claims"
    return f"{q['reproduced']} / {q['partly']} / {q['not']} of {q['n']} ({claims})" if q else claims


def candidate_table(sel: dict) -> pd.DataFrame:
    """One row per family and fit set: fitted residuals, parameters on a bound, held-out scores, checks."""
    rows = []
    for c in sel["candidates"]:
        rows.append(
            {
                "model": c["name"],
                "family": sel["families"][c["family"]]["label"],
                "fit set": c["fit_set"],
                "force residual (rms)": c["fit"]["force_residual"],
                "speed residual": c["fit"]["speed_residual"],
                "on a bound": ", ".join(c["at_bound"]) or "-",
                "validation: independent quantities reproduced / partly / not (claims)": _score_cell(c["validation"]),
                "validation median error": c["validation"]["median_rel_error"],
                "test: independent quantities reproduced / partly / not (claims)": _score_cell(c["test"]),
                "test median error": c["test"]["median_rel_error"],
                **{f"check: {k}": ("pass" if v else "FAIL") for k, v in c["checks"].items()},
                "default": "yes" if c["name"] == sel["default"]["name"] else "",
            }
        )
    return pd.DataFrame(rows)


DOCS_PATH = paths.ROOT / "docs" / "model_selection.md"


def markdown_blocks(sel: dict) -> dict:
    """The generated blocks of docs/model_selection.md, from a stored study (nothing typed)."""
    fams = sel["families"]
    fronts = []
    for s in fams.values():
        fr = pd.DataFrame(s["front"])
        both = fr.loc[np.sqrt((3 * fr["force_residual"] ** 2 + fr["speed_residual"] ** 2) / 4).idxmin()]
        fronts.append(
            {
                "family": s["label"],
                "sets evaluated": s["n_evaluated"],
                "front points": len(fr),
                "least force residual": f"{fr['force_residual'].min():.1%}",
                "its speed residual": f"{fr.loc[fr['force_residual'].idxmin(), 'speed_residual']:.0%}",
                "least speed residual": f"{fr['speed_residual'].min():.1%}",
                "best joint point (force, speed)": f"{both['force_residual']:.1%}, {both['speed_residual']:.0%}",
                "per seed, forces / forces+speed optimum": "; ".join(
                    f"seed {sd}: {v['forces']:.1%} / {v['forces+speed']:.1%}" for sd, v in s["best_per_seed"].items()
                ),
            }
        )
    cand = candidate_table(sel).copy()
    for c in ("force residual (rms)", "speed residual", "validation median error", "test median error"):
        cand[c] = cand[c].map(lambda v: f"{v:.0%}" if np.isfinite(v) else "n/a")
    free = pd.DataFrame(
        [
            {
                "family": fams[f]["label"],
                "parameter": fp["key"],
                "bounds": f"{fp['lower']:g} - {fp['upper']:g}",
                "reason": fp["reason"],
            }
            for f, fps in sel["free_parameters"].items()
            for fp in fps
        ]
    )
    fitted = pd.DataFrame(
        [
            {
                "model": c["name"],
                **{k: f"{v:.3g}" for k, v in c["fitted"].items()},
                "servo idle current (A)": f"{c['power']['fitted']:.3f}"
                + (" (bound)" if c["power"]["at_bound"] else ""),
            }
            for c in sel["candidates"]
        ]
    ).fillna("-")
    d = sel["default"]
    dc = next(c for c in sel["candidates"] if c["name"] == d["name"])
    val, test = dc["validation"], dc["test"]
    unreached = [
        (r["gait"], r["value"])
        for r in dc["rows"]
        if r.get("id", r["quantity"]).startswith(("trained-lag", "shared lag")) and "unreachable" in r["note"]
    ]

    def _q(v):
        q = v.get("quantities")
        return f"{q['reproduced']} of {q['n']} quantities ({v['reproduced']} of {v['n']} claims)" if q else ""

    default = (
        f"**Default: `{d['name']}`.** Rule: {d['reason']}. "
        + (
            "It passes every physical check. "
            if d["all_checks_passed"]
            else "**No candidate passes every physical check**: the fronts and the table above are the evidence. "
        )
        + f"Held out, it reproduces within 20 % {_q(val)} of the validation set and {_q(test)} of the test set"
        + (
            "; "
            + "; ".join(
                f"the {g} force target is out of its reach (its trained gait is the lag of the closest force, "
                f"{psi:.2f} rad)"
                for g, psi in unreached
            )
            if unreached
            else ""
        )
        + "."
    )
    t = sel["timings_s"]
    timing = (
        f"Study time on this machine: {t['total_s'] / 60:.1f} min ("
        + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.0f} s" for k, v in t.items() if k != "total_s")
        + ")"
        + (
            "; the search and polish times are the stored search run's, the assessment that of the latest "
            "`--assess-only` run on it."
            if sel.get("assessed_on_a_stored_search")
            else "."
        )
    )
    summary = pd.DataFrame(
        [
            {
                "model (`--params`)": f"`{c['name']}`" + (" (default)" if c["name"] == d["name"] else ""),
                "fit set": c["fit_set"],
                "validation: independent quantities reproduced / partly / not (claims)": _score_cell(c["validation"]),
                "test: independent quantities reproduced / partly / not (claims)": _score_cell(c["test"]),
                "physical checks": ", ".join(k for k, v in c["checks"].items() if v) or "none",
                "fails": ", ".join(k for k, v in c["checks"].items() if not v) or "-",
            }
            for c in sel["candidates"]
        ]
    )
    changes = pd.DataFrame(
        [
            {
                "version": i + 1,
                "commit": ch["commit"],
                "date": ch["date"],
                "change": ch["change"],
                "made after": ch["followed"],
            }
            for i, ch in enumerate(PROTOCOL_CHANGES)
        ]
    )
    stored = sel.get("protocol_sha256")
    changes_md = (
        changes.to_markdown(index=False)
        + "\n\n"
        + (
            f"The stored study ran protocol `{stored[:12]}` (sha256 of `bcfrepl.selection.design.protocol()`)."
            if stored
            else "The stored study predates the protocol's hash."
        )
    )
    sim = paper_sim_table(sel)
    sim_md = (
        sim.to_markdown(index=False)
        + "\n\n"
        + "; ".join(
            f"{r['label']}: {(r.get('over_seeds') or r['verdict'])['verdict']}"
            for r in sel["paper_sim"]["families"].values()
        )
        + ". A seed's verdict reads its search: *holds* when some set meets all six numbers of Sec. 5.1 within "
        "20 %, *partly* within 40 %; over the seeds, *not within the bounds* only when every seed says *not* and "
        "their best values agree within 10 % (else *undecided*); *best of all evaluated* adds the polish from the "
        "best seed's optimum."
        if len(sim)
        else "Not run yet (`python -m bcfrepl.selection --paper-sim`)."
    )
    return {
        "model-selection-paper-sim": sim_md,
        "model-selection-protocol-changes": changes_md,
        "model-selection-verdict": default,
        "model-selection-summary": summary.to_markdown(index=False) + "\n\n" + default,
        "model-selection-free": free.to_markdown(index=False),
        "model-selection-fronts": pd.DataFrame(fronts).to_markdown(index=False),
        "model-selection-candidates": cand.to_markdown(index=False),
        "model-selection-fitted": fitted.to_markdown(index=False),
        "model-selection-default": default + "\n\n" + timing,
    }


def write_docs(sel: dict | None = None, path: Path = DOCS_PATH) -> Path:
    """Fill docs/model_selection.md's generated blocks from the stored study (the blocks the page
    has a place for; the page is written only when it changes)."""
    sel = load_selection() if sel is None else sel
    blocks.fill_file(path, markdown_blocks(sel), missing="skip")
    return path

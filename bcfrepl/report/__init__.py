"""The replication report: one HTML page a person opens in a browser (build/report/index.html).

Laid out as a ReScience C replication reads: the summary first (how many of the paper's
held-out claims each model reproduces, partly reproduces or does not, per validation and
test set, the fitted claims counted apart; what was reproduced, what was not and why), then
one section per paper section with its figures and a compact table (paper, ours, verdict),
the full replication table, the other tables, and the provenance (commit, environment.lock
hash, seeds, machine, per-notebook durations, the ``make verify`` result).

Built from what the notebooks wrote: ``figures/table_replication.csv`` (notebook 07,
:func:`bcfrepl.replication.replication_table`), the other figures and tables in figures/,
the executed notebooks in build/ (each converted with nbconvert, code hidden, linked), and
build/durations.json, build/verify.json. ``python -m bcfrepl.report`` (``make report``; run
at the end of ``make figures``).

The replication table's columns, read generically: ``quantity``, ``gait``, ``paper``, one
value column per model and its ``verdict (<model>)``, ``kind``, optionally ``set`` (fitted,
derived, by construction, validation, test) and ``why (where known)``. Without a ``set``
column the held-out claims are those of ``kind == "held out"``.

The package: :mod:`~bcfrepl.report.table` reads the replication table (counts, sections, numbers,
provenance; also for the README), :mod:`~bcfrepl.report.figure` draws the opening figure and
:mod:`~bcfrepl.report.page` writes the HTML page (:func:`build`); their public names are
importable from here.
"""

from ..claims import quantity_verdict, tally
from .figure import SET_MARKERS, replication_figure
from .page import build, png_size, timing_tables_html
from .table import (
    HELD_OUT_SETS,
    OTHER,
    SECTIONS,
    VERDICTS,
    Section,
    best_model,
    claim_set,
    family,
    held_out_sets,
    models_of,
    paper_sim_sentence,
    provenance,
    quantity_groups,
    section_of_claim,
    section_of_file,
    sig,
    summary_markdown,
    verdict_counts,
    verify_sentence,
    why_by_model,
)

__all__ = [
    "HELD_OUT_SETS",
    "OTHER",
    "SECTIONS",
    "SET_MARKERS",
    "VERDICTS",
    "Section",
    "best_model",
    "build",
    "claim_set",
    "family",
    "held_out_sets",
    "models_of",
    "paper_sim_sentence",
    "png_size",
    "provenance",
    "quantity_groups",
    "quantity_verdict",
    "replication_figure",
    "section_of_claim",
    "section_of_file",
    "sig",
    "summary_markdown",
    "tally",
    "timing_tables_html",
    "verdict_counts",
    "verify_sentence",
    "why_by_model",
]

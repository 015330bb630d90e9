# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 07 Conclusions: the replication table
#
# One row per quantitative claim of the paper (FACTS.md's list): the paper's value, ours for
# each fluid model, a verdict (reproduced within 20 %, partly: within 40 % or a factor of 2
# with the right sign, not), and the measured cause where one is known. Every number is
# computed by `bcfrepl.replication` (cached); nothing in this table is typed by hand. Each row
# is one entry of the claim registry (`bcfrepl.claims.CLAIMS`, its `id`): the observables it
# reads, where the paper measured it, the paper's second number for the same thing where it
# measured it twice (`also compared with`), and per model its own set and independent quantity.
# Models: the selected one per family (the default among them) and `uncalibrated`.

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import pandas as pd

from bcfrepl import paths
from bcfrepl.params import load_params
from bcfrepl.replication import cached_study, model_names, relations_table, replication_table

paths.ensure(paths.FIGURES)
pd.set_option("display.max_colwidth", 90)
pd.set_option("display.max_rows", 200)
MODELS = {n: load_params(n) for n in model_names(include_uncalibrated=True)}
studies = {name: cached_study(p, profile) for name, p in MODELS.items()}
table = replication_table(studies)
table.to_csv(paths.FIGURES / "table_replication.csv", index=False)
(paths.FIGURES / "table_replication.md").write_text(table.round(3).to_markdown(index=False))
table.round(3)

# %% [markdown]
# ## Which relations hold in each model
#
# The declared relations between observables (`bcfrepl.claims.RELATIONS`): the always-true ones,
# and the one a model may make exact (a gait's speed proportional to f), measured per model. Where
# it holds, a gait's speeds over the frequencies are one level, and the speed's growth is the
# frequency ratio, the same for every model where it holds.

# %%
relations = relations_table(studies)
(paths.FIGURES / "table_replication_relations.md").write_text(relations.to_markdown(index=False))
relations

# %% [markdown]
# ## Counts per model and set: independent quantities, and the claims beside them
#
# A quantity is the held-out claims whose observables are tied by those relations (per model:
# `quantity (<model>)`; a fit uses up the claims it targets and every claim whose observables it
# determines, `bcfrepl.claims.used_up`): reproduced when all its claims are, not when none is even
# partly (`bcfrepl.claims.quantity_verdict`; the count: `bcfrepl.claims.tally`).

# %%
from bcfrepl.report import verdict_counts

summary = verdict_counts(table)
(paths.FIGURES / "table_replication_summary.md").write_text(summary.to_markdown(index=False))
summary

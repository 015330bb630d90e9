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
# computed by `bcfrepl.replication` (cached); nothing in this table is typed by hand.

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import pandas as pd

from bcfrepl import paths
from bcfrepl.replication import cached_study, models, replication_table

paths.ensure(paths.FIGURES)
pd.set_option("display.max_colwidth", 90)
pd.set_option("display.max_rows", 200)
MODELS = models(include_uncalibrated=True)
studies = {name: cached_study(p, profile) for name, p in MODELS.items()}
table = replication_table(studies)
table.to_csv(paths.FIGURES / "table_replication.csv", index=False)
(paths.FIGURES / "table_replication.md").write_text(table.round(3).to_markdown(index=False))
table.round(3)

# %%
verdicts = table[[c for c in table if c.startswith("verdict")]]
summary = verdicts.apply(lambda c: c.value_counts()).fillna(0).astype(int)
(paths.FIGURES / "table_replication_summary.md").write_text(summary.to_markdown())
summary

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
# # 06.1 Straight-line swimming (Sec. 6.1, Fig. 8 left, Table 1 CoT)
#
# Each trained gait's set point held while the CPG frequency changes (0.7 - 1.6 Hz), as in
# the paper; speed from free swimming, CoT = P_in / v (eq. 11) with our declared
# electrical power model. Table 1 is read x100 (FACTS.md); the text's x1 reading is listed.

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from bcfrepl import paper, paths
from bcfrepl.params import load_params
from bcfrepl.replication import FREQS_HZ, GAIT_COLORS, GAITS, PAPER, model_names, results_context

paths.ensure(paths.FIGURES)
cfg, MODELS, studies = results_context([load_params(n) for n in model_names()], profile)
COLORS = GAIT_COLORS

# %%
fig, axes = plt.subplots(1, len(MODELS), figsize=(6.5 * len(MODELS), 4.5), squeeze=False)
paper_pts = {  # the paper's range ends at the lowest and highest frequency (Sec. 6.1; bcfrepl.paper)
    g: list(zip((min(paper.FREQS_HZ), max(paper.FREQS_HZ)), paper.SPEED_RANGE_CM_S[g])) for g in GAITS
}
for ax, (name, st) in zip(axes[0], studies.items()):
    for g in GAITS:
        v = [r["speed_cm_s"] for r in st["by_gait"][g]["straight"]]
        ax.plot(FREQS_HZ, v, "o-", color=COLORS[g], label=f"ours {g} (psi {st['psi_rad'][g]:.2f})")
        (f0, v0), (f1, v1) = paper_pts[g]
        ax.plot([f0, f1], [v0, v1], "s--", color=COLORS[g], mfc="none", alpha=0.7, label=f"paper {g} (range ends)")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="tail-beat frequency (Hz)", ylabel="speed (cm/s)", title=f"Fig. 8 left: {name} model")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig08a_speed_vs_frequency.png", dpi=110)

# %%
rows = []
for name, st in studies.items():
    for g in GAITS:
        row = {"model": name, "gait": g}
        for f, r, pv in zip(FREQS_HZ, st["by_gait"][g]["straight"], PAPER["cot_x100_J_per_m"][g]):
            row[f"{f} Hz ours"] = r["cot_J_per_m"]
            row[f"{f} Hz paper (x100)"] = pv * 100
        row["P_in at 1 Hz (W)"] = st["by_gait"][g]["straight"][1]["power_W"]
        rows.append(row)
cot = pd.DataFrame(rows)
(paths.FIGURES / "table1_cot.md").write_text(
    "CoT (J/m): ours beside Table 1 read x100 (the text's x1 reading is the paper column / 100)\n\n"
    + cot.round(1).to_markdown(index=False)
)
cot.round(1)

# %% [markdown]
# The paper's ordering (sub-carangiform cheapest, anguilliform dearest; CoT falling with
# frequency) can be compared row by row; the absolute level is set by the declared power
# model (the electronics, the servos' copper losses and their idle current, fitted to one
# Table 1 cell), not by hydrodynamics: the lines below give each model's input power over the
# cells (the replication report's cause for the CoT cells names the constant part).

# %%
for name, st in studies.items():
    pw = [r["power_W"] for g in GAITS for r in st["by_gait"][g]["straight"]]
    print(f"{name}: input power {min(pw):.1f} - {max(pw):.1f} W over the straight-swimming cells")
for name, st in studies.items():
    order = sorted(GAITS, key=lambda g: st["by_gait"][g]["straight"][1]["cot_J_per_m"])
    print(f"{name}: CoT at 1 Hz from cheapest: {order} (paper: sub-carangiform, carangiform, anguilliform)")

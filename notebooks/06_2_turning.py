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
# # 06.2 Turning (Sec. 6.2, Fig. 8 right, Table 1 CoTu)
#
# The trained gaits with the constant deviations D = [0, 0.3, 0.3, 0.3] rad (eq. 9d) at
# 0.7 - 1.6 Hz; turning rate from the head's yaw over the analysed cycles; CoTu = P_in /
# omega (eq. 12).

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

from bcfrepl import paths
from bcfrepl.params import load_params
from bcfrepl.replication import FREQS_HZ, GAIT_COLORS, GAITS, PAPER, model_names, results_context

paths.ensure(paths.FIGURES)
cfg, MODELS, studies = results_context([load_params(n) for n in model_names()], profile)
COLORS = GAIT_COLORS

# %%
fig, axes = plt.subplots(1, len(MODELS), figsize=(6.5 * len(MODELS), 4.5), squeeze=False)
for ax, (name, st) in zip(axes[0], studies.items()):
    for g in GAITS:
        w = [abs(r["yaw_rate_deg_s"]) for r in st["by_gait"][g]["turning"]]
        ax.plot(FREQS_HZ, w, "o-", color=COLORS[g], label=f"ours {g}")
        ax.axhline(PAPER["turn_max_deg_s"][g], color=COLORS[g], ls="--", lw=0.9, label=f"paper max {g}")
    g_peak = "sub-carangiform"  # the one gait whose peak frequency the paper gives (Sec. 6.2)
    ax.plot(
        [PAPER["turn_sub_peak_freq_hz"]],
        [PAPER["turn_max_deg_s"][g_peak]],
        "k*",
        ms=10,
        label=f"paper: {PAPER['turn_max_deg_s'][g_peak]:g} deg/s at {PAPER['turn_sub_peak_freq_hz']:g} Hz ({g_peak})",
    )
    ax.axhspan(*PAPER["turn_car_range_deg_s"], color=COLORS["carangiform"], alpha=0.1, label="paper: carangiform range")
    ax.set(xlabel="tail-beat frequency (Hz)", ylabel="turning rate (deg/s)", title=f"Fig. 8 right: {name} model")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig08b_turning_rate_vs_frequency.png", dpi=110)

# %%
rows = []
for name, st in studies.items():
    for g in GAITS:
        row = {"model": name, "gait": g}
        for f, r, pv in zip(FREQS_HZ, st["by_gait"][g]["turning"], PAPER["cotu_x100_J_per_rad"][g]):
            row[f"{f} Hz ours"] = r["cotu_J_per_rad"]
            row[f"{f} Hz paper (x100)"] = pv * 100
        rows.append(row)
cotu = pd.DataFrame(rows)
(paths.FIGURES / "table1_cotu.md").write_text(
    "CoTu (J/rad): ours beside Table 1 read x100\n\n" + cotu.round(1).to_markdown(index=False)
)
cotu.round(1)

# %%
for name, st in studies.items():
    best = {
        g: max(FREQS_HZ, key=lambda f: abs(st["by_gait"][g]["turning"][FREQS_HZ.index(f)]["yaw_rate_deg_s"]))
        for g in GAITS
    }
    print(f"{name}: frequency of the fastest turn per gait {best} (paper: sub-carangiform peaks at 1.3 Hz)")

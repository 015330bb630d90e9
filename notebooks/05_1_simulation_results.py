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
# # 05.1 Simulation results (Sec. 5.1, Fig. 5)
#
# The three gaits the training targets define (the shared lag whose mount force F_a equals
# the paper's training targets at 1 Hz, U = 0.3 rad), their postures on the mount (Fig. 5a, the default
# model), the fin tracks they trace swimming freely (Fig. 5b), and the wavelengths and ratios
# beside the paper's, for each fluid model family's selected set (notebook 04.2).

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bcfrepl import paths
from bcfrepl.analysis import kinematics as kin
from bcfrepl.gaits import Gait, traces
from bcfrepl.mapping import PAPER_TARGETS_N
from bcfrepl.params import load_params
from bcfrepl.render import snapshots
from bcfrepl.replication import GAITS, PAPER, default_model, model_names, results_context

paths.ensure(paths.FIGURES)
cfg, MODELS, studies = results_context([load_params(n) for n in model_names()], profile)
DEFAULT = default_model()  # the model bcfrepl.selection chose
for name, s in studies.items():
    print(name, {g: round(v, 3) for g, v in s["psi_rad"].items()}, "rad")

# %% [markdown]
# ## Fig. 5a: postures on the mount (the default model)

# %%
s = studies[DEFAULT]
fig, axes = plt.subplots(1, 3, figsize=(15, 3.4))
for ax, g in zip(axes, GAITS):
    img = snapshots(MODELS[DEFAULT], "thrust", psi_rad=s["psi_rad"][g], times_s=(3.25,), width=640, height=300)[0]
    ax.imshow(img[40:260])
    ax.set_title(f"{g}: F_d = {PAPER_TARGETS_N[g]} N, psi = {s['psi_rad'][g]:.2f} rad")
    ax.axis("off")
fig.suptitle(f"Fig. 5a: postures on the mount, parameter set {DEFAULT!r}")
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig05a_postures.png", dpi=110)

# %% [markdown]
# ## Fig. 5b: fin tracks while swimming freely at 1 Hz
# The fin tip's path in the world over the analysed cycles, shifted to start at the origin;
# the paper's wavelengths are marked by the grey ticks (one per paper wavelength along x).

# %%
fig, axes = plt.subplots(len(MODELS), 3, figsize=(15, 3.2 * len(MODELS)), squeeze=False)
for row, (name, p) in enumerate(MODELS.items()):
    st = studies[name]
    trs = traces([Gait.make(st["psi_rad"][g]) for g in GAITS], p, "swim", config=cfg)
    for ax, g, tr in zip(axes[row], GAITS, trs):
        m = tr["midline"].window(tr["time_s"][-1] - cfg.swim_window_cycles * 1.0)
        e, n = kin.path_frame(m)
        tip = m.fin_tip_xy_m - m.fin_tip_xy_m[0]
        ax.plot(
            100 * (tip @ e), 100 * (tip @ n), lw=1.5, label=f"ours: {st['one_hz'][g]['track_wavelength_cm']:.1f} cm"
        )
        lam = PAPER["sim_track_wavelength_cm"][g]
        ax.plot(lam * np.arange(5), np.zeros(5), "|", color="grey", ms=14, label=f"paper: {lam} cm")
        ax.set(title=f"{name}: {g}", xlabel="along the path (cm)", ylabel="across (cm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8, loc="upper right")
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig05b_fin_tracks.png", dpi=110)

# %% [markdown]
# ## Wavelengths and ratios beside the paper's
# A negative fin-track wavelength means the robot swims tail first.

# %%
rows = []
for name, st in studies.items():
    for g in GAITS:
        r = st["one_hz"][g]
        rows.append(
            {
                "model": name,
                "gait": g,
                "psi (rad)": st["psi_rad"][g],
                "paper wavelength (cm)": PAPER["sim_track_wavelength_cm"][g],
                "fin-track wavelength (cm)": r["track_wavelength_cm"],
                "body wavelength (cm)": r["body_wavelength_cm"],
                "2 pi d / psi (cm)": r["joint_lag_wavelength_cm"],
                "speed (cm/s)": r["speed_cm_s"],
            }
        )
wl = pd.DataFrame(rows)
for name, st in studies.items():
    tw = {g: st["one_hz"][g]["track_wavelength_cm"] for g in GAITS}
    bw = {g: st["one_hz"][g]["body_wavelength_cm"] for g in GAITS}
    print(
        f"{name}: fin-track ratios ang/sub {tw['anguilliform'] / tw['sub-carangiform']:.2f} "
        f"(paper {PAPER['sim_ratio_ang_sub']:g}), sub/car {tw['sub-carangiform'] / tw['carangiform']:.2f} "
        f"(paper {PAPER['sim_ratio_sub_car']:g}); body-wavelength ratios "
        f"{bw['anguilliform'] / bw['sub-carangiform']:.2f}, {bw['sub-carangiform'] / bw['carangiform']:.2f}"
    )
(paths.FIGURES / "table_sec5_1_wavelengths.md").write_text(wl.round(2).to_markdown(index=False))
wl.round(2)

# %% [markdown]
# Which "wavelength" matches the paper's? The fin-track wavelength at 1 Hz is the distance
# per tail beat (v / f); the body wavelength is the body wave's. The table shows both; the
# paper's anguilliform wavelength (the table's paper column) is far below any body wavelength
# a four-joint tail with these lags can carry (the `2 pi d / psi` column), so the paper's
# numbers are fin-track wavelengths; how far each of our gaits' fin tracks falls from them,
# per model, is the table's fin-track column beside the paper's.

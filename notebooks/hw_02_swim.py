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
# # hw_02 Free swimming at 0.7 / 1.0 / 1.3 / 1.6 Hz (Sec. 6.1, Fig. 8 left, Table 1)
#
# Each named gait swims freely at four tail-beat frequencies; speed comes from the motion
# capture's head pose, the fin track from the midline that the head pose and the servo angles
# give by forward kinematics (`bcfrepl.rig.analyze`), the power from the power sensor, all read
# from the trials' MCAP logs. Backend `sim` by default; `backend = "hardware"` runs the rig of
# `hardware_config` (the emulators by default: their load cell and cameras follow a MuJoCo simulation of a robot
# with parameters hidden in the emulator).

# %% tags=["parameters"]
profile = "quick"
seed = 0
backend = "sim"  # "hardware": the physical rig described by hardware_config
hardware_config = ""  # rig TOML; empty: hardware/laptop/EMULATED.toml (every device emulated); the robot: its rig.toml
logs_dir = ""

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from bcfrepl import paths
from bcfrepl.logs import read_log
from bcfrepl.rig import analyze
from bcfrepl.rig import experiments as ex

paths.ensure(paths.FIGURES)
seconds = ex.PROFILE_SECONDS[profile]
print(ex.setup_line(backend, hardware_config, profile, logs_dir))

# %%
freqs = ex.FREQS_HZ if profile != "smoke" else (0.7, 1.6)
logs = ex.run_trials(
    "swim",
    ex.GAITS3,
    freqs,
    seconds,
    backend=backend,
    seed=seed,
    logs_dir=logs_dir or None,
    hardware_config=hardware_config,
    progress=False,
)
table = ex.summaries(logs)
table[
    ["gait", "freq_hz", "speed_cm_s", "track_wavelength_cm", "tail_beat_hz", "amplitude_cm", "power_W", "cot_J_per_m"]
]

# %% [markdown]
# ## Speed against frequency (Fig. 8 left), the paper's hardware ranges beside ours

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for g in ex.GAITS3:
    t = table[table["gait"] == g]
    (line,) = ax.plot(t["freq_hz"], t["speed_cm_s"], "o-", label=f"{g} (ours, {backend})")
    lo, hi = ex.PAPER["speed_range_cm_s"][g]
    ax.plot(
        [ex.FREQS_HZ[0], ex.FREQS_HZ[-1]], [lo, hi], "s:", color=line.get_color(), alpha=0.6, label=f"{g} (paper, hw)"
    )
ax.axhline(0, color="k", lw=0.5)
ax.set_xlabel("tail-beat frequency f (Hz)")
ax.set_ylabel("forward speed (cm/s); negative = tail first")
ax.set_title("Free swimming speed (Fig. 8 left)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig08a_speed_rig.png", dpi=120)

# %% [markdown]
# ## Cost of transport (Table 1; the paper's "x10^2 J/m" read as labelled, FACTS.md) and fin tracks at 1 Hz

# %%
rows = []
for _, r in table.iterrows():
    i = list(ex.FREQS_HZ).index(r["freq_hz"]) if r["freq_hz"] in ex.FREQS_HZ else None
    rows.append(
        {
            "gait": r["gait"],
            "freq_hz": r["freq_hz"],
            "cot_J_per_m": r["cot_J_per_m"],
            "paper_cot_J_per_m": ex.PAPER["cot_J_per_m"][r["gait"]][i] if i is not None else np.nan,
            "track_wavelength_cm": r["track_wavelength_cm"],
            "paper_track_cm (1 Hz)": ex.PAPER["track_wavelength_cm"][r["gait"]] if r["freq_hz"] == 1.0 else np.nan,
        }
    )
import pandas as pd

cot = pd.DataFrame(rows)
(paths.FIGURES / "table1_cot_rig.md").write_text(cot.to_markdown(index=False, floatfmt=".3g"))
cot

# %% [markdown]
# Where ours and the paper's differ: the model's speed ceiling and backward swimming of
# small-lag gaits are known limits of MuJoCo's quasi-steady fluid model with the current
# parameter set (FACTS.md, calibration probes); CoT follows from our declared electrical
# model (`bcfrepl.analysis.energetics`), not from a measurement.

# %%
if 1.0 in freqs:
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for p in [p for p, f in zip(logs, table["freq_hz"]) if f == 1.0]:
        log = read_log(p)
        ml = analyze.midline_from_log(log)
        tip = ml.fin_tip_xy_m
        ax.plot(tip[:, 0] * 100, tip[:, 1] * 100, lw=0.8, label=log.metadata["trial"]["gait"]["name"])
    ax.set_xlabel("pool x (cm)")
    ax.set_ylabel("pool y (cm)")
    ax.set_aspect("equal")
    ax.set_title("Fin-tip tracks at 1 Hz from mocap + servo angles (Fig. 6b)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths.FIGURES / "fig06b_fin_tracks_rig.png", dpi=120)

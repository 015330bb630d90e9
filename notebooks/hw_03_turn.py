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
# # hw_03 Turning with offsets D = [0, .3, .3, .3] rad (Sec. 6.2, Fig. 8 right, Table 1 CoTu)
#
# Each named gait swims with the CPG offsets of Sec. 6.2 at four frequencies; the yaw rate comes
# from the motion capture's head yaw, the cost of turning from the power sensor, read from the
# MCAP logs. Backend `sim` by default; `backend = "hardware"` runs the rig of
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
from bcfrepl.rig import experiments as ex

paths.ensure(paths.FIGURES)
seconds = ex.PROFILE_SECONDS[profile]
print(ex.setup_line(backend, hardware_config, profile, logs_dir))

# %%
freqs = ex.FREQS_HZ if profile != "smoke" else (1.0, 1.3)
logs = ex.run_trials(
    "turn",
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
table["paper_max_yaw_rate_deg_s"] = [ex.PAPER["max_yaw_rate_deg_s"][g] for g in table["gait"]]
table["paper_cotu_J_per_rad"] = [
    ex.PAPER["cotu_J_per_rad"][g][list(ex.FREQS_HZ).index(f)] for g, f in zip(table["gait"], table["freq_hz"])
]
(paths.FIGURES / "table1_cotu_rig.md").write_text(
    table[
        ["gait", "freq_hz", "yaw_rate_deg_s", "paper_max_yaw_rate_deg_s", "cotu_J_per_rad", "paper_cotu_J_per_rad"]
    ].to_markdown(index=False, floatfmt=".3g")
)
table[
    [
        "gait",
        "freq_hz",
        "yaw_rate_deg_s",
        "paper_max_yaw_rate_deg_s",
        "speed_cm_s",
        "power_W",
        "cotu_J_per_rad",
        "paper_cotu_J_per_rad",
    ]
]

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for g in ex.GAITS3:
    t = table[table["gait"] == g]
    (line,) = ax.plot(t["freq_hz"], np.abs(t["yaw_rate_deg_s"]), "o-", label=f"{g} (ours, {backend})")
    ax.axhline(ex.PAPER["max_yaw_rate_deg_s"][g], ls=":", color=line.get_color(), label=f"{g}: paper's maximum (hw)")
ax.set_xlabel("tail-beat frequency f (Hz)")
ax.set_ylabel("|turning rate| (deg/s)")
ax.set_title("Turning with D = [0, .3, .3, .3] rad (Fig. 8 right)")
ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig08b_turning_rate_rig.png", dpi=120)

# %%
fig, ax = plt.subplots(figsize=(5, 5))
for p, g, f in zip(logs, table["gait"], table["freq_hz"]):
    if f == freqs[0]:
        m = read_log(p).arrays("/mocap/head")
        ax.plot(m["pose.position.x"] * 100, m["pose.position.y"] * 100, lw=0.8, label=f"{g}, {f} Hz")
ax.set_xlabel("pool x (cm)")
ax.set_ylabel("pool y (cm)")
ax.set_aspect("equal")
ax.set_title("Head paths from motion capture")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig08c_turn_paths_rig.png", dpi=120)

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
# # hw_04 Backward swimming with the small head (Sec. 6.3, Fig. 9)
#
# The named `backward` gait (a negative neighbour lag: a tail-to-head wave, found by the
# gait-map search on the small head, provenance in `data/gaits/backward.json`) swims freely;
# speed and path come from the motion capture, read from the MCAP log. The paper reports its
# speed tail first with the small head (the table's `paper_speed_cm_s`). Backend `sim` by
# default; `backend = "hardware"` runs the rig of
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

from bcfrepl import paths
from bcfrepl.logs import read_log
from bcfrepl.rig import analyze
from bcfrepl.rig import experiments as ex

paths.ensure(paths.FIGURES)
seconds = ex.PROFILE_SECONDS[profile]
print(ex.setup_line(backend, hardware_config, profile, logs_dir))

# %%
logs = ex.run_trials(
    "backward",
    ["backward"],
    [1.0],
    seconds,
    backend=backend,
    seed=seed,
    logs_dir=logs_dir or None,
    hardware_config=hardware_config,
    progress=False,
)
table = ex.summaries(logs)
table["paper_speed_cm_s"] = -ex.PAPER["backward_speed_cm_s"]
table[["gait", "freq_hz", "speed_cm_s", "paper_speed_cm_s", "yaw_rate_deg_s", "track_wavelength_cm", "power_W"]]

# %%
log = read_log(logs[0])
ml = analyze.midline_from_log(log)
fig, ax = plt.subplots(figsize=(9, 3.2))
for k in range(0, len(ml.time_s), max(1, len(ml.time_s) // 12)):
    ax.plot(ml.points_xy_m[k, :, 0] * 100, ml.points_xy_m[k, :, 1] * 100, "-", color="0.6", lw=0.8)
ax.plot(ml.head_xy_m[:, 0] * 100, ml.head_xy_m[:, 1] * 100, lw=1.5, label="head (mocap)")
ax.plot(ml.fin_tip_xy_m[:, 0] * 100, ml.fin_tip_xy_m[:, 1] * 100, lw=0.8, label="fin tip (mocap + servo angles)")
ax.set_xlabel("pool x (cm)")
ax.set_ylabel("pool y (cm)")
ax.set_aspect("equal")
ax.set_title(f"Backward swimming, small head: {table['speed_cm_s'][0]:+.1f} cm/s (paper ~ -8 cm/s)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig09_backward_rig.png", dpi=120)

# %%
for t, level, msg in log.events():
    print(f"{t:7.2f} s  {level:7s} {msg}")

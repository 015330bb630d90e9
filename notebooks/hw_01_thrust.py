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
# # hw_01 Thrust on the rig: the three gaits at 1 Hz (Sec. 5.2, Fig. 4, 6c, 7)
#
# The robot on the thrust mount runs each named gait at f = 1 Hz, U = 0.3 rad; the load cell's
# force is logged to MCAP and analysed from the log alone. Backend `sim` (the MuJoCo twin behind
# the rig's device interfaces) by default; `backend = "hardware"` for the physical rig
# (`hardware_config`: the emulated rig by default, whose load cell and cameras follow a MuJoCo
# simulation of a robot with parameters hidden in the emulator; the robot's rig TOML on the real
# one), or `logs_dir` to analyse recorded logs (named as `bcfrepl rig run` names them).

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

# %% [markdown]
# ## Run (or load) the trials

# %%
logs = ex.run_trials(
    "thrust",
    ex.GAITS3,
    [1.0],
    seconds,
    backend=backend,
    seed=seed,
    logs_dir=logs_dir or None,
    hardware_config=hardware_config,
    progress=False,
)
table = ex.summaries(logs)
table["paper_mean_force_N"] = [ex.PAPER["mean_force_N"][g] for g in table["gait"]]
table[
    [
        "gait",
        "mean_force_N",
        "paper_mean_force_N",
        "mean_thrust_N",
        "mean_lateral_N",
        "power_W",
        "tail_beat_hz",
        "cycles",
    ]
]

# %% [markdown]
# The named gaits are set points from a gait-map search on the parameter set in force (their
# provenance is in `data/gaits/`): where a target is out of reach of the model (the carangiform's
# with the uncalibrated defaults) its force falls short of the paper's mean F_c (the table's
# `paper_mean_force_N` column), and the table shows that rather than hiding it. The paper
# measured F_c on hardware; ours is the backend's.

# %% [markdown]
# ## Combined force over 9 s (Fig. 6c) and the force components (Fig. 4, 7)

# %%
fig, ax = plt.subplots(figsize=(9, 3.5))
for p, g in zip(logs, table["gait"]):
    fs = analyze.force_series(read_log(p), seconds=9.0)
    ax.plot(fs["time_s"], fs["F_N"], lw=0.8, label=f"{g} (mean {fs['F_N'][fs['time_s'] > 2].mean():.2f} N)")
    ax.axhline(ex.PAPER["mean_force_N"][g], ls=":", color=ax.lines[-1].get_color(), lw=1)
ax.set_xlabel("time since trial start (s)")
ax.set_ylabel("combined force |F| (N)")
paper_fc = " / ".join(f"{ex.PAPER['mean_force_N'][g]:g}" for g in table["gait"])
ax.set_title(f"Thrust rig, f = 1 Hz ({backend}); dotted: paper's mean F_c (~{paper_fc} N)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig06c_combined_force_rig.png", dpi=120)

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 3.4), sharey=True)
for ax, p, g in zip(axes, logs, table["gait"]):
    fs = analyze.force_series(read_log(p))
    m = (fs["time_s"] >= seconds - 4.0) & (fs["time_s"] <= seconds)
    ax.plot(fs["time_s"][m], fs["Fx_N"][m], label=f"Fx (mean {fs['Fx_N'][m].mean():+.2f} N)")
    ax.plot(fs["time_s"][m], fs["Fy_N"][m], "--", label=f"Fy (mean {fs['Fy_N'][m].mean():+.2f} N)")
    ax.set_title(g)
    ax.set_xlabel("time since trial start (s)")
    ax.legend(fontsize=8)
axes[0].set_ylabel("force on the mount (N)")
fx_paper = ex.PAPER["mean_thrust_N"]["anguilliform"]
fig.suptitle(
    f"Force components over the last 4 s (Fig. 4: anguilliform Fx ~ {fx_paper:g} N on hardware; Fig. 7)", fontsize=10
)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig07_force_components_rig.png", dpi=120)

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
# # 04 Setup and calibration (Sec. 3.4, 4, 5.1)
#
# The paper gives no fluid coefficients, fin size, masses or servo gains. We fit two
# declared coefficients (the fin's blunt drag and the Kutta lift) so that the mount force
# F_a reaches the three training targets (`bcfrepl.paper.FORCE_TARGETS_N`, 1 Hz, U = 0.3 rad) at the
# lags of the paper's postures, and hold out everything else: fin tracks, speeds, turning,
# CoT, the rig's forces, backward swimming. The fitting choices are documented in
# `bcfrepl/selection/fluid_fit.py`; the held-out numbers are never tuned.

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bcfrepl import paper, paths
from bcfrepl.cache import cached
from bcfrepl.gaits import Gait, evaluate
from bcfrepl.mapping import PAPER_TARGETS_N, flatten, gait_map
from bcfrepl.params import load_params
from bcfrepl.replication import cached_study, held_out_table
from bcfrepl.selection import fluid_fit

paths.ensure(paths.FIGURES)
pd.set_option("display.max_colwidth", 80)
SETS = {name: load_params(name) for name in ("uncalibrated", "calibrated")}  # resolved once, passed down
restarts = {"smoke": 1, "quick": 4, "full": 8}[profile]
n_map = {"smoke": 9, "quick": 33, "full": 81}[profile]

# %% [markdown]
# ## The fit: free parameters, bounds and reasons, convergence over restarts

# %%
cal = fluid_fit.Calibration(restarts=restarts, seed=seed)
fit = cached("calibration_fit", {"restarts": restarts, "seed": seed}, lambda: fluid_fit.fit(cal, progress=False))
committed = json.loads(fluid_fit.FIT_REPORT_PATH.read_text())
free = pd.DataFrame(
    {
        "parameter": fit["free"],
        "lower": [b[0] for b in fit["bounds"]],
        "upper": [b[1] for b in fit["bounds"]],
        "fitted (this run)": fit["best_x"],
        "committed (data/params)": committed["best_x"],
        "on a bound": fit["best_at_bound"],
        "reason for the bounds": fit["reasons"],
    }
)
free

# %%
runs = pd.DataFrame(
    [
        {
            "start": np.round(r["x0"], 3),
            "solution": np.round(r["x"], 4),
            "cost": r["cost"],
            "evaluations": r["nfev"],
            "status": r["message"],
        }
        for r in fit["runs"]
    ]
)
print(
    f"{len(runs)} restarts, spread of the solutions {np.round(fit['spread_of_solutions'], 4)}, "
    f"{fit['wall_time_s']:.1f} s"
)
runs

# %%
targets = pd.DataFrame(
    [
        {"gait": n, "lag psi (rad)": psi, "F_d (N)": fd, "F_a fitted (N)": fd * (1 + r), "residual": f"{r:+.1%}"}
        for (n, psi, fd), r in zip(fit["targets"], fit["best_rel_residuals"])
    ]
)
targets

# %% [markdown]
# ## F_a, thrust and speed against the lag, before and after
# The dotted lines are the training targets; the crosses the lags of the paper's postures
# (the fitted points).

# %%
psis = np.linspace(0.0, 1.6, n_map)
maps = {
    name: cached(
        "gait_map_shared_lag",
        {"params": p.digest(), "psi": psis.tolist()},
        lambda p=p: gait_map(psis, params=p, progress=False),
    )
    for name, p in SETS.items()
}
fig, ax = plt.subplots(1, 3, figsize=(16, 4.5))
for name, df in maps.items():
    ax[0].plot(df["psi1_rad"], df["mean_force_N"], ".-", label=name)
    ax[1].plot(df["psi1_rad"], df["mean_thrust_N"], ".-", label=name)
    ax[2].plot(df["psi1_rad"], df["speed_cm_s"], ".-", label=name)
for g, fd in PAPER_TARGETS_N.items():
    ax[0].axhline(fd, ls=":", color="k", lw=0.8)
    ax[0].text(1.62, fd, f" {g} {fd} N (paper)", va="center", fontsize=8)
ax[0].plot([t[1] for t in fit["targets"]], [t[2] for t in fit["targets"]], "kx", ms=9, label="fitted targets")
ax[0].set(xlabel="shared neighbour lag psi (rad)", ylabel="F_a on the mount (N)", title="eq. 10b on the mount, 1 Hz")
ax[1].axhline(paper.HW_MEAN_THRUST_ANG_N, color="grey", ls="--", lw=0.8)
ax[1].text(
    0.0,
    1.05 * paper.HW_MEAN_THRUST_ANG_N,
    f"paper Fig. 4 (rig, anguilliform): ~{paper.HW_MEAN_THRUST_ANG_N} N",
    fontsize=8,
)
ax[1].set(xlabel="shared neighbour lag psi (rad)", ylabel="mean thrust Fx (N)", title="mount thrust")
for g, (lo, hi) in paper.SPEED_RANGE_CM_S.items():
    ax[2].axhspan(lo, hi, alpha=0.08)
    ax[2].text(1.62, hi, f" paper {g[:3]} 0.7-1.6 Hz", fontsize=7, va="top")
ax[2].axhline(0, color="k", lw=0.6)
ax[2].set(xlabel="shared neighbour lag psi (rad)", ylabel="free-swimming speed (cm/s)", title="held out: speed at 1 Hz")
for a in ax:
    a.grid(alpha=0.3)
    a.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig_calibration_force_speed_vs_lag.png", dpi=120)

# %% [markdown]
# ## Per-joint lags: the iso-force sets
# With three neighbour lags the targets are reached on surfaces, not points: F_a on a grid of
# psi_1 (head side) against psi_2 = psi_3, on the mount. The contours at the three targets are
# the sets a trained three-lag policy may land anywhere on (notebook 03.4 compares).

# %%
ng = {"smoke": 5, "quick": 13, "full": 25}[profile]
grid = np.linspace(0.0, 1.6, ng)
lag_sets = [(a, b, b) for a in grid for b in grid]
pj = cached(
    "gait_map_per_joint",
    {"params": SETS["calibrated"].digest(), "grid": grid.tolist()},
    lambda: flatten(evaluate([Gait.make(lags) for lags in lag_sets], SETS["calibrated"], swim=False)),
)
Z = pj.pivot_table(index="psi2_rad", columns="psi1_rad", values="mean_force_N")
fig, ax = plt.subplots(figsize=(6.5, 5))
cs = ax.contourf(Z.columns, Z.index, Z.values, levels=20, cmap="viridis")
fig.colorbar(cs, label="F_a on the mount (N)")
cl = ax.contour(Z.columns, Z.index, Z.values, levels=sorted(PAPER_TARGETS_N.values()), colors="w")
ax.clabel(cl, fmt="%.1f N")
ax.plot(grid, grid, "k:", lw=0.8, label="shared lag")
ax.set(xlabel="psi_1 (rad)", ylabel="psi_2 = psi_3 (rad)", title="iso-force contours (calibrated, 1 Hz)")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig_iso_force_contours.png", dpi=120)

# %% [markdown]
# ## Plausibility of the calibrated set
# Where does it swim backward for a tail-ward wave, and is that explained by the mount's
# thrust? How well does mount thrust predict free speed over the map?

# %%
cm = maps["calibrated"]
backward = cm[cm["speed_cm_s"] < 0]
r_corr = np.corrcoef(cm["mean_thrust_N"], cm["speed_cm_s"])[0, 1]
print(
    f"backward for psi in {backward['psi1_rad'].round(2).tolist()} rad; mean thrust there "
    f"{backward['mean_thrust_N'].round(2).tolist()} N (all negative: {bool((backward['mean_thrust_N'] < 0).all())})"
)
print(f"correlation of mount thrust and free speed over the map: r = {r_corr:.2f}")

# %% [markdown]
# ## Sensitivity: which parameter moves which output (+20 % on one at a time)

# %%
keys = None if profile != "smoke" else ["fin_fluidcoef[0]", "all_fluidcoef[3]"]
sens = cached(
    "sensitivity",
    {"params": SETS["calibrated"].digest(), "keys": keys},
    lambda: fluid_fit.sensitivity(SETS["calibrated"], keys=keys),
)
sdf = pd.DataFrame(sens)
pivot = sdf.pivot_table(index="parameter", columns=["output", "psi_rad"], values="rel_change").round(3)
(paths.FIGURES / "table_sensitivity.md").write_text(pivot.to_markdown())
pivot

# %% [markdown]
# ## The held-out table: paper, uncalibrated, calibrated
# The three gaits are the shared lags where F_a equals each target (found by root finding
# on the mount, as a one-lag policy must); speed and CoT at 0.7 - 1.6 Hz with the set point
# held; turning with D = [0, .3, .3, .3] rad; backward = the negative shared lag (a tail-to-head
# wave) whose thrust-signed F_a meets the backward target, small head
# (`bcfrepl.replication.BACKWARD_TARGET_N`). CoT is read as Table 1 x 100 (the text's x1 reading
# in the notes).

# %%
studies = {name: cached_study(p, profile) for name, p in SETS.items()}
table = held_out_table(studies)
(paths.FIGURES / "table_calibration_held_out.md").write_text(table.round(3).to_markdown(index=False))
table.to_csv(paths.FIGURES / "table_calibration_held_out.csv", index=False)
table.round(3)

# %%
lags = {n: {g: round(s["psi_rad"][g], 3) for g in s["psi_rad"]} for n, s in studies.items()}
print("trained-gait lags (rad):", lags)

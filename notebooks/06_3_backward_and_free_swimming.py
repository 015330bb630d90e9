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
# # 06.3 Backward mode and free-swimming snapshots (Sec. 6.3, Fig. 9, Fig. 10)
#
# The backward gait: a head-ward wave (negative lag) whose mount force signed by its mean
# thrust is -1.0 N, with the small head (the paper swaps the big head for this mode); its
# mount forces (Fig. 9 left) and its velocities swimming freely (Fig. 9 right, the paper's
# average speed dotted). Then stills of free swimming for the four modes (Fig. 10).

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

from bcfrepl import paths
from bcfrepl.params import load_params
from bcfrepl.replication import GAIT_COLORS, GAITS, PAPER, default_model, model_names, results_context

paths.ensure(paths.FIGURES)
cfg, MODELS, studies = results_context([load_params(n) for n in model_names()], profile)
DEFAULT = default_model()  # the model bcfrepl.selection chose
COLORS = GAIT_COLORS
from bcfrepl.gaits import Gait, traces
from bcfrepl.render import snapshots

# %%
fig, axes = plt.subplots(len(MODELS), 2, figsize=(14, 3.6 * len(MODELS)), squeeze=False)
for row, (name, p) in enumerate(MODELS.items()):
    st = studies[name]
    psi_b = st["backward"]["psi_rad"][0]
    g = Gait.make(psi_b, 1.0, head="small")
    mount = traces([g], p, "thrust", cycles=4, config=cfg)[0]
    t, F = mount["time_s"], mount["mount_force_N"]
    axes[row, 0].plot(t, F[:, 0], "b-", label=f"Fx (mean {F[t > t[-1] - 1, 0].mean():.2f} N)")
    axes[row, 0].plot(t, F[:, 1], "g--", label="Fy")
    axes[row, 0].set(
        xlabel="time (s)",
        ylabel="force on the mount (N)",
        title=f"Fig. 9 left, {name}: backward gait psi = {psi_b:.2f} rad, small head",
    )
    free = traces([g], p, "swim", config=cfg)[0]
    hx = free["midline"].head_xy_m
    tt = free["time_s"]
    v = np.gradient(hx, tt, axis=0) * 100
    k = max(1, int(0.1 / (tt[1] - tt[0])))
    smooth = np.array([np.convolve(v[:, i], np.ones(k) / k, mode="same") for i in range(2)]).T
    axes[row, 1].plot(tt, smooth[:, 0], "b-", label="Vx (world)")
    axes[row, 1].plot(tt, smooth[:, 1], "g--", label="Vy (world)")
    axes[row, 1].axhline(
        -PAPER["backward_speed_cm_s"],
        color="grey",
        ls=":",
        label=f"paper: ~{PAPER['backward_speed_cm_s']:g} cm/s backward",
    )
    axes[row, 1].set(
        xlabel="time (s)",
        ylabel="velocity (cm/s, 0.1 s mean)",
        title=f"Fig. 9 right: free swimming, mean speed {st['backward']['speed_cm_s']:.1f} cm/s",
    )
    for a in axes[row]:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig09_backward.png", dpi=110)

# %% [markdown]
# ## Fig. 10: stills of free swimming at 1 Hz (the default model), three moments each
# The overhead camera follows the robot; the distance swum since the start is in each title.

# %%
p = MODELS[DEFAULT]
st = studies[DEFAULT]
modes = {g: (st["psi_rad"][g], None) for g in GAITS}
modes["backward"] = (st["backward"]["psi_rad"][0], "small")
times = (4.0, 6.25, 8.5) if profile != "smoke" else (1.0, 2.25)  # different phases of the beat
fig, axes = plt.subplots(len(modes), 1, figsize=(12, 2.6 * len(modes)))
for ax, (mode, (psi, head)) in zip(axes, modes.items()):
    pp = p.replace(head=head) if head else p
    ims = snapshots(pp, "swim", psi_rad=psi, times_s=times, width=480, height=270, camera="top_track")
    tr = traces([Gait.make(psi, 1.0, head=head)], p, "swim", cycles=int(max(times)) + 1, config=cfg)[0]
    x = [100 * np.interp(t, tr["time_s"], tr["midline"].head_xy_m[:, 0]) for t in times]
    ax.imshow(np.concatenate(ims, axis=1))
    ax.set_title(
        f"{mode}: psi = {psi:.2f} rad; "
        + "; ".join(f"t = {t:g} s: head at x = {xi:+.0f} cm" for t, xi in zip(times, x))
        + " (camera follows)"
    )
    ax.axis("off")
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig10_free_swimming_stills.png", dpi=100)

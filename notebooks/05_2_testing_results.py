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
# # 05.2 Testing results (Sec. 5.2, Fig. 4, 6, 7)
#
# The paper's hardware tests, reproduced on the simulation: the force profiles on the
# mount for the three gaits (Fx, Fy: Fig. 4 right and Fig. 7; the combined force F_c:
# Fig. 6c) with the paper's means, and the fin tracks and their wavelength ratios measured
# **from overhead footage** (Fig. 6b): synthetic clips rendered from the simulation and
# analysed by the same OpenCV tracker a user runs on pool recordings. The same trials
# through the rig's simulated devices and MCAP logs are in the hardware notebooks (hw_01).

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bcfrepl import paths
from bcfrepl.cache import cached
from bcfrepl.gaits import Gait, traces
from bcfrepl.mapping import PAPER_TARGETS_N
from bcfrepl.params import load_params
from bcfrepl.replication import GAITS, PAPER, default_model, model_names, results_context
from bcfrepl.video.analyze import analyze_video, public
from bcfrepl.video.synth import SynthConfig, synthesize

paths.ensure(paths.FIGURES)
cfg, MODELS, studies = results_context([load_params(n) for n in model_names()], profile)
DEFAULT = default_model()  # the model bcfrepl.selection chose

# %% [markdown]
# ## Force profiles on the mount at 1 Hz (Fig. 4 right, Fig. 6c, Fig. 7)

# %%
p = MODELS[DEFAULT]
st = studies[DEFAULT]
tr = traces(
    [Gait.make(st["psi_rad"][g]) for g in GAITS], p, "thrust", cycles=4 if profile != "smoke" else 2, config=cfg
)
fig, axes = plt.subplots(2, 3, figsize=(16, 6.5), sharex=True)
for j, (g, r) in enumerate(zip(GAITS, tr)):
    t, F = r["time_s"], r["mount_force_N"]
    Fc = np.hypot(F[:, 0], F[:, 1])
    last = t > t[-1] - 1.0
    axes[0, j].plot(t, F[:, 0], "b-", label=f"Fx (thrust), mean {F[last, 0].mean():.2f} N")
    axes[0, j].plot(t, F[:, 1], "g--", label=f"Fy, mean {F[last, 1].mean():.2f} N")
    if g == "anguilliform":
        axes[0, j].axhline(
            PAPER["hw_mean_thrust_ang_N"],
            color="grey",
            ls=":",
            label=f"paper Fig. 4: mean Fx ~{PAPER['hw_mean_thrust_ang_N']:g} N",
        )
    axes[0, j].set(title=f"{g} (psi = {st['psi_rad'][g]:.2f} rad, set {DEFAULT!r})", ylabel="force (N)")
    axes[1, j].plot(t, Fc, "k-", label="F_c = sqrt(Fx^2 + Fy^2)")
    axes[1, j].axhline(Fc[last].mean(), color="k", ls="--", label=f"ours: mean {Fc[last].mean():.2f} N")
    axes[1, j].axhline(
        PAPER["hw_mean_combined_force_N"][g],
        color="r",
        ls=":",
        label=f"paper rig: {PAPER['hw_mean_combined_force_N'][g]} N (target {PAPER_TARGETS_N[g]} N)",
    )
    axes[1, j].set(xlabel="time (s)", ylabel="combined force (N)")
    for a in axes[:, j]:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="upper right")
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig06c_fig07_mount_forces.png", dpi=110)

# %% [markdown]
# ## Fin tracks from overhead footage (Fig. 6b) and the wavelength ratios of Sec. 5.2

# %%
vcfg = {
    "smoke": SynthConfig(width_px=320, height_px=180, duration_s=2.0, settle_s=2.0, seed=seed),
    "quick": SynthConfig(width_px=640, height_px=360, duration_s=3.0, settle_s=4.0, seed=seed),
    "full": SynthConfig(width_px=1280, height_px=720, duration_s=4.0, settle_s=4.0, seed=seed),
}[profile]


def clip_result(g):
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / f"{g}.mp4"
        doc = synthesize(Gait.make(st["psi_rad"][g]), p, vcfg, out=out, progress=False)
        res = analyze_video(out, params=p, progress=False)
        return {
            "video": public(res),
            "truth": doc["truth"],
            "fin_track_cm": (100 * res["midline"].fin_tip_xy_m).tolist(),
        }


clips = {
    g: cached(
        "video_fin_track",
        {"params": p.digest(), "psi": st["psi_rad"][g], "cfg": repr(vcfg)},
        lambda g=g: clip_result(g),
    )
    for g in GAITS
}


def cm(v: dict, key: str) -> str:
    """A measured length for a title, or why the analysis could not measure it."""
    x = v[key]
    return f"{x:.1f} cm" if x is not None else f"none ({(v.get('null_reasons') or {}).get(key, 'not measured')})"


fig, axes = plt.subplots(1, 3, figsize=(16, 3.6))
for ax, g in zip(axes, GAITS):
    xy = np.array(clips[g]["fin_track_cm"])
    ax.plot(xy[:, 0] - xy[0, 0], xy[:, 1] - xy[0, 1], "-", lw=1.2)
    v, tru = clips[g]["video"], clips[g]["truth"]
    ax.set(
        title=f"{g}: video {cm(v, 'track_wavelength_cm')}, simulation {tru['track_wavelength_cm']:.1f} cm, "
        f"paper hw {PAPER['hw_track_wavelength_cm'][g]:.0f} cm",
        xlabel="pool x (cm)",
        ylabel="pool y (cm)",
    )
    ax.title.set_fontsize(8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig06b_fin_tracks_video.png", dpi=110)

# %%
lam = {g: clips[g]["video"]["track_wavelength_cm"] or np.nan for g in GAITS}  # NaN: not measured (titles above)
lam_true = {g: clips[g]["truth"]["track_wavelength_cm"] for g in GAITS}
ratios = pd.DataFrame(
    [
        {
            "ratio": "lambda_1 / lambda_2 (ang/sub)",
            "video": lam["anguilliform"] / lam["sub-carangiform"],
            "simulation truth": lam_true["anguilliform"] / lam_true["sub-carangiform"],
            "paper hw": PAPER["hw_ratio_ang_sub"],
            "paper sim": PAPER["sim_ratio_ang_sub"],
        },
        {
            "ratio": "lambda_2 / lambda_3 (sub/car)",
            "video": lam["sub-carangiform"] / lam["carangiform"],
            "simulation truth": lam_true["sub-carangiform"] / lam_true["carangiform"],
            "paper hw": PAPER["hw_ratio_sub_car"],
            "paper sim": PAPER["sim_ratio_sub_car"],
        },
    ]
)
(paths.FIGURES / "table_sec5_2_wavelength_ratios.md").write_text(ratios.round(3).to_markdown(index=False))
ratios.round(3)

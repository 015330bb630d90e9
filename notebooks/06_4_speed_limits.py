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
# # 06.4 What limits the speed: recoil, the head, reactive forces, servos, surface, fin (Sec. 4.1 - 6.3)
#
# Parameter set: every variant starts from `calibrated` (the two-coefficient quasi-steady fit of
# notebook 04; `bcfrepl.speed_limits.study.BASE`), a model comparison; the last table compares the
# selected models. The three gaits are held at that set's trained lags (computed below, 1 Hz,
# U = 0.3 rad) while one factor at a time changes: the elongated-body reactive forces
# (`fluid_model='ebt'`, parts switched separately), the head's mass and yaw inertia, the servos'
# stiffness and torque limit, then the physically defensible combination. Mount forces beside
# speeds; the diagnostics of `bcfrepl.speed_limits.diagnostics` say why. The paper's fin tracks at 1 Hz
# (Sec. 5.1) and speeds over 0.7 - 1.6 Hz (Sec. 6.1) are drawn beside ours (`bcfrepl.paper`).

# %% tags=["parameters"]
profile = "quick"
seed = 0  # the study is deterministic (no random draws); kept for the runner

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from bcfrepl import paper, paths
from bcfrepl.cache import cached
from bcfrepl.speed_limits import study

paths.ensure(paths.FIGURES)
LAGS = study.trained_lags_rad()
print(f"base set {study.BASE!r}, trained lags (rad):", {g: round(v, 3) for g, v in LAGS.items()})
variants = study.VARIANTS if profile != "smoke" else {k: study.VARIANTS[k] for k in list(study.VARIANTS)[:2]}
pd.set_option("display.width", 200)

# %%
df = cached(
    "fluid_factor_table",
    {"variants": variants, "profile": profile},
    lambda: study.factor_table(variants, progress=False),
)
df[
    [
        "variant",
        "gait",
        "speed_cm_s",
        "paper_speed_1hz_cm_s",
        "speed_vs_ref",
        "mean_force_N",
        "mean_thrust_N",
        "head_yaw_amp_deg",
        "fin_lateral_velocity_rms_cm_s",
        "slip",
        "lighthill_thrust_N",
        "zero_thrust_speed_cm_s",
        "balance_speed_cm_s",
    ]
].round(3)

# %% [markdown]
# ## Speed and mount force per factor (1 Hz), the paper's speed beside ours

# %%
fig, axs = plt.subplots(1, 2, figsize=(13, 0.45 * len(variants) + 2), sharey=True)
names = list(variants)
for k, g in enumerate(LAGS):
    t = df[df["gait"] == g].set_index("variant").loc[names]
    y = [i + 0.25 * (k - 1) for i in range(len(names))]
    axs[0].barh(y, t["speed_cm_s"], height=0.25, label=f"{g} (ours)")
    axs[0].axvline(study.PAPER_SPEED_1HZ_CM_S[g], color=f"C{k}", ls="--", label=f"{g}: paper, 1 Hz track")
    axs[1].barh(y, t["mean_force_N"], height=0.25, label=g)
axs[0].set_yticks(range(len(names)), names)
axs[0].set_xlabel("free-swimming speed (cm/s); negative = backward")
axs[1].set_xlabel("mean mount force F_a (N)")
for k, fd in enumerate(paper.FORCE_TARGETS_N.values()):
    axs[1].axvline(fd, color=f"C{k}", ls=":")
axs[0].legend(fontsize=7, loc="lower right")
axs[1].legend(fontsize=7)
axs[0].invert_yaxis()
fig.suptitle(f"What limits speed: each factor from set {study.BASE!r} at its trained lags (dotted: force targets)")
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig_speed_limits_factors.png", dpi=120)

# %% [markdown]
# ## Speed over 0.7 - 1.6 Hz for the quasi-steady, EBT and defensible models (Sec. 6.1)

# %%
if profile != "smoke":
    sweep_variants = {
        k: study.VARIANTS[k]
        for k in ("quasi-steady (calibrated)", "EBT: full (beta 1)", "defensible: EBT beta 0.6 + head 0.35 kg")
    }
    sw = cached("fluid_speed_sweep", sweep_variants, lambda: study.speed_sweep(sweep_variants))
    fig, axs = plt.subplots(1, 3, figsize=(14, 4), sharey=True)
    for ax, g in zip(axs, LAGS):
        for v in sweep_variants:
            t = sw[(sw["gait"] == g) & (sw["variant"] == v)]
            ax.plot(t["freq_hz"], t["speed_cm_s"], "o-", label=v)
        ax.plot(
            [min(paper.FREQS_HZ), max(paper.FREQS_HZ)], paper.SPEED_RANGE_CM_S[g], "k--", label="paper (pool, Sec. 6.1)"
        )
        ax.set_title(f"{g} (variants of {study.BASE!r})"), ax.set_xlabel("tail-beat frequency (Hz)")
    axs[0].set_ylabel("speed (cm/s)")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths.FIGURES / "fig_speed_limits_frequency.png", dpi=120)
    sw.pivot_table(index=["gait", "freq_hz"], columns="variant", values="speed_cm_s").round(1)

# %% [markdown]
# ## What could bend the speed-frequency curve: the robot's own physics
#
# At fixed kinematics every fluid family's speed grows about as the frequency; the paper's much less.
# The robot has physics none of the families has, each declared in the parameter set with bounds and a
# source (`bcfrepl.params.RobotParams.declared_bounds`, the table below) and simulated in the physics
# step (`bcfrepl.fluid` plugin, `bcfrepl.sim`): its servos' torque-speed line (stall torque, no-load
# speed), their update rate (a zero-order hold of the command) and dead band; the wave-making drag
# of a body just under the surface (Sec. 4.2; depth a parameter, deep water its limit); the caudal
# fin's lift as a foil. `bcfrepl.speed_limits.study.SPEED_FREQUENCY_MECHANISMS` sweeps each across its
# bounds, alone and combined, on the chosen default set's trained gaits (the lags stay those trained
# without the terms). Per setting: the speed's growth from 0.7 to 1.6 Hz per gait, the carangiform /
# anguilliform speed ratio at 1 Hz, F_a at the posture lags of Sec. 5.1, the joint amplitude reached
# at 1.6 Hz, and the held-out speed claims (Sec. 6.1) and turning maxima (Sec. 6.2) it reproduces;
# the first row is the paper's (`bcfrepl.paper`).

# %%
if profile != "smoke":
    from bcfrepl.params import RobotParams

    declared = RobotParams.declared_bounds()
    mech = pd.DataFrame(
        [
            {
                "mechanism": m.name,
                "parameter": k,
                "bounds": f"{declared[k][0]:g} - {declared[k][1]:g}",
                "source": declared[k][2],
            }
            for m in study.SPEED_FREQUENCY_MECHANISMS
            if m.name != "combined"
            for k in m.params
        ]
    )
    sweep = cached(
        "physics_mechanism_sweep",
        {"profile": profile, "mechanisms": [(m.name, m.settings) for m in study.SPEED_FREQUENCY_MECHANISMS]},
        lambda: study.mechanism_sweep(),
    )
    mech_summary = study.mechanism_summary(sweep)
    mech_summary.to_csv(paths.FIGURES / "table_speed_limits_mechanisms_full.csv", index=False)
    mech_table = study.mechanism_docs_table(mech_summary)
    mech_table.to_csv(paths.FIGURES / "table_speed_limits_mechanisms.csv", index=False)
    (paths.FIGURES / "table_speed_limits_mechanisms.md").write_text(mech_table.round(3).to_markdown(index=False))
    display(mech)  # noqa: F821 (IPython)
    display(mech_table.round(2))  # noqa: F821
    # what the table says, computed: which setting brings each gait's growth nearest the paper's, and
    # which the speed ratio
    for g in paper.GAITS:
        lo, hi = paper.SPEED_RANGE_CM_S[g]
        err = (mech_summary[f"growth {g}"] - hi / lo).abs()
        b = mech_summary.loc[err.idxmin()]
        print(
            f"{g}: growth nearest the paper's x{hi / lo:.2f} is x{b[f'growth {g}']:.2f} ({b['mechanism']}: "
            f"{b['setting']}; on a bound: {b['on a bound']}); "
            f"without the terms x{mech_summary[f'growth {g}'].iloc[0]:.2f}"
        )
    r = mech_summary["carangiform / anguilliform at 1 Hz"]
    b = mech_summary.loc[r.idxmax()]
    print(
        f"largest carangiform / anguilliform speed ratio at 1 Hz: {r.max():.2f} ({b['mechanism']}: {b['setting']}); "
        f"without the terms {r.iloc[0]:.2f}; the paper's simulated fin tracks {b['paper sim ratio']:.2f}"
    )

# %% [markdown]
# The held-out scores per setting: the whole replication study with the term (its gait lags trained
# again with it), scored as the model-selection study scores a candidate
# (`bcfrepl.speed_limits.study.mechanism_held_out`; the claims the default set's fit set used up are left out).

# %%
if profile != "smoke":
    held = cached(
        "physics_mechanism_held_out",
        {"profile": profile, "mechanisms": [(m.name, m.settings) for m in study.SPEED_FREQUENCY_MECHANISMS]},
        lambda: study.mechanism_held_out(profile=profile),
    )
    held.to_csv(paths.FIGURES / "table_speed_limits_held_out.csv", index=False)
    display(held.round(3))  # noqa: F821

# %% [markdown]
# Speed against frequency per gait, each mechanism's settings beside the paper's range (dashed: the
# pool's speeds of Sec. 6.1 from the lowest to the highest frequency).

# %%
if profile != "smoke":
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.5), sharey=True)
    for ax, g in zip(axs, paper.GAITS):
        for k, ((name, label), d) in enumerate(sweep[sweep["gait"] == g].groupby(["mechanism", "setting"], sort=False)):
            lab = "no term" if name == "none" else f"{name}: {label}"
            ax.plot(d["freq_hz"], d["speed_cm_s"], "o-" if k < 10 else "s--", ms=3, color=f"C{k % 10}", label=lab)
        ax.plot(
            [min(paper.FREQS_HZ), max(paper.FREQS_HZ)],
            paper.SPEED_RANGE_CM_S[g],
            "k--",
            lw=2,
            label="paper (pool, Sec. 6.1)",
        )
        ax.set(title=f"{g} (set {sweep['base'].iloc[0]!r})", xlabel="tail-beat frequency (Hz)")
    axs[0].set_ylabel("speed (cm/s)")
    axs[2].legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    fig.savefig(paths.FIGURES / "fig_speed_limits_mechanisms.png", dpi=120)

# %% [markdown]
# ## Is the 0.7 mm carbon-fibre fin rigid? (Sec. 4.1)
#
# `bcfrepl.speed_limits.study.fin_stiffness_check`: the model's own peak lateral fin load (fluid force normal
# to the fin, with its added-mass reaction in the elongated-body family) per gait and frequency, read
# as a uniform load over the chord; the tip deflection of the fin as a cantilever clamped at its root,
# q L^4 / 8 EI with EI = E s t^3 / 12 for the laminate's modulus range; and the stiffness ratio
# EI / (rho U^2 L^3 s) at the fin's peak speed. A ratio near or below 1 would make the fin
# hydrodynamically flexible.

# %%
if profile != "smoke":
    fin = cached("fin_stiffness_check", {"profile": profile}, lambda: study.fin_stiffness_check())
    fin_cols = [
        "gait",
        "freq_hz",
        "fin_load_peak_N",
        "load_per_chord_N_m",
        "fin_speed_peak_m_s",
        "tip_deflection_mm_min",
        "tip_deflection_mm_max",
        "stiffness_ratio_min",
        "stiffness_ratio_max",
    ]
    fin[fin_cols].to_csv(paths.FIGURES / "table_fin_stiffness.csv", index=False)
    print(f"set {fin['params'].iloc[0]!r}; EI (E low - high) = {fin['EI_N_m2 (E low - high)'].iloc[0]} N m^2")
    display(fin[fin_cols].round(3))  # noqa: F821

# %% [markdown]
# ## Can any set inside the bounds give the paper's simulation? Several seeds per family
#
# `bcfrepl.selection.search.multi_seed_study` searched the paper-simulation fit set (F_a at the three
# posture lags and the three simulated fin tracks at 1 Hz as speeds) per family, with the robot
# families (`ROBOT_FAMILIES`: the fluid family and the terms above freed), on Ray, with several seeds;
# its stored result (`data/physics/multi_seed_paper_sim.json`, its size inside) is read here, not rerun.
# "not within the bounds" is stated only when at least three seeds agree (`stable_verdict`).

# %%
import json as _json

_ms_path = paths.DATA / "physics" / "multi_seed_paper_sim.json"
_span = lambda d: f"{d['min']:.3f} - {d['max']:.3f}"  # noqa: E731
if _ms_path.exists():
    ms = _json.loads(_ms_path.read_text())
    ms_table = pd.DataFrame(
        [
            {
                "family": fam,
                "evaluated": r["n_evaluated"],
                "verdict": r["verdict"]["verdict"],
                "why": r["verdict"]["why"],
                **{f"best max error, seed {s}": v for s, v in r["verdict"]["best_max_claim_error"]["per_seed"].items()},
                "relative spread": r["verdict"]["best_max_claim_error"]["rel_spread"],
                "best force residual (min - max over seeds)": _span(r["force_residual"]),
                "best speed residual (min - max over seeds)": _span(r["speed_residual"]),
            }
            for fam, r in ms["families"].items()
        ]
    )
    ms_table.to_csv(paths.FIGURES / "table_multi_seed_paper_sim.csv", index=False)
    print(
        "size:",
        ms["size"],
        f"wall {ms['wall_s'] / 60:.1f} min, {ms['s_per_evaluation']:.2f} s per evaluation, {ms['backend']}",
    )
    display(ms_table.round(3))  # noqa: F821

# %% [markdown]
# ## The held-out table, one column per model
#
# `data/params/calibrated_ebt.json` is the calibration refitted under the defensible combination
# (`bcfrepl.speed_limits.study.calibrate_ebt`); the default calibration is left alone. The same
# studies feed the replication table of notebook 07.

# %%
from bcfrepl import replication
from bcfrepl.params import load_params

_, _models, studies = replication.results_context([load_params(n) for n in replication.model_names()], profile)
table = replication.held_out_table(studies)
(paths.FIGURES / "table_held_out_per_fluid_model.md").write_text(table.round(3).to_markdown(index=False))
table.round(3)

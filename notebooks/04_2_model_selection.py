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
# # 04.2 Model selection: which fluid model and parameters reproduce the paper (Sec. 3.4, 4.1, 5.1, 6, Table 1)
#
# The paper names no fluid model and no fluid coefficients, fin size or head mass. For each of
# five model families (MuJoCo's inertia-box model, its quasi-steady ellipsoid model, the
# ellipsoid model plus elongated-body reactive forces, and the last two with the robot's servo,
# surface and foil physics freed beside them) a global search (NSGA-II, three seeds) moves
# declared free parameters inside bounds argued from the hardware and the literature, on two
# objectives: the paper's three mount forces and the sub-carangiform's free speed. The Pareto
# front between them says whether forces and speed can both hold in a family. The fit-set optima
# are then scored on held-out claims (a validation set that chooses the default, a test set that
# never chooses anything) and on four physical checks. The protocol is `bcfrepl.selection`'s package
# doc; the study is `make calibrate` (`python -m bcfrepl.selection`), stored in `data/params/`;
# this notebook only reads and shows it.

# %% tags=["parameters"]
profile = "quick"
seed = 0

# %%
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bcfrepl import paths
from bcfrepl.selection import design, docs, search, study

paths.ensure(paths.FIGURES)
pd.set_option("display.max_colwidth", 120)
sel = study.load_selection()
archive = study.load_archive()
print(f"default: {sel['default']['name']}: {sel['default']['reason']}")
print(f"protocol {sel.get('protocol_sha256', '?')[:12]} (the code's: {design.protocol_sha256()[:12]})")
print("search:", sel["config"], f"({sum(f['n_evaluated'] for f in sel['families'].values())} parameter sets evaluated)")

# %% [markdown]
# ## The free parameters, their bounds and why

# %%
free = pd.DataFrame([{"family": f, **fp} for f, fps in sel["free_parameters"].items() for fp in fps])
free

# %% [markdown]
# ## The Pareto fronts: force residual against speed residual
#
# x: rms relative error of F_a at the three posture lags (the paper's training targets); y: relative error
# of the sub-carangiform's free speed at 1 Hz (its simulated fin track at 1 Hz, `bcfrepl.paper`). The
# paper's point is the origin. Grey:
# every evaluated set; line: the non-dominated front; markers: the fit-set optima.

# %%
fams = list(sel["families"])
fig, axes = plt.subplots(1, len(fams), figsize=(5 * len(fams), 4.2), sharey=True)
for ax, fam in zip(np.atleast_1d(axes), fams):
    d = archive[archive["family"] == fam]
    ax.scatter(
        d["force_residual"].clip(upper=1.5), d["speed_residual"].clip(upper=1.5), s=4, c="0.75", label="evaluated"
    )
    fr = search.pareto_front(d)
    ax.step(fr["force_residual"], fr["speed_residual"], where="post", color="C3", label="Pareto front")
    for c, m in zip([c for c in sel["candidates"] if c["family"] == fam], ("o", "s")):
        ax.plot(
            c["fit"]["force_residual"],
            c["fit"]["speed_residual"],
            m,
            mfc="none",
            mec="k",
            ms=9,
            label=f"optimum: {c['fit_set']}",
        )
    ax.plot(0, 0, "*", color="C1", ms=12, label="paper")
    ax.set(
        title=sel["families"][fam]["label"],
        xlabel="force residual (rms, relative)",
        xlim=(-0.02, 1.0),
        ylim=(-0.02, 1.05),
    )
    ax.grid(alpha=0.3)
np.atleast_1d(axes)[0].set_ylabel("speed residual (relative)")
np.atleast_1d(axes)[0].legend(fontsize=8)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig_model_selection_pareto.png", dpi=120)

# %% [markdown]
# ## The paper's simulation as a target: Sec. 5.1 in full
#
# The third fit set: the three mount forces and the three simulated fin tracks at 1 Hz read as speeds
# (`bcfrepl.selection.design.PAPER_SIM_TARGETS`), each gait at its posture lag. x: rms relative force error; y: rms
# relative speed error over the three gaits. Dotted: 20 %. The verdict per family reads its whole archive:
# *holds* when some set meets all six numbers within 20 % (partly: 40 %). Its optimum is scored on the
# claims the paper measured on its robot only (its fit uses up the simulated tracks and their ratios) and
# is never a candidate for the default (`python -m bcfrepl.selection --paper-sim`).

# %%
sim = sel.get("paper_sim")
if sim is None:
    print("not run yet: python -m bcfrepl.selection --paper-sim")
else:
    sim_archive = pd.read_csv(study.SIM_ARCHIVE_PATH)
    fig, axes = plt.subplots(1, len(sim["families"]), figsize=(5 * len(sim["families"]), 4.2), sharey=True)
    for ax, (fam, r) in zip(np.atleast_1d(axes), sim["families"].items()):
        d = sim_archive[sim_archive["family"] == fam]
        ax.scatter(
            d["force_residual"].clip(upper=1.5), d["speed_residual"].clip(upper=1.5), s=4, c="0.75", label="evaluated"
        )
        fr = search.pareto_front(d)
        ax.step(fr["force_residual"], fr["speed_residual"], where="post", color="C3", label="Pareto front")
        ax.plot(r["fit"]["force_residual"], r["fit"]["speed_residual"], "o", mfc="none", mec="k", ms=9, label="optimum")
        ax.plot(0, 0, "*", color="C1", ms=12, label="paper (Sec. 5.1)")
        ax.axvline(0.2, color="k", ls=":", lw=0.8)
        ax.axhline(0.2, color="k", ls=":", lw=0.8)
        ax.set(
            title=f"{r['label']}: Sec. 5.1 {r['verdict']['verdict']} "
            f"(worst claim {r['verdict']['best_max_claim_error']:.0%})",
            xlabel="force residual (rms, relative)",
            xlim=(-0.02, 1.0),
            ylim=(-0.02, 1.05),
        )
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("speed residual over the three gaits (rms, relative)")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle("Fit set 'the paper's simulation': forces and the three simulated fin tracks at 1 Hz")
    fig.tight_layout()
    fig.savefig(paths.FIGURES / "fig_model_selection_paper_sim.png", dpi=120)
    sim_table = docs.paper_sim_table(sel)
    sim_table.to_csv(paths.FIGURES / "table_model_selection_paper_sim.csv", index=False)
    (paths.FIGURES / "table_model_selection_paper_sim.md").write_text(sim_table.to_markdown(index=False))

# %%
sim_table if sim is not None else None

# %% [markdown]
# ## Candidates: fitted residuals, held-out scores, physical checks
#
# `validation` chooses the default; `test` is reported as it falls. "reproduced": within 20 % with the
# right sign. A parameter "on a bound" sits within 1 % of its range of a bound.

# %%
table = docs.candidate_table(sel)
table.to_csv(paths.FIGURES / "table_model_selection.csv", index=False)
(paths.FIGURES / "table_model_selection.md").write_text(table.round(3).to_markdown(index=False))
table.round(3)

# %%
params = pd.DataFrame(
    [{"model": c["name"], **{k: round(v, 4) for k, v in c["fitted"].items()}} for c in sel["candidates"]]
).set_index("model")
params.to_csv(paths.FIGURES / "table_model_selection_parameters.csv")
params

# %% [markdown]
# ## Leave one fitted claim out
#
# For each fitted claim: the archive's best set on the *other* fitted claims, and its error on the one
# left out (no new simulation). A fit that holds only because of one claim shows a large error here.

# %%
loo = pd.DataFrame([{"model": c["name"], **r} for c in sel["candidates"] for r in c["leave_one_out"]])
loo.to_csv(paths.FIGURES / "table_model_selection_leave_one_out.csv", index=False)
loo.round(3)

# %% [markdown]
# ## Physical checks: speed against the lag, from rest and from pushed starts
#
# The continuity check reads the curve from rest; where the pushed starts (+-20 cm/s at t = 0) end on
# another branch the lag is bistable and both branches are drawn. Vertical lines: the trained lags.

# %%
fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True)
for ax, c in zip(axes.T.ravel(), sel["candidates"]):
    mp = c["physical"]["map"]
    for k, style in zip([k for k in mp if k != "psi_rad"], ("-", "--", ":")):
        ax.plot(mp["psi_rad"], mp[k], style, label=k.replace("_cm_s", ""))
    for g, col in zip(("anguilliform", "sub-carangiform", "carangiform"), ("C0", "C5", "C2")):
        ax.axvline(c["physical"]["lags_rad"][g], color=col, lw=0.8)
    checks = ", ".join(f"{k} {'ok' if v else 'FAIL'}" for k, v in c["checks"].items())
    ax.set_title(f"{c['name']}\n{checks}", fontsize=9)
    ax.axhline(0, color="k", lw=0.5)
    ax.grid(alpha=0.3)
for ax in axes[-1]:
    ax.set_xlabel("shared lag psi (rad)")
for ax in axes[:, 0]:
    ax.set_ylabel("free speed at 1 Hz (cm/s)")
axes[0, 0].legend(fontsize=7)
fig.tight_layout()
fig.savefig(paths.FIGURES / "fig_model_selection_speed_maps.png", dpi=110)

# %%
phys = pd.DataFrame(
    [
        {
            "model": c["name"],
            **{f"v_1Hz {g} (cm/s)": round(v, 1) for g, v in c["physical"]["speed_1hz_cm_s"].items()},
            **{f"St {g}": round(v, 2) for g, v in c["physical"]["strouhal"].items()},
            "jumps at psi (rad)": c["physical"]["jumps_at_rad"],
            "bistable at psi (rad)": c["physical"]["bistable_at_rad"],
        }
        for c in sel["candidates"]
    ]
)
phys.to_csv(paths.FIGURES / "table_model_selection_physical.csv", index=False)
phys

# %% [markdown]
# ## The power model: one Table 1 cell fitted
#
# The servos' idle current is fitted to the sub-carangiform's CoT at 1.0 Hz (Table 1, x100 reading)
# inside the 0.1 - 0.5 A of hobby-servo datasheets. `needed` beyond that range means the paper's
# power cannot be reached with bounded parameters at our speed.

# %%
power = pd.DataFrame(
    [
        {"model": c["name"], **{k: v for k, v in c["power"].items() if k not in ("cell", "bounds")}}
        for c in sel["candidates"]
    ]
)
power.to_csv(paths.FIGURES / "table_model_selection_power.csv", index=False)
power.round(2)

# %% [markdown]
# ## The chosen default

# %%
print(sel["default"]["name"], "-", sel["default"]["reason"])
print("all physical checks passed by the default:", sel["default"]["all_checks_passed"])
print("study time:", {k: round(v) for k, v in sel["timings_s"].items()})

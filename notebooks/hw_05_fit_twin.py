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
# # hw_05 The twin fitted to the rig's own logs (`bcfrepl rig fit`)
#
# A lab that runs hw_01 ... hw_04 on its robot gets MCAP logs; this notebook closes the loop
# from those logs back to the model. Thrust trials at three lags and (quick, full) two
# frequencies are fitted with the model-selection family's declared free parameters and bounds
# (`bcfrepl.rig.fit`: the logged servo angles replayed on the mount, the force's mean and
# tail-beat harmonics compared); free-swimming trials are held out and predicted. Each parameter
# gets a 95 % interval (the fit's parametric bootstrap widened by the factor the fit study calibrated
# on hidden robots whose truth is known: `bcfrepl/rig/fit_calibration.py`); the ones
# the thrust trials cannot pin down are said so. Every held-out log
# is also predicted by the unfitted default, and the report says whether the fit beats it. The
# fitted set is written as a parameter preset. The fit's validation over many hidden robots is
# `bcfrepl rig fit-study` (docs/logs_and_rig.md).
#
# Backend `hardware` with the emulated rig (the default): its load cell and cameras follow a
# MuJoCo simulation of a robot whose parameters are hidden in the emulator, so the fit can be
# checked against them; nothing the fit reads holds them. For the real robot set
# `hardware_config` to its rig TOML, or `logs_dir` to fit logs recorded earlier.

# %% tags=["parameters"]
profile = "quick"
seed = 0
backend = "hardware"  # "hardware": the rig of hardware_config (the emulated one by default); "sim": the twin
hardware_config = ""  # empty: hardware/laptop/EMULATED.toml (every device emulated); the robot: its rig.toml
logs_dir = ""

# %%
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bcfrepl import paths
from bcfrepl.params import load_params
from bcfrepl.rig import experiments as ex
from bcfrepl.rig import fit as F

paths.ensure(paths.FIGURES)
PLAN = {  # thrust frequencies and seconds, free-swim trials, fit budget
    "smoke": {
        "freqs": [1.0],
        "seconds": 4.0,
        "swim": [("sub-carangiform", 1.0)],
        "swim_s": 6.0,
        "search": {"screen": 2, "starts": 1, "max_iter": 1},
        "only": ("fin_span_m", "fin_chord_m", "fin_fluidcoef[0]"),
    },
    "quick": {
        "freqs": [1.0, 1.3],
        "seconds": 10.0,
        "swim": [("sub-carangiform", 1.0), ("carangiform", 1.0), ("anguilliform", 1.3)],
        "swim_s": 8.0,
        "search": {"screen": 16, "starts": 2, "max_iter": 3},
        "only": (),
    },
    "full": {
        "freqs": [1.0, 1.3],
        "seconds": 15.0,
        "swim": [("sub-carangiform", 1.0), ("carangiform", 1.0), ("anguilliform", 1.3), ("sub-carangiform", 1.3)],
        "swim_s": 10.0,
        "search": {"screen": 32, "starts": 3, "max_iter": 4},
        "only": (),
    },
}[profile]
emulated = backend == "hardware" and not hardware_config and not logs_dir
print(
    ex.setup_line(backend, hardware_config, profile, logs_dir).split(",")[0]
    + f", thrust {PLAN['seconds']} s at {PLAN['freqs']} Hz, free {PLAN['swim_s']} s"
)

# %% [markdown]
# ## The trials (or the recorded logs)

# %%
out_dir = paths.BUILD / "rig_logs" / "hw05"
run = dict(
    backend=backend,
    seed=seed,
    logs_dir=logs_dir or None,
    out_dir=out_dir,
    hardware_config=hardware_config,
    progress=False,
)
logs = ex.run_trials("thrust", ex.GAITS3, PLAN["freqs"], PLAN["seconds"], **run)
for g, f in PLAN["swim"]:
    logs += ex.run_trials("swim", [g], [f], PLAN["swim_s"], **run)
print("\n".join(p.name for p in logs))

# %% [markdown]
# ## The fit (thrust logs; free-swimming logs held out)

# %%
rep = F.fit(logs, F.FitConfig(family="ebt", seed=seed, only=PLAN["only"], **PLAN["search"]))
print(F.format_report(rep))
par = pd.DataFrame(rep["parameters"])
par[["key", "lower", "upper", "start", "value", "ci95", "identifiable", "note"]]

# %% [markdown]
# ## Held out: free-swimming speed predicted from the thrust fit

# %%
held = pd.DataFrame([r for r in rep["logs"] if r["held_out"] and "measured_speed_cm_s" in r])
cols = [
    c
    for c in (
        "file",
        "measured_speed_cm_s",
        "predicted_speed_cm_s",
        "speed_rel_error",
        "measured_yaw_rate_deg_s",
        "predicted_yaw_rate_deg_s",
    )
    if c in held
]
held[cols]

# %% [markdown]
# The emulated rig's hidden parameters, read here only to check the fit (nothing the fit reads
# holds them): each fitted parameter against the truth, in units of its bounds.

# %%
check = None
if emulated:
    from hardware.laptop.emulators import HIDDEN_PARAMS

    par["hidden"] = [HIDDEN_PARAMS[k] for k in par["key"]]
    par["error_rel"] = (par["value"] - par["hidden"]) / par["hidden"]
    ident = par[par["identifiable"] == True]  # noqa: E712
    speeds = held["speed_rel_error"].abs() if "speed_rel_error" in held else pd.Series(dtype=float)
    check = {
        "profile": profile,
        "identifiable": list(ident["key"]),
        "max_rel_error_identifiable": float(ident["error_rel"].abs().max()) if len(ident) else None,
        "rel_error": dict(zip(par["key"], par["error_rel"].round(4))),
        "max_speed_rel_error": float(speeds.max()) if len(speeds) else None,
        "speed_rel_error": dict(zip(held["file"], held["speed_rel_error"].round(4))) if len(speeds) else {},
        "speed_cm_s": {
            r["file"]: [r["measured_speed_cm_s"], r["predicted_speed_cm_s"], None]
            for r in rep["logs"]
            if r["held_out"] and "measured_speed_cm_s" in r
        },
        "covered": {
            r["key"]: bool(r["ci95"][0] <= HIDDEN_PARAMS[r["key"]] <= r["ci95"][1])
            for r in rep["parameters"]
            if r["fitted"]
        },
        "ci95": {r["key"]: r["ci95"] for r in rep["parameters"] if r["fitted"]},
        "held_out_vs_default": rep["held_out_vs_default"],
        "verdict": rep["verdict"],
        "rms_fit": rep["rms_fit"],
        "rms_default": rep["rms_default"],
        "noise_floor_N": rep["noise_floor"]["rms_N"],
        "evaluations": rep["evaluations"],
    }
    print(json.dumps(check, indent=1))
    if profile != "smoke":  # the measured block of hardware/README.md (python -m hardware.laptop.measurements)
        from hardware.laptop.measurements import record

        record("fit_check", {**check, "notebook": "hw_05_fit_twin", "trials": [p.name for p in logs]})
par[[c for c in ("key", "start", "value", "hidden", "error_rel", "identifiable") if c in par]]

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
ax = axes[0]
xs = np.arange(len(par))
w = par["upper"] - par["lower"]
fitted = par["fitted"].astype(bool)
ci = np.array([c if isinstance(c, list) else [np.nan, np.nan] for c in par.get("ci95", [None] * len(par))], float)
ax.errorbar(
    xs,
    (par["value"] - par["lower"]) / w,
    yerr=np.nan_to_num(np.abs(np.stack([par["value"] - ci[:, 0], ci[:, 1] - par["value"]]) / w.values)),
    fmt="o",
    label=f"fitted (95 % interval, {rep['interval_method']})",
)
ax.plot(xs, (par["start"] - par["lower"]) / w, "k+", label="start (the default set)")
if "hidden" in par:
    ax.plot(xs, (par["hidden"] - par["lower"]) / w, "rx", label="the emulator's hidden value")
ax.set_xticks(xs, par["key"], rotation=35, ha="right", fontsize=8)
ax.set_ylim(-0.1, 1.1)
ax.set_ylabel("position within the declared bounds")
ax.legend(fontsize=8)
ax = axes[1]
if "measured_speed_cm_s" in held:
    ax.plot(held["measured_speed_cm_s"], held["predicted_speed_cm_s"], "o")
    lim = [0, max(held["measured_speed_cm_s"].max(), held["predicted_speed_cm_s"].max()) * 1.15]
    ax.plot(lim, lim, "k:", lw=1)
    ax.fill_between(lim, [v * 0.9 for v in lim], [v * 1.1 for v in lim], color="0.9", label="within 10 %")
    ax.set_xlabel("measured speed (cm/s, mocap)")
    ax.set_ylabel("predicted by the fitted twin (cm/s)")
    ax.legend(fontsize=8)
ax.set_title("held-out free-swimming trials")
fig.tight_layout()
fig.savefig(paths.FIGURES / "hw05_fit_twin.png", dpi=120)

# %% [markdown]
# ## The preset
#
# `bcfrepl rig fit LOGS... --out NAME` writes `data/params/fitted/NAME.json`, which every command
# loads with `--params NAME`; here it goes to `build/` and is loaded by path.

# %%
preset = F.write_preset(rep, str(paths.BUILD / "hw05_fitted.json"))
p = load_params(preset)
print(preset, p.name, {k: getattr(p, k) for k in ("fin_span_m", "fin_chord_m", "big_head_mass_kg")})

"""The paper's numbers beside ours: the held-out table of the calibration and the replication table.

``PAPER`` holds every quantitative claim the suite compares (FACTS.md's table, from Sec.
5.1 - 6.3, Fig. 4, Table 1). :func:`study` computes our value of each for one parameter
set: the three gaits are the shared lags where the mount force equals the training
targets (what a TRPO policy with one shared lag must find; ``bcfrepl.mapping.shared_lag_root``),
evaluated at 0.7 - 1.6 Hz with their set point held (Sec. 6), with the turning offsets of
Sec. 6.2, and mirrored (a head-ward wave, small head) for the backward mode of Sec. 6.3.
:func:`held_out_table` lays several parameter sets side by side, marking what was fitted.

Readings decided here (and in the README):
- "wavelength" of Sec. 5: the fin-track wavelength is compared; the body wavelength is
  shown beside it.
- Table 1's "x10^2 J/m": the values are read as x100 (67 - 129 J/m), with the text's x1
  reading kept in a column (FACTS.md).
- The backward gait (Sec. 6.3: "a negative target for the desired force", small head): the
  negative shared lag (a tail-to-head wave) whose F_a signed by the mean thrust equals
  F_d = -1.0 N (the paper gives no value; the same rule as the rig's named backward gait,
  ``bcfrepl.rig.named_gaits``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .gaits import EvalConfig, Gait, evaluate
from .mapping import PAPER_TARGETS_N, shared_lag_root
from .params import load_params

GAITS = ("anguilliform", "sub-carangiform", "carangiform")
FREQS_HZ = (0.7, 1.0, 1.3, 1.6)
TURN_OFFSETS_RAD = (0.0, 0.3, 0.3, 0.3)
BACKWARD_TARGET_N = -1.0

PAPER = {
    "sim_track_wavelength_cm": {"anguilliform": 12.2, "sub-carangiform": 24.5, "carangiform": 38.0},
    "sim_ratio_ang_sub": 0.5,
    "sim_ratio_sub_car": 0.6,
    "hw_track_wavelength_cm": {"anguilliform": 13.0, "sub-carangiform": 24.0, "carangiform": 40.0},
    "hw_ratio_ang_sub": 0.54,
    "hw_ratio_sub_car": 0.6,
    "hw_mean_combined_force_N": {"anguilliform": 1.7, "sub-carangiform": 2.9, "carangiform": 4.1},
    "hw_mean_thrust_ang_N": 0.4,
    "speed_range_cm_s": {"anguilliform": (12.0, 17.0), "sub-carangiform": (22.5, 36.0), "carangiform": (30.0, 45.0)},
    "cot_x100_J_per_m": {
        "anguilliform": (1.29, 1.16, 1.17, 1.23),
        "sub-carangiform": (0.88, 0.73, 0.71, 0.67),
        "carangiform": (1.15, 0.85, 0.82, 0.77),
    },
    "turn_max_deg_s": {"anguilliform": 25.0, "sub-carangiform": 57.0, "carangiform": 45.0},
    "cotu_x100_J_per_rad": {
        "anguilliform": (0.61, 0.58, 0.53, 0.96),
        "sub-carangiform": (0.32, 0.30, 0.28, 0.32),
        "carangiform": (0.51, 0.47, 0.44, 0.46),
    },
    "backward_speed_cm_s": 8.0,
}


def gait_lags(params=None, config: EvalConfig = EvalConfig()) -> dict:
    """Shared lag reaching each training target on the mount (1 Hz, U = 0.3 rad)."""
    out = {}
    for name in GAITS:
        r = shared_lag_root(PAPER_TARGETS_N[name], params, config=config)
        out[name] = r
    return out


def study(params=None, config: EvalConfig = EvalConfig(), progress: bool = False) -> dict:
    """Every compared quantity for one parameter set (see module doc). Returns a dict with the
    gait lags, the per-gait/per-frequency results and the derived numbers."""
    p = load_params(params)
    lags = gait_lags(p, config)
    psi = {g: (r["psi_rad"] if r["reached"] else r["closest_psi_rad"]) for g, r in lags.items()}
    straight = [Gait.make(psi[g], f) for g in GAITS for f in FREQS_HZ]
    turning = [Gait.make(psi[g], f, offsets=TURN_OFFSETS_RAD) for g in GAITS for f in FREQS_HZ]
    back = shared_lag_root(BACKWARD_TARGET_N, p, head="small", lo=-2.0, hi=0.0, config=config)
    psi_back = back["psi_rad"] if back["reached"] else back["closest_psi_rad"]
    backward = [Gait.make(psi_back, 1.0, head="small")]
    from .calibrate import FITTED_TARGETS

    posture = evaluate([Gait.make(psi_q) for _, psi_q, _ in FITTED_TARGETS], p, config, swim=False)
    res = evaluate(straight + turning + backward, p, config, progress=progress)
    n = len(FREQS_HZ)
    by = {}
    for i, g in enumerate(GAITS):
        by[g] = {
            "straight": res[i * n : (i + 1) * n],
            "turning": res[len(straight) + i * n : len(straight) + (i + 1) * n],
        }
    one_hz = {g: by[g]["straight"][FREQS_HZ.index(1.0)] for g in GAITS}
    out = {
        "params": p.name,
        "digest": p.digest(),
        "lags": lags,
        "psi_rad": psi,
        "by_gait": by,
        "backward": res[-1],
        "backward_lag": back,
        "one_hz": one_hz,
        "posture": {name: (psi_q, r["mean_force_N"]) for (name, psi_q, _), r in zip(FITTED_TARGETS, posture)},
    }
    return out


def _fmt_range(vals):
    return f"{min(vals):.1f} - {max(vals):.1f}"


def rows_for(s: dict) -> list[dict]:
    """Flat rows (quantity, gait, value) of one study."""
    rows = []
    for g in GAITS:
        psi_q, fa = s["posture"][g]
        rows.append(
            {
                "quantity": "F_a at the paper's posture lag (N), 1 Hz",
                "gait": g,
                "paper": PAPER_TARGETS_N[g],
                "value": fa,
                "kind": "fitted",
                "note": f"psi_q = {psi_q:.3f} rad (Sec. 5.1 wave fraction)",
            }
        )
    for g in GAITS:
        lag = s["lags"][g]
        rows.append(
            {
                "quantity": "shared lag with F_a = F_d (rad)",
                "gait": g,
                "paper": s["posture"][g][0],
                "value": s["psi_rad"][g],
                "kind": "derived",
                "note": "paper: the posture lag"
                + ("" if lag["reached"] else f"; F_d unreachable, closest F_a {lag['closest_force_N']:.2f} N"),
            }
        )
    for g in GAITS:
        rows.append(
            {
                "quantity": "sim fin-track wavelength (cm), 1 Hz",
                "gait": g,
                "paper": PAPER["sim_track_wavelength_cm"][g],
                "value": s["one_hz"][g]["track_wavelength_cm"],
                "kind": "held out",
                "note": f"body wavelength {s['one_hz'][g]['body_wavelength_cm']:.1f} cm",
            }
        )
    tw = {g: s["one_hz"][g]["track_wavelength_cm"] for g in GAITS}
    rows.append(
        {
            "quantity": "track wavelength ratio ang/sub",
            "gait": "-",
            "paper": PAPER["sim_ratio_ang_sub"],
            "value": tw["anguilliform"] / tw["sub-carangiform"],
            "kind": "held out",
            "note": "",
        }
    )
    rows.append(
        {
            "quantity": "track wavelength ratio sub/car",
            "gait": "-",
            "paper": PAPER["sim_ratio_sub_car"],
            "value": tw["sub-carangiform"] / tw["carangiform"],
            "kind": "held out",
            "note": "",
        }
    )
    rows.append(
        {
            "quantity": "rig track wavelength ratio ang/sub",
            "gait": "-",
            "paper": PAPER["hw_ratio_ang_sub"],
            "value": tw["anguilliform"] / tw["sub-carangiform"],
            "kind": "held out",
            "note": "hardware fin tracks (Sec. 5.2) against the simulated ones",
        }
    )
    rows.append(
        {
            "quantity": "rig track wavelength ratio sub/car",
            "gait": "-",
            "paper": PAPER["hw_ratio_sub_car"],
            "value": tw["sub-carangiform"] / tw["carangiform"],
            "kind": "held out",
            "note": "hardware fin tracks (Sec. 5.2) against the simulated ones",
        }
    )
    for g in GAITS:
        rows.append(
            {
                "quantity": "combined force F_c on the rig (N)",
                "gait": g,
                "paper": PAPER["hw_mean_combined_force_N"][g],
                "value": s["one_hz"][g]["mean_force_N"],
                "kind": "held out",
                "note": "hardware; sim mount",
            }
        )
    rows.append(
        {
            "quantity": "mean thrust Fx on the mount (N), Fig. 4",
            "gait": "anguilliform",
            "paper": PAPER["hw_mean_thrust_ang_N"],
            "value": s["one_hz"]["anguilliform"]["mean_thrust_N"],
            "kind": "held out",
            "note": "hardware",
        }
    )
    for g in GAITS:
        speeds = [r["speed_cm_s"] for r in s["by_gait"][g]["straight"]]
        lo, hi = PAPER["speed_range_cm_s"][g]
        rows.append(
            {
                "quantity": "speed over 0.7 - 1.6 Hz (cm/s), min",
                "gait": g,
                "paper": lo,
                "value": min(speeds),
                "kind": "held out",
                "note": "speeds " + ", ".join(f"{v:.1f}" for v in speeds),
            }
        )
        rows.append(
            {
                "quantity": "speed over 0.7 - 1.6 Hz (cm/s), max",
                "gait": g,
                "paper": hi,
                "value": max(speeds),
                "kind": "held out",
                "note": "",
            }
        )
    for g in GAITS:
        for f, r, pv in zip(FREQS_HZ, s["by_gait"][g]["straight"], PAPER["cot_x100_J_per_m"][g]):
            rows.append(
                {
                    "quantity": f"CoT (J/m) at {f} Hz",
                    "gait": g,
                    "paper": pv * 100,
                    "value": r["cot_J_per_m"],
                    "kind": "held out",
                    "note": f"text's x1 reading: {pv} J/m",
                }
            )
    for g in GAITS:
        rates = [abs(r["yaw_rate_deg_s"]) for r in s["by_gait"][g]["turning"]]
        rows.append(
            {
                "quantity": "max turning rate (deg/s), D = [0,.3,.3,.3]",
                "gait": g,
                "paper": PAPER["turn_max_deg_s"][g],
                "value": max(rates),
                "kind": "held out",
                "note": "rates " + ", ".join(f"{v:.1f}" for v in rates),
            }
        )
    for g in GAITS:
        for f, r, pv in zip(FREQS_HZ, s["by_gait"][g]["turning"], PAPER["cotu_x100_J_per_rad"][g]):
            rows.append(
                {
                    "quantity": f"CoTu (J/rad) at {f} Hz",
                    "gait": g,
                    "paper": pv * 100,
                    "value": r["cotu_J_per_rad"],
                    "kind": "held out",
                    "note": f"x1 reading: {pv} J/rad",
                }
            )
    rows.append(
        {
            "quantity": "backward speed (cm/s), small head",
            "gait": "backward",
            "paper": PAPER["backward_speed_cm_s"],
            "value": -s["backward"]["speed_cm_s"],
            "kind": "held out",
            "note": f"psi = {s['backward']['psi_rad'][0]:.3f} rad, F_d = {BACKWARD_TARGET_N} N",
        }
    )
    return rows


def held_out_table(studies: dict) -> pd.DataFrame:
    """Side by side: quantity, gait, paper, one value column per study, residual of the last, kind."""
    frames = []
    for name, s in studies.items():
        df = pd.DataFrame(rows_for(s))
        frames.append(df.rename(columns={"value": name, "note": f"note ({name})"}))
    out = frames[0]
    for f in frames[1:]:
        out = out.merge(f, on=["quantity", "gait", "paper", "kind"], how="left", sort=False)
    last = list(studies)[-1]
    out["rel_residual"] = (out[last] - out["paper"]) / out["paper"].abs()
    cols = (
        ["quantity", "gait", "paper"]
        + list(studies)
        + ["rel_residual", "kind"]
        + [c for c in out if c.startswith("note")]
    )
    return out[cols]


# --- the replication table (notebook 07) ------------------------------------------------


def selected_models() -> dict:
    """The model-selection study's pick per fluid model family (bcfrepl.select: the family's
    candidate by the same rule that chooses the default), by preset name; {} before the study."""
    from .params import SELECTION_FILE

    if not SELECTION_FILE.exists():
        return {}
    import json

    from .select import choose_default

    sel = json.loads(SELECTION_FILE.read_text())
    out = {}
    for fam in sel["config"]["families"]:
        cands = [c for c in sel["candidates"] if c["family"] == fam]
        if cands:
            name = choose_default([{k: c[k] for k in ("name", "checks", "validation")} for c in cands])["name"]
            out[name] = load_params(name)
    return out


def default_model() -> str:
    """The column name of the default model in :func:`models` (the preset ``default`` stands for)."""
    from .params import default_name

    return default_name()


def models(include_uncalibrated: bool = False) -> dict:
    """Parameter sets compared in the results notebooks, by preset name: the model-selection
    study's pick per fluid model family (the default among them), or, before that study, the
    two-coefficient quasi-steady calibration."""
    out = {}
    if include_uncalibrated:
        out["uncalibrated"] = load_params("uncalibrated")
    sel = selected_models()
    if default_model() not in sel:
        sel = {default_model(): load_params(default_model()), **sel}
    out.update(sel)
    return out


def verdict(paper: float, ours: float, tol: float = 0.2) -> str:
    """'reproduced' within tol (relative), 'partly' within 2 tol or same sign and order of
    magnitude, 'not' otherwise (a sign change is always 'not')."""
    if ours is None or not np.isfinite(ours) or not np.isfinite(paper):
        return "not"
    if np.sign(ours) != np.sign(paper):
        return "not"
    r = abs(ours - paper) / abs(paper)
    if r <= tol:
        return "reproduced"
    if r <= 2 * tol or 0.5 <= abs(ours / paper) <= 2.0:
        return "partly"
    return "not"


def _list(vals, fmt="{:.1f}"):
    return " / ".join(fmt.format(v) for v in vals)


def _facts(s: dict) -> dict:
    """The numbers of one study that explain its verdicts, as short phrases (computed, never typed)."""
    v1 = [s["one_hz"][g]["speed_cm_s"] for g in GAITS]
    lags = [s["psi_rad"][g] for g in GAITS]
    unreached = [g for g in GAITS if not s["lags"][g]["reached"]]
    power = [r["power_W"] for g in GAITS for r in s["by_gait"][g]["straight"]]
    rates = [max(abs(r["yaw_rate_deg_s"]) for r in s["by_gait"][g]["turning"]) for g in GAITS]
    swim = f"trained lags {_list(lags, '{:.2f}')} rad swim {_list(v1)} cm/s at 1 Hz"
    return {  # most specific key first: a row takes the first key its quantity contains
        "backward": f"backward lag {s['backward']['psi_rad'][0]:.2f} rad swims {-s['backward']['speed_cm_s']:.1f} cm/s",
        "CoTu": f"power model draws {min(power):.1f} - {max(power):.1f} W; max turning rates {_list(rates)} deg/s",
        "CoT": f"power model draws {min(power):.1f} - {max(power):.1f} W; speeds at 1 Hz {_list(v1)} cm/s",
        "turning": f"max turning rates {_list(rates)} deg/s",
        "mean thrust Fx": f"mean mount thrust {s['one_hz']['anguilliform']['mean_thrust_N']:.2f} N (anguilliform)",
        "F_a at the paper's posture": "F_a at the posture lags "
        + _list([s["posture"][g][1] for g in GAITS], "{:.2f}")
        + " N",
        "shared lag": f"trained lags {_list(lags, '{:.2f}')} rad"
        + (f" ({', '.join(unreached)}: F_d out of reach)" if unreached else ""),
        "fin-track wavelength": swim,
        "ratio": swim,
        "speed": swim,
    }


def why_column(t: pd.DataFrame, studies: dict) -> list[str]:
    """The "why" of each row: for every model whose verdict is not 'reproduced', the numbers of its
    study behind that quantity (:func:`_facts`); by-construction rows say so."""
    facts = {n: _facts(s) for n, s in studies.items()}
    out = []
    for _, row in t.iterrows():
        q = row["quantity"]
        if q.startswith("combined force"):
            out.append("by construction: each trained gait meets its F_d on the mount")
            continue
        parts = []
        for n in studies:
            if row[f"verdict ({n})"] == "reproduced":
                continue
            key = next((k for k in facts[n] if k in q), None)
            if key is not None:
                parts.append(f"{n}: {facts[n][key]}")
        out.append("; ".join(parts))
    return out


def claim_set_of(quantity: str, kind: str, gait: str) -> str:
    """:func:`bcfrepl.select.claim_set`, plus the Table 1 cell the power model is fitted to."""
    from .select import POWER_FIT_CELL, claim_set

    if quantity == f"CoT (J/m) at {POWER_FIT_CELL[1]} Hz" and gait == POWER_FIT_CELL[0]:
        return "fitted"
    return claim_set(quantity, kind)


def replication_table(studies: dict, tol: float = 0.2) -> pd.DataFrame:
    """One row per quantitative claim: paper, ours per model, verdict per model, its set
    (fitted / derived / by construction / validation / test), why."""
    t = held_out_table(studies)
    names = list(studies)
    for n in names:
        t[f"verdict ({n})"] = [verdict(p, v, tol) for p, v in zip(t["paper"], t[n])]
    t["set"] = [claim_set_of(q, k, g) for q, k, g in zip(t["quantity"], t["kind"], t["gait"])]
    from .select import ABSORBED, fit_set_of

    own = []  # a model fitted to a held-out claim's paper number counts that claim as fitted
    for n in names:
        absorbed = set(ABSORBED.get(fit_set_of(n), ()))
        if absorbed:
            t[f"set ({n})"] = [
                "fitted" if (q, g) in absorbed else s for q, g, s in zip(t["quantity"], t["gait"], t["set"])
            ]
            own.append(f"set ({n})")
    t["why (where known)"] = why_column(t, studies)
    cols = (
        ["quantity", "gait", "paper"]
        + names
        + [f"verdict ({n})" for n in names]
        + ["kind", "set", *own, "why (where known)"]
    )
    return t[cols]


def profile_config(profile: str) -> EvalConfig:
    """Trial lengths per notebook profile: smoke is a plumbing check, quick and full the real thing."""
    if profile == "smoke":
        return EvalConfig(mount_cycles=2, swim_cycles=6, swim_window_cycles=2)
    return EvalConfig()


def cached_study(params, profile: str = "quick") -> dict:
    """:func:`study` through the input-hash cache (parameters, profile, code)."""
    from .cache import cached

    p = load_params(params)
    cfg = profile_config(profile)
    return cached(
        "replication_study", {"params": p.digest(), "config": repr(cfg)}, lambda: study(p, cfg), verbose=False
    )


GAIT_COLORS = {"anguilliform": "C0", "sub-carangiform": "C5", "carangiform": "C2"}  # blue, brown, green (Fig. 8)


def results_context(profile: str = "quick", include_uncalibrated: bool = False):
    """What every results notebook starts from: (trial config, models, their studies), cached."""
    cfg = profile_config(profile)
    ms = models(include_uncalibrated)
    return cfg, ms, {name: cached_study(p, profile) for name, p in ms.items()}

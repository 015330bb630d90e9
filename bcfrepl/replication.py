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

from . import paper
from .analysis import energetics as en
from .claims import (
    CLAIMS,
    FITTED_TARGETS,
    RELATION_TOLERANCE,
    RELATIONS,
    choose_default,
    claim_set,
    fit_set_of,
    model_set,
    quantities,
    quantity_verdict,  # noqa: F401  (one rule for a quantity's verdict)
    relations_held,
)
from .gaits import EvalConfig, Gait, evaluate
from .mapping import shared_lag_root
from .params import RobotParams

PAPER_TARGETS_N = paper.FORCE_TARGETS_N

GAITS = paper.GAITS
FREQS_HZ = paper.FREQS_HZ
TURN_OFFSETS_RAD = paper.TURN_OFFSETS_RAD
BACKWARD_TARGET_N = -1.0  #: our reading: the paper gives no value for the backward gait's F_d

#: the paper's numbers by the keys the tables and notebooks use (all from :mod:`bcfrepl.paper`)
PAPER = {
    "sim_track_wavelength_cm": paper.SIM_TRACK_WAVELENGTH_CM,
    "sim_ratio_ang_sub": paper.SIM_RATIO_ANG_SUB,
    "sim_ratio_sub_car": paper.SIM_RATIO_SUB_CAR,
    "hw_track_wavelength_cm": paper.HW_TRACK_WAVELENGTH_CM,
    "hw_ratio_ang_sub": paper.HW_RATIO_ANG_SUB,
    "hw_ratio_sub_car": paper.HW_RATIO_SUB_CAR,
    "hw_mean_combined_force_N": paper.HW_MEAN_COMBINED_FORCE_N,
    "hw_mean_thrust_ang_N": paper.HW_MEAN_THRUST_ANG_N,
    "speed_range_cm_s": paper.SPEED_RANGE_CM_S,
    "cot_x100_J_per_m": paper.TABLE1_COT_PRINTED,
    "turn_max_deg_s": paper.TURN_MAX_DEG_S,
    "turn_sub_peak_freq_hz": paper.TURN_SUB_PEAK_FREQ_HZ,
    "turn_car_range_deg_s": paper.TURN_CAR_RANGE_DEG_S,
    "cotu_x100_J_per_rad": paper.TABLE1_COTU_PRINTED,
    "backward_speed_cm_s": paper.BACKWARD_SPEED_CM_S,
}


def gait_lags(params: RobotParams, config: EvalConfig = EvalConfig()) -> dict:
    """Shared lag reaching each training target on the mount (1 Hz, U = 0.3 rad)."""
    out = {}
    for name in GAITS:
        r = shared_lag_root(PAPER_TARGETS_N[name], params, config=config)
        out[name] = r
    return out


def study(params: RobotParams, config: EvalConfig = EvalConfig(), progress: bool = False) -> dict:
    """Every compared quantity for one parameter set (see module doc). Returns a dict with the
    gait lags, the per-gait/per-frequency results and the derived numbers."""
    p = params
    lags = gait_lags(p, config)
    psi = {g: (r["psi_rad"] if r["reached"] else r["closest_psi_rad"]) for g, r in lags.items()}
    straight = [Gait.make(psi[g], f) for g in GAITS for f in FREQS_HZ]
    turning = [Gait.make(psi[g], f, offsets=TURN_OFFSETS_RAD) for g in GAITS for f in FREQS_HZ]
    back = shared_lag_root(BACKWARD_TARGET_N, p, head="small", lo=-2.0, hi=0.0, config=config)
    psi_back = back["psi_rad"] if back["reached"] else back["closest_psi_rad"]
    backward = [Gait.make(psi_back, 1.0, head="small")]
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
        "constant_power_W": en.constant_power_W(p),  # of every power sample: electronics and servo idle
        "lags": lags,
        "psi_rad": psi,
        "by_gait": by,
        "backward": res[-1],
        "backward_lag": back,
        "one_hz": one_hz,
        "posture": {name: (psi_q, r["mean_force_N"]) for (name, psi_q, _), r in zip(FITTED_TARGETS, posture)},
    }
    return out


#: the model-independent columns of a claim row beside its numbers (see :func:`rows_for`)
CLAIM_COLUMNS = ("id", "section", "reads", "paper measured", "also compared with")
#: the columns a row carries per model (its own set and quantity under its fit and relations)
MODEL_COLUMNS = ("value", "note", "set", "quantity group")


def rows_for(s: dict, fit_set: str | None = None) -> list[dict]:
    """Flat rows of one study, one per claim of the registry (:data:`bcfrepl.claims.CLAIMS`, in
    its order): the claim's ``id``, its label (``quantity``), gait, the paper's value, ours, kind, a
    computed note, and for the model whose study this is (its ``fit_set``, :func:`bcfrepl.claims.fit_set_of`;
    the relations its study makes exact, :func:`bcfrepl.claims.relations_held`):

    - ``set``: the claim's declared set, or ``fitted`` where this model's fit used it up
      (:func:`bcfrepl.claims.used_up`);
    - ``quantity group``: the independent quantity of a held-out claim (:func:`bcfrepl.claims.quantities`);
    - ``section``, ``reads`` (its observables), ``paper measured`` (the paper's simulation or its
      robot) and ``also compared with`` (a number the paper measured a second time, shown beside).
    """
    held = relations_held(s)
    q = quantities(fit_set, held)
    return [
        {
            "id": c.id,
            "quantity": c.label,
            "gait": c.gait,
            "paper": c.paper_value(),
            "value": float(c.read(s)),
            "kind": c.kind,
            "note": c.note(s) if c.note else "",
            "set": model_set(c.id, fit_set, held),
            "quantity group": q.get(c.id, ""),
            "section": c.section,
            "reads": "; ".join(o.key() for o in c.reads),
            "paper measured": c.paper_measured,
            "also compared with": c.also,
        }
        for c in CLAIMS
    ]


def held_out_table(studies: dict) -> pd.DataFrame:
    """Side by side, one row per claim: id, label, gait, paper, one value column per study, the
    residual of the last, kind, and per study its note, ``set (<name>)`` and ``quantity (<name>)``
    (each study's own fit set from its name, :func:`bcfrepl.claims.fit_set_of`)."""
    base = ["id", "quantity", "gait", "paper", "kind", *CLAIM_COLUMNS[1:]]
    out = None
    for name, s in studies.items():
        df = pd.DataFrame(rows_for(s, fit_set_of(name))).rename(
            columns={
                "value": name,
                "note": f"note ({name})",
                "set": f"set ({name})",
                "quantity group": f"quantity ({name})",
            }
        )
        out = df if out is None else out.merge(df, on=base, how="left", sort=False)
    names = list(studies)
    last = names[-1]
    out["rel_residual"] = (out[last] - out["paper"]) / out["paper"].abs()
    cols = (
        ["quantity", "gait", "paper"]
        + names
        + ["rel_residual", "kind", *CLAIM_COLUMNS]
        + [f"set ({n})" for n in names]
        + [f"quantity ({n})" for n in names]
        + [f"note ({n})" for n in names]
    )
    return out[cols]


# --- the replication table (notebook 07) ------------------------------------------------


def selected_models() -> list[str]:
    """The model-selection study's pick per fluid model family (its stored result, ``make
    calibrate``: the family's candidate by the same rule that chooses the default,
    :func:`bcfrepl.claims.choose_default`), as preset names; [] before the study."""
    from .params import SELECTION_FILE

    if not SELECTION_FILE.exists():
        return []
    import json

    sel = json.loads(SELECTION_FILE.read_text())
    out = []
    for fam in sel["config"]["families"]:
        cands = [c for c in sel["candidates"] if c["family"] == fam]
        if cands:
            out.append(choose_default([{k: c[k] for k in ("name", "checks", "validation")} for c in cands])["name"])
    return out


def default_model() -> str:
    """The column name of the default model in :func:`model_names` (the preset ``default`` stands for)."""
    from .params import default_name

    return default_name()


def model_names(include_uncalibrated: bool = False) -> list[str]:
    """The preset names of the parameter sets compared in the results notebooks: the model-selection
    study's pick per fluid model family (the default among them), or, before that study, the
    two-coefficient quasi-steady calibration. The notebook resolves them (``load_params``) and
    passes the sets to :func:`results_context`."""
    sel = selected_models()
    if default_model() not in sel:
        sel = [default_model(), *sel]
    return ["uncalibrated", *(n for n in sel if n != "uncalibrated")] if include_uncalibrated else sel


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


def _candidate(name: str) -> dict | None:
    """The stored model-selection candidate of a preset name (fit, bounds, power fit), with its
    family's paper-simulation result under ``paper_sim`` where there is one; None for other sets."""
    from .params import SELECTION_FILE

    if not SELECTION_FILE.exists():
        return None
    import json

    sel = json.loads(SELECTION_FILE.read_text())
    c = next((c for c in sel["candidates"] if c["name"] == name), None)
    if c is not None:
        c = {**c, "paper_sim": ((sel.get("paper_sim") or {}).get("families") or {}).get(c["family"])}
    return c


def _facts(s: dict, name: str = "") -> dict:
    """The numbers of one study that explain its verdicts, as short phrases (computed, never typed):
    the measured cause first where one is known (the speed's growth with frequency against the
    paper's, a fitted parameter on its bound, what the fit could reach), then our numbers."""
    v1 = [s["one_hz"][g]["speed_cm_s"] for g in GAITS]
    lags = [s["psi_rad"][g] for g in GAITS]
    unreached = [g for g in GAITS if not s["lags"][g]["reached"]]
    power = [r["power_W"] for g in GAITS for r in s["by_gait"][g]["straight"]]
    rates = [max(abs(r["yaw_rate_deg_s"]) for r in s["by_gait"][g]["turning"]) for g in GAITS]
    swim = f"trained lags {_list(lags, '{:.2f}')} rad swim {_list(v1)} cm/s at 1 Hz"
    held = relations_held(s)
    prop = [g for g in GAITS if held[f"speed proportional to f, {g}"]]
    growth = []
    for g, (f_lo, f_hi) in paper.SPEED_RANGE_FREQS_HZ.items():  # only where the paper gives the frequencies
        st = s["by_gait"][g]["straight"]
        ours = st[FREQS_HZ.index(f_hi)]["speed_cm_s"] / st[FREQS_HZ.index(f_lo)]["speed_cm_s"]
        lo, hi = paper.SPEED_RANGE_CM_S[g]
        growth.append(
            f"the {g}'s speed grows x{ours:.2f} from {f_lo:g} to {f_hi:g} Hz (the frequency ratio is "
            f"x{f_hi / f_lo:.2f}) against the paper's x{hi / lo:.2f}"
        )
    speed = (
        "; ".join(growth)
        + (
            f"; speed is proportional to f within {RELATION_TOLERANCE:.0%} for the {', '.join(prop)} (at fixed "
            "kinematics the model's speed scales with f, the paper's robot's much less: a speed- or "
            "frequency-dependent loss the model lacks; notebook 06_4)"
            if prop
            else ""
        )
        + f"; {swim}"
    )
    c_W = s.get("constant_power_W")  # a study cached before it was recorded has none
    const = (
        ""
        if c_W is None
        else f", {c_W:.1f} W of it constant (electronics and servo idle: {c_W / max(power):.0%} - "
        f"{c_W / min(power):.0%} of the draw)"
    )
    cand = _candidate(name) if name else None
    pw_cause = ""
    fit_cause = ""
    sim_cause = ""
    if cand is not None:
        pw = cand["power"]
        if pw["at_bound"]:
            pw_cause = (
                f"the fitted servo idle current sits on its bound ({pw['fitted']:.2f} A; the fitted Table 1 cell "
                f"needs {pw['needed']:.2f} A); "
            )
        fit_cause = (
            f"its fit reaches force residual {cand['fit']['force_residual']:.0%}, speed residual "
            f"{cand['fit']['speed_residual']:.0%}"
            + (f", on a bound: {', '.join(cand['at_bound'])}" if cand["at_bound"] else "")
            + "; "
        )
        ps = cand.get("paper_sim")
        if ps is not None:
            v = ps["verdict"]
            worst = max(
                paper.GAITS,
                key=lambda g: abs(v["its_speeds_cm_s"][g] - paper.sim_speed_1hz_cm_s(g)) / paper.sim_speed_1hz_cm_s(g),
            )
            over = ps.get("over_seeds")  # the verdict over the seeds, where the stage searched several
            said = (
                f"{over['verdict']} over {len(over['per_seed'])} seeds"
                if over
                else f"{v['verdict']} within the bounds (one seed)"
            )
            sim_cause = (
                f"its family's search for the paper's simulation (forces and all three fin tracks): "
                f"{said}, the best set's worst claim {v['best_max_claim_error']:.0%} off "
                f"(its farthest speed: the {worst} at {v['its_speeds_cm_s'][worst]:.1f} cm/s, 1 Hz); "
            )
    return {  # most specific key first: a row takes the first key its id starts with
        "backward": f"backward lag {s['backward']['psi_rad'][0]:.2f} rad swims {-s['backward']['speed_cm_s']:.1f} cm/s",
        "cotu": pw_cause
        + f"power model draws {min(power):.1f} - {max(power):.1f} W{const}; max turning rates {_list(rates)} deg/s",
        "cot": pw_cause
        + f"power model draws {min(power):.1f} - {max(power):.1f} W{const}; speeds at 1 Hz {_list(v1)} cm/s",
        "turn": f"max turning rates {_list(rates)} deg/s",
        "rig-thrust": f"mean mount thrust {s['one_hz']['anguilliform']['mean_thrust_N']:.2f} N (anguilliform)",
        "posture-force": fit_cause
        + "F_a at the posture lags "
        + _list([s["posture"][g][1] for g in GAITS], "{:.2f}")
        + " N",
        "trained-lag": f"trained lags {_list(lags, '{:.2f}')} rad"
        + (f" ({', '.join(unreached)}: F_d out of reach)" if unreached else ""),
        "sim-": sim_cause + fit_cause + swim,
        "speed": speed,
    }


def why_column(t: pd.DataFrame, studies: dict) -> list[str]:
    """The "why" of each row, said once per cause: for every model whose verdict is not
    'reproduced', the cause behind that claim (:func:`_facts`, keyed on the claim's id) in full
    at the first row it explains, marked ``[cause <key>]``; the later rows it explains point to
    it (``[cause <key>] (as <first id>)``); by-construction rows say so."""
    facts = {n: _facts(s, n) for n, s in studies.items()}
    first: dict = {}
    out = []
    for _, row in t.iterrows():
        cid = row["id"]
        if row["set"] == "by construction":
            out.append("by construction: each trained gait meets its F_d on the mount")
            continue
        parts = []
        for n in studies:
            if row[f"verdict ({n})"] == "reproduced":
                continue
            key = next((k for k in facts[n] if cid.startswith(k)), None)
            if key is None:
                continue
            tag = f"[cause {key.rstrip('-')}]"
            if (n, key) in first:
                parts.append(f"{n}: {tag} (as {first[(n, key)]})")
            else:
                first[(n, key)] = cid
                parts.append(f"{n}: {tag} {facts[n][key]}")
        out.append("; ".join(parts))
    return out


def relations_table(studies: dict) -> pd.DataFrame:
    """Which declared relations (:data:`bcfrepl.claims.RELATIONS`) hold in each model's study."""
    held = {n: relations_held(s) for n, s in studies.items()}
    return pd.DataFrame(
        [
            {"relation": r, "what it says": RELATIONS[r], **{n: "holds" if held[n][r] else "does not" for n in studies}}
            for r in RELATIONS
        ]
    )


def replication_table(studies: dict, tol: float = 0.2) -> pd.DataFrame:
    """One row per claim of the registry: paper, ours per model, verdict per model, its declared
    set (fitted / derived / by construction / validation / test) and each model's own set and
    quantity (:func:`held_out_table`), why (said once per cause, :func:`why_column`)."""
    t = held_out_table(studies)
    names = list(studies)
    for n in names:
        t[f"verdict ({n})"] = [verdict(p, v, tol) for p, v in zip(t["paper"], t[n])]
    t["set"] = [claim_set(i) for i in t["id"]]
    t["why (where known)"] = why_column(t, studies)
    cols = (
        ["quantity", "gait", "paper"]
        + names
        + [f"verdict ({n})" for n in names]
        + ["kind", "set"]
        + [f"set ({n})" for n in names]
        + [f"quantity ({n})" for n in names]
        + [*CLAIM_COLUMNS, "why (where known)"]
    )
    return t[cols]


def profile_config(profile: str) -> EvalConfig:
    """Trial lengths per notebook profile: smoke is a plumbing check, quick and full the real thing."""
    if profile == "smoke":
        return EvalConfig(mount_cycles=2, swim_cycles=6, swim_window_cycles=2)
    return EvalConfig()


def cached_study(params: RobotParams, profile: str = "quick") -> dict:
    """:func:`study` through the input-hash cache (parameters, profile, code)."""
    from .cache import cached

    p = params
    cfg = profile_config(profile)
    return cached(
        "replication_study", {"params": p.digest(), "config": repr(cfg)}, lambda: study(p, cfg), verbose=False
    )


GAIT_COLORS = {"anguilliform": "C0", "sub-carangiform": "C5", "carangiform": "C2"}  # blue, brown, green (Fig. 8)


def results_context(sets: list[RobotParams], profile: str = "quick"):
    """What every results notebook starts from, for the sets it resolved (:func:`model_names`):
    (trial config, the sets by name, their studies), cached."""
    cfg = profile_config(profile)
    ms = {p.name: p for p in sets}
    return cfg, ms, {name: cached_study(p, profile) for name, p in ms.items()}

"""The model-selection study's power model: the servos' idle current fitted to one Table 1 cell.

The idle draw adds a constant to every power sample, so the fit is closed-form (:func:`fit_power`)
and a study's power, CoT and CoTu follow from a change of it without new simulations
(:func:`with_constant_power`, tested equal to re-simulating).
"""

from __future__ import annotations

from .. import paper
from ..analysis.energetics import constant_power_W
from ..claims import POWER_FIT_CELL
from ..params import RobotParams
from .design import POWER_PARAMETER


def _constant_power_W(p: RobotParams) -> float:
    """The part of the input power that does not depend on the motion (W): electronics and servo idle."""
    return constant_power_W(p)


def fit_power(study: dict, p: RobotParams) -> dict:
    """The servo idle current (:data:`POWER_PARAMETER`) that makes the CoT of :data:`POWER_FIT_CELL`
    equal Table 1's (x100 reading), clipped to its bounds. The idle draw adds a constant to every
    power sample, so the fit is closed-form: I = (CoT_paper v - (P_in - P_const) - P_e) / (N V)."""
    g, f = POWER_FIT_CELL
    r = study["by_gait"][g]["straight"][paper.FREQS_HZ.index(f)]
    target = paper.cot_J_per_m(g)[paper.FREQS_HZ.index(f)]
    implied = target * abs(r["speed_cm_s"]) / 100.0
    motion_W = r["power_W"] - _constant_power_W(p)
    need = (implied - motion_W - p.electronics_power_W) / (p.n_joints * p.servo_supply_V)
    lo, hi = POWER_PARAMETER.lower, POWER_PARAMETER.upper
    fitted = float(min(max(need, lo), hi))
    return {
        "parameter": POWER_PARAMETER.key,
        "cell": list(POWER_FIT_CELL),
        "target_J_per_m": target,
        "implied_power_W": float(implied),
        "model_power_before_W": float(r["power_W"]),
        "needed": float(need),
        "fitted": fitted,
        "bounds": [lo, hi],
        "at_bound": bool(need < lo or need > hi),
    }


def with_constant_power(study: dict, delta_W: float) -> dict:
    """A study with ``delta_W`` added to the motion-independent power (power, CoT and CoTu of every
    result; the dynamics do not depend on it). Tested equal to re-simulating."""
    import copy

    from ..analysis.energetics import cost_of_transport_J_per_m, cost_of_turning_J_per_rad

    s = copy.deepcopy(study)
    results = [r for g in s["by_gait"].values() for k in ("straight", "turning") for r in g[k]]
    results += [s["backward"]] + list(s["one_hz"].values())
    seen = set()
    for r in results:
        if id(r) in seen:
            continue
        seen.add(id(r))
        r["power_W"] = r["power_W"] + delta_W
        r["cot_J_per_m"] = cost_of_transport_J_per_m(r["power_W"], r["speed_cm_s"])
        r["cotu_J_per_rad"] = cost_of_turning_J_per_rad(r["power_W"], r["yaw_rate_deg_s"])
    if "constant_power_W" in s:
        s["constant_power_W"] = s["constant_power_W"] + delta_W
    return s

"""Kinematic diagnostics of what limits swimming speed (paper Sec. 5.1, 6.1, 6.3; FACTS.md probes).

Every function takes a :class:`bcfrepl.analysis.kinematics.Midline` (simulation, mocap or
video alike) and the tail-beat frequency, and reads from the motion alone:

* head recoil: lateral amplitude of the head across the path and yaw amplitude of the head axis;
* the fin edge: rms lateral velocity across the path and rms slope of the fin to the path;
* slip U / c, c = f lambda_body the body-wave speed;
* Lighthill's mean reactive thrust from the kinematics, both the large-amplitude
  trailing-edge force F = m (1/2 w^2 t - u w n) (what ``bcfrepl.ebt`` applies) and the
  small-amplitude form T = 1/2 m [<h_t^2> - U^2 <h_x^2>];
* the zero-thrust speed U0 = V_lat,rms / slope_rms (where that T vanishes) and the speed at
  which T(U) balances a towed-drag curve D = k_D U^2 (:func:`towed_drag`, measured in MuJoCo).
"""

from __future__ import annotations

import numpy as np

from ..analysis import kinematics as kin
from ..params import RobotParams


def _detrended_across(x, m: kin.Midline, n):
    y = x @ n
    A = np.stack([m.time_s - m.time_s.mean(), np.ones_like(m.time_s)], 1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return y - A @ coef


def head_recoil(m: kin.Midline, freq_hz: float) -> dict:
    """Lateral (cm) and yaw (deg) first-harmonic amplitudes of the head: the recoil."""
    e, n = kin.path_frame(m)
    lat = _detrended_across(m.head_xy_m, m, n)
    axis = m.points_xy_m[:, 0] - m.points_xy_m[:, 1]
    yaw = np.unwrap(np.arctan2(axis[:, 1], axis[:, 0]))
    yaw = yaw - np.polyval(np.polyfit(m.time_s, yaw, 1), m.time_s)
    return {
        "head_lateral_amp_cm": float(np.abs(kin.first_harmonic(lat, m.time_s, freq_hz)) * 100),
        "head_yaw_amp_deg": float(np.degrees(np.abs(kin.first_harmonic(yaw, m.time_s, freq_hz)))),
    }


def fin_edge(m: kin.Midline) -> dict:
    """The fin edge's lateral velocity across the path (rms, cm/s) and the fin's slope to the path
    (rms of tan, 1), from the last two midline points (fin root -> fin tip)."""
    e, n = kin.path_frame(m)
    lat = _detrended_across(m.fin_tip_xy_m, m, n)
    v = np.gradient(lat, m.time_s)
    d = m.points_xy_m[:, -2] - m.points_xy_m[:, -1]  # tip -> root: points forward
    slope = (d @ n) / (d @ e)
    return {
        "fin_lateral_velocity_rms_cm_s": float(np.sqrt(np.mean(v**2)) * 100),
        "fin_slope_rms": float(np.sqrt(np.mean(slope**2))),
    }


def slip(speed_cm_s: float, body_wavelength_cm: float, freq_hz: float) -> float:
    """U / c with c = f lambda_body."""
    c = freq_hz * body_wavelength_cm
    return float(speed_cm_s / c) if c not in (0, np.inf) and np.isfinite(c) else float("nan")


def lighthill_thrust(m: kin.Midline, m_te_kg_m: float, u_gate_m_s: float = 0.01) -> dict:
    """Mean reactive thrust along the path (N) from the kinematics: the large-amplitude
    trailing-edge force (time mean of F . e) and the small-amplitude 1/2 m [<h_t^2> - U^2 <h_x^2>]."""
    e, n = kin.path_frame(m)
    t_s = m.time_s
    tip = m.fin_tip_xy_m
    V = np.gradient(tip, t_s, axis=0)
    d = m.points_xy_m[:, -2] - tip
    tau = d / np.linalg.norm(d, axis=1, keepdims=True)
    nrm = np.stack([-tau[:, 1], tau[:, 0]], 1)
    u, w = (V * tau).sum(1), (V * nrm).sum(1)
    g = np.clip(u / u_gate_m_s, 0, 1)
    F = m_te_kg_m * g[:, None] * (0.5 * w[:, None] ** 2 * tau - (u * w)[:, None] * nrm)
    U = float(np.mean(V @ e))
    ht = np.gradient(_detrended_across(tip, m, n), t_s)
    hx = (d @ n) / (d @ e)  # slope dh/dx of the fin, x along the path (forward)
    small = 0.5 * m_te_kg_m * (np.mean(ht**2) - U**2 * np.mean(hx**2))
    return {
        "thrust_large_amp_N": float(np.mean(F @ e)),
        "thrust_small_amp_N": float(small),
        "speed_from_tip_m_s": U,
        "ht2_m2_s2": float(np.mean(ht**2)),
        "hx2": float(np.mean(hx**2)),
    }


def zero_thrust_speed_cm_s(m: kin.Midline) -> float:
    """U0 = V_lat,rms / slope_rms: above it the small-amplitude reactive thrust is negative."""
    fe = fin_edge(m)
    return float(fe["fin_lateral_velocity_rms_cm_s"] / fe["fin_slope_rms"]) if fe["fin_slope_rms"] > 0 else float("inf")


def balance_speed_cm_s(m: kin.Midline, m_te_kg_m: float, drag_coef_N_s2_m2: float) -> float:
    """Speed where T(U) = 1/2 m (<h_t^2> - U^2 <h_x^2>) equals a towed drag k_D U^2 (kinematics frozen)."""
    lt = lighthill_thrust(m, m_te_kg_m)
    a, b = 0.5 * m_te_kg_m * lt["ht2_m2_s2"], 0.5 * m_te_kg_m * lt["hx2"] + drag_coef_N_s2_m2
    return float(np.sqrt(a / b) * 100) if b > 0 else float("inf")


def towed_drag(params: RobotParams, speeds_m_s=(0.05, 0.1, 0.2, 0.3, 0.4)) -> dict:
    """Drag of the straight, rigid robot towed head first at constant speeds, measured in MuJoCo
    (the fluid force on root_x at that state; the reactive model adds nothing to a steady glide).
    Returns the speeds, drags (N) and the least-squares k_D of D = k_D U^2 (N s^2/m^2; with the
    surface term the drag is not quadratic, and k_D is only its best quadratic fit)."""
    import mujoco

    from ..model import make_model

    p = params.replace(fluid_model="quasisteady")
    model = make_model(p, "swim")
    d = mujoco.MjData(model)
    drags = []
    for U in speeds_m_s:
        mujoco.mj_resetData(model, d)
        d.qvel[0] = U
        mujoco.mj_forward(model, d)
        # MuJoCo's fluid force and the passive plugin's (the surface term's wave drag; at a glide the
        # reactive and foil terms give nothing)
        plugin = d.qfrc_passive - d.qfrc_spring - d.qfrc_damper - d.qfrc_gravcomp - d.qfrc_fluid
        drags.append(-float(d.qfrc_fluid[0] + plugin[0]))
    U = np.asarray(speeds_m_s, float)
    D = np.asarray(drags)
    k = float((D * U**2).sum() / (U**4).sum())
    return {"speeds_m_s": U.tolist(), "drag_N": D.tolist(), "k_D_N_s2_m2": k}


def diagnose(m: kin.Midline, freq_hz: float, speed_cm_s: float, params: RobotParams, drag: dict | None = None) -> dict:
    """Every diagnostic of one steady trial in one flat dict (for tables)."""
    from ..fluid.ebt import added_mass_per_length_kg_m

    p = params
    m_te = added_mass_per_length_kg_m(p.fin_span_m, p)
    drag = drag or towed_drag(p)
    bw = kin.body_wavelength(m, freq_hz)["wavelength_cm"]
    out = {**head_recoil(m, freq_hz), **fin_edge(m)}
    lt = lighthill_thrust(m, m_te)
    out.update(
        {
            "body_wavelength_cm": bw,
            "wave_speed_cm_s": freq_hz * bw,
            "slip": slip(speed_cm_s, bw, freq_hz),
            "lighthill_thrust_N": lt["thrust_large_amp_N"],
            "lighthill_thrust_small_amp_N": lt["thrust_small_amp_N"],
            "zero_thrust_speed_cm_s": zero_thrust_speed_cm_s(m),
            "balance_speed_cm_s": balance_speed_cm_s(m, m_te, drag["k_D_N_s2_m2"]),
            "towed_drag_k_N_s2_m2": drag["k_D_N_s2_m2"],
        }
    )
    return out

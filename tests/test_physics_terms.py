"""The robot's physics beside the fluid families: the servo (torque-speed line, update rate, dead band), the
wave-making drag under a free surface and the caudal fin's foil lift; each has its ideal or deep-water limit."""

import math

import mujoco
import numpy as np
import pytest

from bcfrepl.fluid import ebt
from bcfrepl.gaits import EvalConfig, Gait, evaluate
from bcfrepl.model import make_mjcf, make_model
from bcfrepl.params import RobotParams, load_params
from bcfrepl.sim import BatchSim

TINY = EvalConfig(mount_cycles=2, swim_cycles=4, swim_window_cycles=2, nthread=1)
NEW = (
    "servo_torque_limit_Nm",
    "servo_no_load_speed_rad_s",
    "servo_update_rate_hz",
    "servo_deadband_rad",
    "surface_depth_m",
    "wave_drag_coef",
    "foil_lift_coef",
    "foil_stall_rad",
)


def _plugin_force(d):
    return d.qfrc_passive - d.qfrc_spring - d.qfrc_damper - d.qfrc_gravcomp - d.qfrc_fluid


def _same(a, b, keys=("mean_force_N", "mean_thrust_N", "speed_cm_s", "yaw_rate_deg_s", "joint_amplitude_rad")):
    return all(a[k] == b[k] for k in keys)


def test_new_terms_declare_bounds_and_sources_and_default_to_their_limit():
    bounds = RobotParams.declared_bounds()
    for name in NEW:
        lo, hi, source, doc = bounds[name]
        assert 0 < lo < hi and source in ("datasheet", "literature", "paper") and len(doc) > 80, name
    p = load_params("uncalibrated")
    assert math.isinf(p.servo_no_load_speed_rad_s) and math.isinf(p.servo_update_rate_hz)
    assert p.servo_deadband_rad == 0 and math.isinf(p.surface_depth_m) and p.foil_lift_coef == 0
    assert "plugin" not in make_mjcf(load_params("calibrated"), "swim")  # nothing added at the limits
    with pytest.raises(ValueError, match="surface_depth_m"):
        p.replace(surface_depth_m=0.0)


def test_the_ideal_servo_is_the_limit_of_the_servo_model():
    """Huge no-load speed, a vanishing dead band and a fast update: the old position servo, to round-off."""
    base = load_params("default")
    gaits = [Gait.make(0.8, 1.6), Gait.make(0.3, 1.0)]
    old = evaluate(gaits, base, TINY)
    near = base.replace(servo_no_load_speed_rad_s=1e12, servo_deadband_rad=1e-15, servo_update_rate_hz=1e6)
    assert "bcfrepl.servo" in make_mjcf(near, "swim")  # the dead-band actuator plugin is in the model
    for a, b in zip(old, evaluate(gaits, near, TINY)):
        for k in ("mean_force_N", "speed_cm_s", "joint_amplitude_rad", "joint_amplitude_mount_rad"):
            assert b[k] == pytest.approx(a[k], rel=1e-7, abs=1e-9), k


def test_the_torque_speed_line_cuts_the_amplitude_under_load():
    base = load_params("default")
    slow = dict(servo_torque_limit_Nm=0.75, servo_no_load_speed_rad_s=4.4)  # the declared class's weakest
    g = [Gait.make(0.8, 1.6)]
    water_ideal = evaluate(g, base, TINY)[0]["joint_amplitude_mount_rad"]
    water_slow = evaluate(g, base.replace(**slow), TINY)[0]["joint_amplitude_mount_rad"]
    air_slow = evaluate(g, base.replace(fluid_density_kg_m3=1.2, **slow), TINY)[0]["joint_amplitude_mount_rad"]
    assert water_slow < 0.9 * water_ideal  # the fluid's load against the torque-speed line
    assert water_slow < 0.9 * air_slow  # unloaded, the same servo reaches (nearly) the command
    assert air_slow > 0.85 * 0.3
    assert make_model(base.replace(**slow)).dof_damping[-1] == pytest.approx(0.75 / 4.4)


def test_zero_order_hold_of_the_commands_carries_across_chunks():
    p = load_params("calibrated", servo_update_rate_hz=50.0)
    sim = BatchSim(p, "swim", nsim=2, nthread=1)
    T = 47
    cmds = np.linspace(0, 0.3, 2 * T * 4).reshape(2, T, 4)
    held = sim.hold(cmds)
    assert np.array_equal(held[:, :10], np.repeat(cmds[:, :1], 10, axis=1))  # 20 ms = 10 steps of 2 ms
    assert np.array_equal(held[:, 10:20], np.repeat(cmds[:, 10:11], 10, axis=1))
    sim2 = BatchSim(p, "swim", nsim=2, nthread=1)
    a = sim2.hold(cmds[:, :13])
    sim2.time_s += 13 * sim2.dt_s
    b = sim2.hold(cmds[:, 13:])
    assert np.array_equal(np.concatenate([a, b], 1), held)
    # the held servo swims differently from the continuous one
    g = [Gait.make(0.8, 1.6)]
    assert evaluate(g, p, TINY)[0]["speed_cm_s"] != evaluate(g, load_params("calibrated"), TINY)[0]["speed_cm_s"]


def test_dead_band_gives_no_torque_inside_and_the_reduced_error_outside():
    band, kp = 0.01, 10.0
    p = load_params("calibrated", servo_deadband_rad=band, servo_kp_Nm_per_rad=kp)
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    for err, want in ((0.005, 0.0), (-0.009, 0.0), (0.05, kp * 0.04), (-0.03, -kp * 0.02), (1.0, 1.5)):
        d.ctrl[:4] = err
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.actuator_force[:4], want, atol=1e-12)


def test_wave_drag_formula_peaks_and_vanishes_in_deep_water_and_at_rest():
    a, h = 0.015, 0.03
    U_peak = math.sqrt(ebt.GRAVITY_M_S2 * h / 1.5)
    U = np.array([0.0, 0.5 * U_peak, U_peak, 2 * U_peak])
    R = ebt.wave_drag_N_per_m(U, a, h, 1000.0)
    assert R[0] == 0 and R[2] > R[1] > 0 and R[2] > R[3] > 0
    assert ebt.wave_drag_N_per_m(U_peak, a, 100.0, 1000.0) == 0.0  # deep water: nothing, exactly
    closed = 4 * math.pi**2 * 1000 * ebt.GRAVITY_M_S2**3 * a**4 / U_peak**4 * math.exp(-3.0)
    assert R[2] == pytest.approx(closed, rel=1e-12)  # Lamb's R' = 4 pi^2 rho g^3 a^4 U^-4 exp(-2 g h / U^2)


@pytest.mark.parametrize("family", ["calibrated", "default"])
def test_deep_water_gives_the_old_forces_exactly(family):
    base = load_params(family)
    gaits = [Gait.make(0.8, 1.3)]
    old = evaluate(gaits, base, TINY)[0]
    deep = evaluate(gaits, base.replace(surface_depth_m=1e3), TINY)[0]
    assert "wave" in make_mjcf(base.replace(surface_depth_m=1e3), "swim")  # the term is there, and gives 0
    assert _same(old, deep)
    near = evaluate(gaits, base.replace(surface_depth_m=0.02), TINY)[0]
    assert near["speed_cm_s"] < old["speed_cm_s"]


def test_plugin_wave_drag_on_a_towed_body_equals_the_formula():
    p = load_params("calibrated", surface_depth_m=0.025, wave_drag_coef=0.7)
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    for U in (0.1, 0.25, 0.4):
        mujoco.mj_resetData(m, d)
        d.qvel[0] = U
        mujoco.mj_forward(m, d)
        want = sum(
            ebt.wave_drag_N_per_m(U, w.half_height_m, p.surface_depth_m, p.fluid_density_kg_m3, 0.7) * w.width_m
            for w in ebt.config_for(p).wave
        )
        assert -_plugin_force(d)[0] == pytest.approx(float(want), rel=1e-9)
        assert _plugin_force(d)[1] == pytest.approx(0.0, abs=1e-12)


def test_foil_lift_of_a_heaving_fin_is_thin_aerofoil_theory_and_gives_thrust():
    p = load_params("calibrated", foil_lift_coef=1.0, fin_fluidcoef=(0.5, 0.25, 1.5, 1.0, 1.0))
    xml = make_mjcf(p, "swim")
    assert 'name="fin"' in xml and "0.5 0.25 1.5 0 1" in xml  # the foil replaces the fin's Kutta lift
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    u, w = 0.3, 0.1  # the whole body advancing at u and heaving at w: the fin's 3/4-chord point too
    d.qvel[0], d.qvel[1] = u, w
    mujoco.mj_forward(m, d)
    f = _plugin_force(d)
    cla = ebt.foil_lift_slope_per_rad(p.fin_span_m, p.fin_chord_m)
    alpha_eff = 0.5 * math.atan2(w, u)  # Wagner: half the quasi-steady lift at the start
    L = 0.5 * p.fluid_density_kg_m3 * (u * u + w * w) * p.fin_chord_m * p.fin_span_m * cla * alpha_eff
    V = math.hypot(u, w)
    assert f[0] == pytest.approx(L * w / V, rel=1e-9)  # thrust: the lift tilts forward
    assert f[1] == pytest.approx(-L * u / V, rel=1e-9)  # and resists the heave
    # held, the states build the lift up towards the quasi-steady value
    for _ in range(400):
        mujoco.mj_step(m, d)
        d.qvel[:] = 0
        d.qvel[0], d.qvel[1] = u, w
    mujoco.mj_forward(m, d)
    assert -_plugin_force(d)[1] > 1.5 * L * u / V


def test_gait_json_reports_the_joint_amplitudes():
    r = evaluate([Gait.make(0.8, 1.0)], load_params("calibrated"), TINY)[0]
    assert len(r["joint_amplitudes_rad"]) == 4 and 0.2 < r["joint_amplitude_rad"] < 0.4
    assert len(r["joint_amplitudes_mount_rad"]) == 4


def test_towed_drag_includes_the_wave_drag():
    from bcfrepl.speed_limits.diagnostics import towed_drag

    p = load_params("calibrated")
    deep = np.array(towed_drag(p)["drag_N"])
    near = np.array(towed_drag(p.replace(surface_depth_m=0.03))["drag_N"])
    U = np.array(towed_drag(p)["speeds_m_s"])
    extra = [
        sum(
            float(ebt.wave_drag_N_per_m(u, w.half_height_m, 0.03, p.fluid_density_kg_m3)) * w.width_m
            for w in ebt.config_for(p.replace(surface_depth_m=0.03)).wave
        )
        for u in U
    ]
    np.testing.assert_allclose(near - deep, extra, rtol=1e-9, atol=1e-12)
    assert (near > deep).any()

"""Kinematics and energetics on signals whose answers are known in closed form."""

import numpy as np
import pytest

from bcfrepl.analysis import energetics as en
from bcfrepl.analysis import kinematics as kin
from bcfrepl.params import load_params


def travelling_wave_midline(
    wavelength_m=0.3,
    freq_hz=1.2,
    speed_m_s=0.2,
    amp_m=0.02,
    heading_rad=0.4,
    n=12,
    length_m=0.4,
    duration_s=5.0,
    fps=200.0,
):
    """A body of ``n`` points swimming at constant speed with y = a sin(k s - w t) along it."""
    t = np.arange(0, duration_s, 1 / fps)
    s = np.linspace(0, length_m, n)
    k, w = 2 * np.pi / wavelength_m, 2 * np.pi * freq_hz
    along = speed_m_s * t[:, None] - s[None, :]
    across = amp_m * (s[None, :] / length_m) * np.sin(k * s[None, :] - w * t[:, None])
    c, sn = np.cos(heading_rad), np.sin(heading_rad)
    xy = np.stack([c * along - sn * across, sn * along + c * across], -1)
    return kin.Midline(t, xy, s)


def test_body_wavelength_of_a_prescribed_wave():
    m = travelling_wave_midline(wavelength_m=0.3)
    r = kin.body_wavelength(m, 1.2)
    assert r["wavelength_cm"] == pytest.approx(30.0, rel=0.01)
    back = kin.body_wavelength(travelling_wave_midline(wavelength_m=-0.3), 1.2)
    assert back["wavelength_cm"] == pytest.approx(-30.0, rel=0.01)


def test_track_wavelength_is_distance_per_beat():
    m = travelling_wave_midline(speed_m_s=0.2, freq_hz=1.25)
    r = kin.track_wavelength(m)
    assert r["mean_cm"] == pytest.approx(100 * 0.2 / 1.25, rel=0.01)
    assert r["n"] >= 4


def test_tail_beat_frequency_and_amplitude():
    m = travelling_wave_midline(freq_hz=1.6, amp_m=0.02)
    assert kin.tail_beat_frequency(m) == pytest.approx(1.6, rel=0.005)
    assert kin.tail_beat_amplitude_cm(m) == pytest.approx(2.0, rel=0.05)


def test_phase_lags_and_first_harmonic():
    t = np.arange(0, 3, 0.002)
    lags = np.array([0.3, -0.5, 1.2])
    ph = -np.concatenate([[0], np.cumsum(lags)])
    q = 0.3 * np.sin(2 * np.pi * t[:, None] + ph[None, :]) + 0.1
    np.testing.assert_allclose(kin.phase_lags(q, t, 1.0), lags, atol=1e-6)
    A = kin.first_harmonic(q.T, t, 1.0)
    np.testing.assert_allclose(np.abs(A), 0.3, rtol=1e-6)


def test_speed_and_yaw_rate():
    t = np.linspace(0, 2, 401)
    heading = np.radians(30) * t  # 30 deg/s
    r = 0.5
    xy = np.stack([r * np.sin(heading), r * (1 - np.cos(heading))], -1)  # circle of 0.5 m radius
    assert kin.yaw_rate_deg_s(heading, t) == pytest.approx(30.0, rel=1e-6)
    assert kin.forward_speed_cm_s(xy, heading, t) == pytest.approx(100 * r * np.radians(30), rel=1e-3)


def test_power_model_and_cot():
    p = load_params("uncalibrated")
    tau, w = np.zeros((5, 4)), np.zeros((5, 4))
    idle = p.electronics_power_W + 4 * p.servo_supply_V * p.servo_idle_current_A
    np.testing.assert_allclose(en.input_power_W(tau, w, p), idle)
    tau[:] = 0.3
    w[:] = -2.0
    expect = idle + 4 * (
        (0.3 / p.servo_torque_constant_Nm_per_A) ** 2 * p.servo_winding_resistance_ohm + 0.6 / p.servo_gear_efficiency
    )
    np.testing.assert_allclose(en.input_power_W(tau, w, p), expect)
    assert en.cost_of_transport_J_per_m(20.0, 25.0) == pytest.approx(80.0)
    assert en.cost_of_turning_J_per_rad(20.0, np.degrees(0.5)) == pytest.approx(40.0)
    assert en.cost_of_transport_J_per_m(20.0, 0.0) == float("inf")
    assert en.table1_readings(0.67) == {"as_labelled_x100": 67.0, "as_in_text_x1": 0.67}


def test_midline_rejects_bad_shapes():
    with pytest.raises(ValueError):
        kin.Midline(np.arange(3), np.zeros((3, 4)), np.arange(4))
    with pytest.raises(ValueError):
        kin.Midline(np.arange(3), np.zeros((4, 2, 2)), np.arange(2))


def test_tail_beat_frequency_robust_to_noise():
    m = travelling_wave_midline(freq_hz=1.3, amp_m=0.02)
    rng = np.random.default_rng(0)
    noisy = kin.Midline(m.time_s, m.points_xy_m + rng.normal(0, 0.002, m.points_xy_m.shape), m.arclength_m)
    assert kin.tail_beat_frequency(noisy) == pytest.approx(1.3, rel=0.01)


def test_upward_crossings_hysteresis_ignores_jitter():
    t = np.arange(0, 4, 0.01)
    y = np.sin(2 * np.pi * t - 0.1)  # upward crossings at k + 0.0159 s
    y[103] = -0.05  # one bad sample just after the crossing near t = 1 s
    assert len(kin.upward_crossings(y, t, hysteresis=0.0)) == 5
    np.testing.assert_allclose(kin.upward_crossings(y, t), 0.0159 + np.arange(4), atol=0.002)

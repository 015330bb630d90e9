"""The speed-frequency mechanisms of bcfrepl.speed_limits.study: physical terms of the robot declared with bounds and
sources, swept in the physics (not as a rescaled command), and the sweep and its summary on a tiny budget."""

import json

import numpy as np
import pytest

from bcfrepl import paper
from bcfrepl.params import RobotParams, load_params
from bcfrepl.replication import profile_config
from bcfrepl.speed_limits import study


def test_mechanisms_are_declared_parameters_swept_inside_their_bounds():
    bounds = RobotParams.declared_bounds()
    names = [m.name for m in study.SPEED_FREQUENCY_MECHANISMS]
    assert len(set(names)) == len(names) and "combined" in names
    for m in study.SPEED_FREQUENCY_MECHANISMS:
        assert m.settings and m.source()
        for label, ov in m.settings:
            assert set(ov) <= set(m.params), (m.name, label)
            for k, v in ov.items():
                lo, hi = bounds[k][:2]
                assert lo <= v <= hi, (m.name, k, v)
            load_params("calibrated", **ov)  # a valid parameter set
    # the servo's speed is no longer a rescaled command: its torque-speed line is in the model
    ts = next(m for m in study.SPEED_FREQUENCY_MECHANISMS if m.name == "servo torque-speed line")
    p = load_params("calibrated", **dict(ts.settings)["weakest"])
    assert p.servo_back_emf_damping_Nms_per_rad == pytest.approx(p.servo_torque_limit_Nm / p.servo_no_load_speed_rad_s)


def test_mechanism_sweep_and_summary_on_a_tiny_budget():
    ts = next(m for m in study.SPEED_FREQUENCY_MECHANISMS if m.name == "servo torque-speed line")
    weakest = study.Mechanism(ts.name, ts.params, ts.settings[:1])
    df = study.mechanism_sweep("calibrated", (weakest,), freqs_hz=(0.7, 1.6), config=profile_config("smoke"))
    assert len(df) == 2 * 3 * 2  # (none, one setting) x gaits x frequencies
    none = df[df["mechanism"] == "none"]
    weak = df[df["mechanism"] == ts.name]
    assert none["joint_amplitude_rad"].between(0.25, 0.35).all()  # the ideal servo reaches the command
    # under load the weakest servo reaches less, on the mount most
    assert weak["joint_amplitude_mount_rad"].mean() < none["joint_amplitude_mount_rad"].mean()
    assert json.loads(weak["overrides"].iloc[0]) == ts.settings[0][1]
    s = study.mechanism_summary(df)
    assert len(s) == 2 and s["on a bound"].tolist() == [False, True]
    assert s["paper growth carangiform"].iloc[0] == pytest.approx(
        paper.SPEED_RANGE_CM_S["carangiform"][1] / paper.SPEED_RANGE_CM_S["carangiform"][0]
    )
    v = none.set_index(["gait", "freq_hz"])["speed_cm_s"]
    # the ratio is read at the frequency nearest 1 Hz (here 0.7)
    assert s["carangiform / anguilliform at 1 Hz"].iloc[0] == pytest.approx(
        v[("carangiform", 0.7)] / v[("anguilliform", 0.7)]
    )
    assert s["paper sim ratio"].iloc[0] == pytest.approx(
        paper.sim_speed_1hz_cm_s("carangiform") / paper.sim_speed_1hz_cm_s("anguilliform")
    )
    assert s["speed claims reproduced (of 6)"].between(0, 6).all()
    assert np.isfinite(s["F_a rms rel. error"]).all()


def test_fin_stiffness_check_from_the_model_loads():
    lags = {"anguilliform": 1.2, "sub-carangiform": 0.8, "carangiform": 0.3}
    df = study.fin_stiffness_check(load_params("calibrated"), freqs_hz=(1.6,), lags=lags)
    assert len(df) == 3 and (df["fin_load_peak_N"] > 0).all()
    p = load_params("calibrated")
    ei_low = study.FIN_MODULUS_PA[0] * p.fin_span_m * p.fin_thickness_m**3 / 12
    row = df.iloc[0]
    assert row["tip_deflection_mm_max"] == pytest.approx(
        row["load_per_chord_N_m"] * p.fin_chord_m**4 / (8 * ei_low) * 1e3
    )
    assert (df["tip_deflection_mm_max"] > df["tip_deflection_mm_min"]).all()
    assert (df["stiffness_ratio_max"] > df["stiffness_ratio_min"]).all()


@pytest.mark.slow  # two whole replication studies at the smoke profile
def test_mechanism_held_out_scores_each_setting():
    ts = next(m for m in study.SPEED_FREQUENCY_MECHANISMS if m.name == "surface (wave drag)")
    one = study.Mechanism(ts.name, ts.params, ts.settings[:1])
    df = study.mechanism_held_out("calibrated", (one,), profile="smoke")
    assert df["mechanism"].tolist() == ["none", ts.name] and df["on a bound"].tolist() == [False, True]
    for k in ("validation", "test"):
        for cell in df[f"{k}: claims reproduced"]:
            got, n = (int(x) for x in cell.split(" of "))
            assert 0 <= got <= n and n > 0
        assert np.isfinite(df[f"{k}: median rel. error"]).all()

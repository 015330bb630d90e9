"""The CPG of eq. 9: C kernel = numpy reference; locking, transients, frequency."""

import numpy as np
import pytest

from bcfrepl.analysis.kinematics import upward_crossings
from bcfrepl.cpg import CPG, CPGConfig, locked_lags

DT = 0.002


def test_c_kernel_equals_numpy_reference():
    rng = np.random.default_rng(0)
    a = CPG(
        5,
        psi_rad=rng.uniform(-2, 2, (5, 3)),
        amp_rad=rng.uniform(0, 0.5, (5, 4)),
        offset_rad=rng.uniform(-0.3, 0.3, (5, 4)),
        freq_hz=rng.uniform(0.5, 2, 5),
    )
    a.state[:] = rng.normal(size=a.state.shape)
    b = CPG(5)
    b.setpoints[:] = a.setpoints
    b.state[:] = a.state
    out_c, out_np = a.rollout(700, DT), b.rollout_numpy(700, DT)
    np.testing.assert_allclose(out_c, out_np, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-10)


@pytest.mark.parametrize("psi", [0.3, 1.0, 2.0, -1.0])
def test_locks_to_commanded_lags_from_random_phases(psi):
    c = CPG(8, psi_rad=psi, amp_rad=0.3)
    c.reset(warm=True)
    c.phase[:] = np.random.default_rng(1).uniform(-np.pi, np.pi, c.phase.shape)
    c.rollout(int(6.0 / DT), DT)
    np.testing.assert_allclose(locked_lags(c.phase), psi, atol=1e-3)


def test_reset_starts_locked_and_amplitude_ramps_in():
    c = CPG(1, psi_rad=[0.4, 0.7, 1.1], amp_rad=0.3)
    np.testing.assert_allclose(locked_lags(c.phase), [[0.4, 0.7, 1.1]], atol=1e-12)
    assert np.all(c.amp == 0)
    c.rollout(int(1.2 / DT), DT)  # stated transient: within 2 % after 1.2 s at c1 = 10 1/s
    assert np.all(np.abs(c.amp - 0.3) < 0.02 * 0.3)
    c.rollout(int(0.3 / DT), DT)
    np.testing.assert_allclose(locked_lags(c.phase), [[0.4, 0.7, 1.1]], atol=1e-9)


def test_converges_after_set_point_jump_within_stated_transient():
    """Lag jump 0.3 -> 1.2 rad at U = 0.3: within 0.02 rad after 2.0 s (w = 20 1/s)."""
    c = CPG(1, psi_rad=0.3, amp_rad=0.3)
    c.reset(warm=True)
    c.rollout(500, DT)
    c.set(psi_rad=1.2)
    c.rollout(int(0.5 / DT), DT)
    assert np.max(np.abs(locked_lags(c.phase) - 1.2)) > 0.02  # still converging: the transient is real
    c.rollout(int(1.5 / DT), DT)
    assert np.max(np.abs(locked_lags(c.phase) - 1.2)) < 0.02


def test_offset_converges_and_output_formula():
    c = CPG(1, psi_rad=0.5, amp_rad=0.2, offset_rad=[0, 0.3, 0.3, 0.3])
    c.rollout(int(4.7 / DT), DT)  # stated transient: within 2 % after 4.7 s at c2 = 2.5 1/s
    np.testing.assert_allclose(c.offset, [[0, 0.3, 0.3, 0.3]], atol=0.02 * 0.3)
    assert np.all(np.abs(c.offset[0, 1:] - 0.3) > 0.001)  # and not instantly
    np.testing.assert_allclose(c.output(), c.amp * np.sin(c.phase) + c.offset)


@pytest.mark.parametrize("freq", [0.7, 1.0, 1.6])
def test_holds_its_frequency_and_changes_at_run_time(freq):
    c = CPG(1, psi_rad=1.0, amp_rad=0.3, freq_hz=1.0)
    c.reset(warm=True)
    c.rollout(500, DT)
    c.set(freq_hz=freq)
    out = c.rollout(int(10.0 / DT), DT)[0, :, 3]
    t = np.arange(len(out)) * DT
    cr = upward_crossings(out, t)
    f_meas = (len(cr) - 1) / (cr[-1] - cr[0])
    assert abs(f_meas - freq) < 1e-4 * freq
    np.testing.assert_allclose(locked_lags(c.phase), 1.0, atol=1e-9)  # lags kept across the change


def test_bad_frequency_rejected():
    with pytest.raises(ValueError):
        CPG(1, freq_hz=0.0)


def test_c2_is_c1_over_4():
    assert CPGConfig(c1_per_s=12).c2_per_s == 3.0

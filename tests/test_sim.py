"""bcfrepl.sim's promise: the same robots give bit-identical sensor records and commands at any
thread count and for any chunking of the same total number of steps; the time axis of a chunked
run is the sum of its chunks' durations, equal to rounding."""

import numpy as np
import pytest

from bcfrepl.params import PRESETS
from bcfrepl.sim import BatchSim

NSTEPS = 240  # 0.48 s at 2 ms: the CPG's amplitude ramp and the first half tail beat
CHUNKINGS = ((NSTEPS,), (50, 190), (1, 97, 142))


def _record(params, mount, nthread, chunks, commands=None):
    sim = BatchSim(params, mount, nsim=3, nthread=nthread)
    sim.cpg.set(psi_rad=np.array([0.3, 0.9, 1.6])[:, None], freq_hz=1.4, amp_rad=0.4)
    sim.reset()
    parts, at = [], 0
    for n in chunks:
        cmd = None if commands is None else commands[:, at : at + n]
        tr = sim.run(n, cmd)
        parts.append((tr.sensordata, tr.joint_cmd_rad, tr.time_s))
        at += n
    return tuple(np.concatenate([p[i] for p in parts], axis=-1 if i == 2 else 1) for i in range(3))


def _assert_same(ref, got, case):
    (sensors, commands, time_s), (sensors2, commands2, time2_s) = ref, got
    assert sensors.tobytes() == sensors2.tobytes(), case
    assert commands.tobytes() == commands2.tobytes(), case
    np.testing.assert_allclose(time2_s, time_s, rtol=0, atol=1e-12, err_msg=str(case))


@pytest.mark.parametrize(
    "params, mount",
    [(PRESETS["uncalibrated"], "thrust"), (PRESETS["uncalibrated"], "swim"), (PRESETS["default"], "swim")],
    ids=["uncalibrated-thrust", "uncalibrated-swim", "default-swim"],
)
def test_bit_identical_at_thread_counts_1_and_2_and_any_chunking(params, mount):
    ref = _record(params, mount, 1, CHUNKINGS[0])
    assert ref[0].shape[:2] == (3, NSTEPS) and np.all(np.isfinite(ref[0]))
    assert np.ptp(ref[0][:, -1], axis=0).max() > 0  # three different gaits: the records differ
    for nthread in (1, 2):
        for chunks in CHUNKINGS:
            got = _record(params, mount, nthread, chunks)
            _assert_same(ref, got, (nthread, chunks))


def test_bit_identical_with_commands_given_instead_of_the_cpg():
    p = PRESETS["uncalibrated"]
    t = np.arange(NSTEPS) * 0.002
    commands = 0.3 * np.sin(
        2 * np.pi * 1.2 * t[None, :, None] - np.arange(4) * np.array([0.2, 0.7, 1.2])[:, None, None]
    )
    ref = _record(p, "swim", 1, CHUNKINGS[0], commands)
    np.testing.assert_array_equal(ref[1], commands)
    for nthread, chunks in ((2, CHUNKINGS[0]), (1, CHUNKINGS[2]), (2, CHUNKINGS[1])):
        _assert_same(ref, _record(p, "swim", nthread, chunks, commands), (nthread, chunks))

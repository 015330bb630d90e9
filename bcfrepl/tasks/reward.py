"""The thrust task's reward and observation as pure numpy, written once (paper Sec. 3.3, eq. 10).

Both the dm_control ``thrust`` task (``bcfrepl.tasks.thrust`` / ``tasks.physics``) and the
batched TorchRL environment (``bcfrepl.rl.env``) compute, from the last tail-beat cycle
of physics steps:

- F_a (eq. 10b read as a mean, FACTS.md): mean of sqrt(Fx^2 + Fy^2) over the cycle;
  signed by the cycle's mean thrust Fx when the target is negative (backward mode, Sec. 6.3);
- the reward (eq. 10a): ``-(F_d - F_a)^2``;
- the observation: the neighbour phase lags estimated from the cycle's joint angles
  (first harmonic, ``analysis.kinematics.phase_lags``), zeros until a quarter cycle of
  history exists, followed by F_d.

These functions reproduce ``BCFPhysics.cycle_mean_force`` / ``joint_lags`` and
``Thrust.get_reward`` / ``get_observation`` exactly (tests/test_rl_env.py checks the two
step by step); every argument is batched over leading axes.
"""

from __future__ import annotations

import numpy as np

from ..analysis import kinematics as kin


def cycle_mean_force_N(force_xy_N: np.ndarray, signed=False) -> np.ndarray:
    """F_a of eq. 10b from (..., T, 2) mount forces of one cycle -> (...,).

    ``signed`` (bool or (...,) bool array): multiply by the sign of the mean thrust Fx.
    """
    F = np.asarray(force_xy_N, float)
    if F.shape[-2] == 0:
        return np.zeros(F.shape[:-2])
    fa = np.sqrt((F**2).sum(-1)).mean(-1)
    sign = np.where(F[..., 0].mean(-1) >= 0, 1.0, -1.0)
    return np.where(signed, fa * sign, fa)


def thrust_reward(target_force_N, measured_force_N) -> np.ndarray:
    """Eq. 10a: r = -(F_d - F_a)^2 (N^2)."""
    return -((np.asarray(target_force_N, float) - np.asarray(measured_force_N, float)) ** 2)


def min_lag_samples(freq_hz: float, dt_s: float) -> int:
    """History needed before the lags are estimated (a quarter cycle, at least 4 samples)."""
    return max(4, int(0.25 / freq_hz / dt_s))


def joint_lags_rad(joint_pos_rad: np.ndarray, time_s: np.ndarray, freq_hz: float, dt_s: float) -> np.ndarray:
    """Neighbour lags (..., N-1) from (..., T, N) joint angles of (at most) the last cycle."""
    q = np.asarray(joint_pos_rad, float)
    if q.shape[-2] < min_lag_samples(freq_hz, dt_s):
        return np.zeros(q.shape[:-2] + (q.shape[-1] - 1,))
    return kin.phase_lags(q, time_s, freq_hz)


def thrust_observation(lags_rad: np.ndarray, target_force_N) -> np.ndarray:
    """Observation of Sec. 3.3: [lags..., F_d] (..., N)."""
    lags = np.asarray(lags_rad, float)
    fd = np.broadcast_to(np.asarray(target_force_N, float), lags.shape[:-1])[..., None]
    return np.concatenate([lags, fd], axis=-1)

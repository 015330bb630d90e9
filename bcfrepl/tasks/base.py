"""What every BCFbot task shares: the action is the CPG's set point (Sec. 3.3).

The policy outputs the neighbour lags psi (one per neighbour pair, or one shared by all);
the CPG held in :class:`bcfrepl.tasks.physics.BCFPhysics` turns them into joint commands
at every physics step. Episodes start from the robot straight at rest with the CPG
phase-locked at initial lags drawn uniformly in [0, pi/2] from the task's random state
(or fixed by ``initial_lag_rad``), amplitudes ramping in from 0.
"""

from __future__ import annotations

import numpy as np
from dm_control.suite import base
from dm_env import specs


class CPGTask(base.Task):
    """A task whose action is the CPG's neighbour lags (rad)."""

    def __init__(
        self,
        n_lags: int = 3,
        freq_hz: float = 1.0,
        amp_rad: float = 0.3,
        offsets_rad=0.0,
        initial_lag_rad=None,
        random=None,
    ):
        super().__init__(random=random)
        self.n_lags, self.freq_hz, self.amp_rad, self.offsets_rad = int(n_lags), freq_hz, amp_rad, offsets_rad
        self.initial_lag_rad = initial_lag_rad

    def action_spec(self, physics):
        return specs.BoundedArray((self.n_lags,), np.float64, -np.pi, np.pi, name="psi_rad")

    def _lags(self, action, physics):
        """The action clipped to its spec; one value is shared by every neighbour pair."""
        return np.clip(np.asarray(action, float), -np.pi, np.pi).reshape(-1)

    def initialize_episode(self, physics):
        lag = (
            self.random.uniform(0.0, np.pi / 2, size=self.n_lags)
            if self.initial_lag_rad is None
            else np.full(self.n_lags, float(self.initial_lag_rad))
        )
        physics.reset_cpg(
            psi_rad=self._lags(lag, physics), freq_hz=self.freq_hz, amp_rad=self.amp_rad, offset_rad=self.offsets_rad
        )
        super().initialize_episode(physics)

    def before_step(self, action, physics):
        physics.cpg.set(psi_rad=self._lags(action, physics))

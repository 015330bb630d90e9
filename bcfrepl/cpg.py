"""The central pattern generator of paper Sec. 3.2 (eq. 9), vectorised over many robots.

A chain of N phase oscillators, one per joint, with nearest-neighbour coupling, and
second-order amplitude and offset dynamics. **Our reading of eq. 9** (the printed
equations have two typos, FACTS.md):

    dphi_i/dt = 2 pi f + sum_j w u_j sin(phi_j - phi_i - psi_ij)         (9a, 9b)
    d2u_i/dt2 = c1 (c1/4 (U_i - u_i) - du_i/dt)                           (9c)
    d2d_i/dt2 = c2 (c2/4 (D_i - d_i) - dd_i/dt),   c2 = c1/4  (Table 2)   (9d)
    alpha_i   = u_i sin(phi_i) + d_i                                      (9e, Alg. I l.6)

- 9b prints phase *derivatives* inside the sine; with derivatives the coupling would
  not fix any phase difference. We use the phases, as Ijspeert's CPGs (Ijspeert et al.
  2007, Science) and as the "phase couplings" of the text.
- 9e prints the offset's *derivative*; Algorithm I line 6 writes ``+ a`` (the offset
  itself). We use the offset: a constant D_i must give a constant deviation for the
  turning experiment of Sec. 6.2 (a derivative would decay to zero).
- Coupling: j ranges over the neighbours i-1, i+1; ``psi`` holds the N-1 neighbour
  lags, psi_k = phi_k - phi_{k+1} in the locked state, so psi > 0 is a wave running
  from head to tail (forward swimming) and psi < 0 runs from tail to head (backward,
  Sec. 6.3). psi_{k+1,k} = psi_k and psi_{k,k+1} = -psi_k. One weight ``w`` for every
  coupling (the paper gives none; ``coupling_per_s``).
- ``c1`` is not given in the paper (only c2 = c1/4): ``c1_per_s`` = 10 1/s by default,
  which ramps the amplitude in over about one 1 Hz cycle (critically damped, double pole
  at -c1/2: within 2 % of U after 1.2 s). The offsets (c2 = 2.5 1/s) are within 2 % after
  4.7 s. Phase lags: a jump of 0.9 rad at U = 0.3 rad settles within 0.02 rad in 2 s (w = 20).

Integration: classical RK4 at the physics step (2 ms), in C (``bcfrepl/native/cpg.c``)
with a line-for-line numpy reference (:meth:`CPG.rollout_numpy`) that the tests compare.
The output for physics step k is computed from the state at its start, then the state
advances by one step. The frequency and every set point can change between calls.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from . import native

_KERNEL = None


def _kernel():
    """The C function bcf_cpg_rollout with its argument types (loaded once)."""
    global _KERNEL
    if _KERNEL is None:
        fn = native.load("cpg").bcf_cpg_rollout
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int] * 3 + [ctypes.c_double] * 4 + [ctypes.c_void_p] * 3
        _KERNEL = fn
    return _KERNEL


@dataclass(frozen=True)
class CPGConfig:
    """Constants of the CPG (paper Table 2 where it gives them)."""

    c1_per_s: float = 10.0  #: amplitude gain c1 (assumption; the paper gives only c2 = c1/4)
    coupling_per_s: float = 20.0  #: phase coupling weight w = c_ij (assumption)

    @property
    def c2_per_s(self) -> float:
        """Offset gain c2 = c1 / 4 (Table 2)."""
        return self.c1_per_s / 4.0


class CPG:
    """A batch of ``n_robots`` CPG chains of ``n_osc`` oscillators.

    Set points (arrays, one row per robot; change them any time):
      ``freq_hz`` (B,), ``psi_rad`` (B, N-1) neighbour lags, ``amp_rad`` (B, N) targets U,
      ``offset_rad`` (B, N) targets D.
    State: ``phase`` , ``amp``, ``amp_rate``, ``offset``, ``offset_rate`` (each (B, N)), as
    views of one (B, 5N) array.
    """

    def __init__(
        self,
        n_robots: int,
        n_osc: int = 4,
        config: CPGConfig = CPGConfig(),
        *,
        freq_hz=1.0,
        psi_rad=0.0,
        amp_rad=0.3,
        offset_rad=0.0,
    ):
        self.B, self.N, self.config = int(n_robots), int(n_osc), config
        self.state = np.zeros((self.B, 5 * self.N))
        self.setpoints = np.zeros((self.B, 3 * self.N))
        self.set(freq_hz=freq_hz, psi_rad=psi_rad, amp_rad=amp_rad, offset_rad=offset_rad)
        self.reset()

    # --- views --------------------------------------------------------------------
    def _view(self, arr, k):
        return arr[:, k * self.N : (k + 1) * self.N]

    phase = property(lambda s: s._view(s.state, 0))
    amp = property(lambda s: s._view(s.state, 1))
    amp_rate = property(lambda s: s._view(s.state, 2))
    offset = property(lambda s: s._view(s.state, 3))
    offset_rate = property(lambda s: s._view(s.state, 4))
    freq_hz = property(lambda s: s.setpoints[:, 0])
    psi_rad = property(lambda s: s.setpoints[:, 1 : s.N])
    amp_target_rad = property(lambda s: s.setpoints[:, s.N : 2 * s.N])
    offset_target_rad = property(lambda s: s.setpoints[:, 2 * s.N :])

    def set(self, *, freq_hz=None, psi_rad=None, amp_rad=None, offset_rad=None, robots=None):
        """Change set points (broadcast to the selected robots; None leaves a value as is)."""
        idx = slice(None) if robots is None else robots
        sp = self.setpoints
        if freq_hz is not None:
            f = np.broadcast_to(np.asarray(freq_hz, float), sp[idx, 0].shape)
            if np.any(f <= 0):
                raise ValueError("CPG frequency must be > 0 Hz")
            sp[idx, 0] = f
        if psi_rad is not None:
            sp[idx, 1 : self.N] = _per_robot(psi_rad, self.N - 1)
        if amp_rad is not None:
            sp[idx, self.N : 2 * self.N] = _per_robot(amp_rad, self.N)
        if offset_rad is not None:
            sp[idx, 2 * self.N :] = _per_robot(offset_rad, self.N)

    def reset(self, robots=None, *, warm: bool = False):
        """Phases at the locked state of the current lags; amplitudes and offsets at rest.

        Starting phase-locked fixes the initial condition (free swimming from rest can
        settle forward or backward, FACTS.md); amplitudes start at 0 and ramp in by eq. 9c
        (``warm=True`` starts them at their targets, offsets too).
        """
        idx = slice(None) if robots is None else robots
        lags = self.setpoints[idx, 1 : self.N]
        st = self.state[idx]
        st[:, : self.N] = -np.concatenate([np.zeros((lags.shape[0], 1)), np.cumsum(lags, axis=1)], axis=1)
        st[:, self.N :] = 0.0
        if warm:
            st[:, self.N : 2 * self.N] = self.setpoints[idx, self.N : 2 * self.N]
            st[:, 3 * self.N : 4 * self.N] = self.setpoints[idx, 2 * self.N :]
        self.state[idx] = st

    def output(self) -> np.ndarray:
        """Joint commands alpha_i = u_i sin(phi_i) + d_i at the current state, (B, N)."""
        return self.amp * np.sin(self.phase) + self.offset

    # --- integration ----------------------------------------------------------------
    def rollout(self, nsteps: int, dt_s: float, out: np.ndarray | None = None) -> np.ndarray:
        """Advance ``nsteps`` steps of ``dt_s``; return the commands alpha, (B, nsteps, N)."""
        if out is None:
            out = np.empty((self.B, nsteps, self.N))
        assert out.shape == (self.B, nsteps, self.N) and out.flags.c_contiguous and out.dtype == np.float64
        c = self.config
        rc = _kernel()(
            self.B,
            self.N,
            int(nsteps),
            dt_s,
            c.c1_per_s,
            c.c2_per_s,
            c.coupling_per_s,
            self.state.ctypes.data,
            self.setpoints.ctypes.data,
            out.ctypes.data,
        )
        if rc != 0:
            raise ValueError(f"CPG kernel rejected n_osc={self.N}")
        return out

    def derivative(self, state: np.ndarray) -> np.ndarray:
        """Right-hand side of eq. 9 for a (B, 5N) state (the numpy reference)."""
        N, c = self.N, self.config
        ph, u, du, d, dd = (state[:, k * N : (k + 1) * N] for k in range(5))
        f, psi = self.setpoints[:, :1], self.psi_rad
        U, D = self.amp_target_rad, self.offset_target_rad
        dph = np.broadcast_to(2 * np.pi * f, ph.shape).copy()
        dph[:, 1:] += c.coupling_per_s * u[:, :-1] * np.sin(ph[:, :-1] - ph[:, 1:] - psi)
        dph[:, :-1] += c.coupling_per_s * u[:, 1:] * np.sin(ph[:, 1:] - ph[:, :-1] + psi)
        ddu = c.c1_per_s * (c.c1_per_s / 4.0 * (U - u) - du)
        ddd = c.c2_per_s * (c.c2_per_s / 4.0 * (D - d) - dd)
        return np.concatenate([dph, du, ddu, dd, ddd], axis=1)

    def rollout_numpy(self, nsteps: int, dt_s: float) -> np.ndarray:
        """Pure-numpy RK4, the readable reference of :meth:`rollout` (slow: tests only)."""
        out = np.empty((self.B, nsteps, self.N))
        s = self.state
        for k in range(nsteps):
            out[:, k] = s[:, self.N : 2 * self.N] * np.sin(s[:, : self.N]) + s[:, 3 * self.N : 4 * self.N]
            k1 = self.derivative(s)
            k2 = self.derivative(s + 0.5 * dt_s * k1)
            k3 = self.derivative(s + 0.5 * dt_s * k2)
            k4 = self.derivative(s + dt_s * k3)
            s = s + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            ph = s[:, : self.N]
            big = np.abs(ph) > 1e4
            ph[big] = np.fmod(ph[big], 2 * np.pi)
        self.state[...] = s
        return out


def _per_robot(value, n):
    """``value`` checked to have ``n`` (or 1) values per robot; the assignment broadcasts it."""
    v = np.asarray(value, float)
    if v.ndim and v.shape[-1] not in (n, 1):
        raise ValueError(f"expected {n} values per robot, got shape {v.shape}")
    return v


def locked_lags(phase: np.ndarray) -> np.ndarray:
    """Neighbour lags phi_k - phi_{k+1} wrapped to (-pi, pi], (B, N-1)."""
    d = phase[:, :-1] - phase[:, 1:]
    return np.angle(np.exp(1j * d))


def record(cpg: CPG, duration_s: float, dt_s: float = 0.002, every: int = 5) -> dict:
    """Run ``cpg`` for ``duration_s`` and keep its state every ``every`` steps (for plots).

    Returns time_s (K,), alpha_rad (B, K*every, N) at every step with time_fine_s, and lags_rad
    (B, K, N-1), amp_rad and offset_rad (B, K, N) at the coarse times.
    """
    k = int(round(duration_s / dt_s / every))
    alpha, lags, amp, off = [], [], [], []
    for _ in range(k):
        alpha.append(cpg.rollout(every, dt_s))
        lags.append(locked_lags(cpg.phase))
        amp.append(cpg.amp.copy())
        off.append(cpg.offset.copy())
    return {
        "time_s": dt_s * every * (np.arange(k) + 1),
        "time_fine_s": dt_s * np.arange(k * every),
        "alpha_rad": np.concatenate(alpha, axis=1),
        "lags_rad": np.stack(lags, 1),
        "amp_rad": np.stack(amp, 1),
        "offset_rad": np.stack(off, 1),
    }

"""Batched TorchRL environment of the thrust task, the CPG in the action path (paper Sec. 3.3, 3.4).

One :class:`ThrustEnv` step drives ``n_envs`` MuJoCo models at once through the project's
one physics core, :class:`bcfrepl.sim.BatchSim` (``mujoco.batch``: every model stepped
natively on a thread pool, bit-identical at any thread count). The env has
``batch_size=[n_envs]`` so TorchRL's per-step overhead (policy call, TensorDict plumbing)
is paid once per ``n_envs x substeps`` physics steps.

Action side (Sec. 3.3, Algorithm I): the policy's action is the CPG's set point, the
neighbour lags psi (``n_lags`` = 1 shared lag or N-1 lags), optionally followed by the N
amplitudes U and N offsets D (``control="psi+amp+offset"``, for the turning and backward
modes). The CPG turns it into joint commands at every physics step (RK4 in C at 2 ms)
inside the step; the collected ``action`` stays the policy's output and the commands
sent to the servos are logged under ``joint_cmd_rad`` (n_envs, substeps, N). The CPG
lives inside the step rather than in a TorchRL ``Transform`` because it must integrate
at physics rate between two policy calls and reset together with the physics; the
mapping it performs is the same (set point in, joint commands out).

``mode="direct"`` is the DRL-only baseline (claim 4 of Sec. 1.3, ``bcfrepl.rl.baseline``):
no CPG; the action is the N joint-angle *targets* of the servos, held over the control
step, and the command sent to each servo moves towards its target at a bounded speed
(``servo_speed_rad_s``, a rate limiter, as a hobby servo's no-load speed bounds it: the
command is continuous, piecewise linear, never a jump). Holding the raw target as the
command instead (a step of up to 2.4 rad every control step) made the simulation
numerically unstable with random early policies.

Reward and observation are those of the dm_control ``thrust`` task, computed by the
shared functions of :mod:`bcfrepl.tasks.reward` from the last tail-beat cycle of physics
steps: r = -(F_d - F_a)^2, obs = [neighbour lags measured from the joint angles, F_d]
(``direct`` mode prepends the joint angles, velocities and the servo commands - the
rate limiter's state: without a CPG the policy needs the state of the body to oscillate). With
``warmup_s = 0``, ``episode_steps = 16`` and ``control_timestep_s = 0.25`` the env reproduces
``bcfrepl.tasks.load('thrust')`` step by step (tests/test_rl_env.py).

Episodes (an assumption, FACTS.md "TRPO probe"): training uses short episodes, by
default one decision taken at rest (observation: lags 0 - nothing measured yet - and F_d,
as the dm_control task's first observation). That decision also puts the CPG
phase-locked at the chosen lags (``lock_first_action``), the robot runs
``control_timestep_s`` (three cycles) and F_a is read on the third: within 0.04 % of the
steady state over psi in [-1.6, 3.1] (on the second cycle it is still ~3 % low, as the
amplitudes ramp in by eq. 9c; starting them at their targets instead makes a transient
of several hundred %). Starting from arbitrary lags instead and switching biases F_a
on the following cycles by up to +-20 % (half a cycle of warm-up) or +-3 % (one cycle):
the lag coupling needs more than a cycle to settle. The goal-conditioned mode adds a
second decision with a new F_d from the running gait (``retarget_each_step``). The time
limit ends the episode as a *termination* (the return is a finite-horizon sum), so GAE
does not bootstrap past it.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ..cpg import CPGConfig
from ..params import PRESETS, RobotParams
from ..sim import BatchSim, Trace
from ..tasks import reward as rw


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines the environment (saved with every run)."""

    n_envs: int = 64  #: MuJoCo models stepped per TorchRL step (batch_size)
    target_force_N: tuple = (1.8, 1.8)  #: F_d range (low, high) drawn per episode; equal = fixed target
    n_lags: int = 1  #: 1: one lag shared by all joint pairs; N-1: one lag per pair (paper)
    control: str = "psi"  #: "psi" or "psi+amp+offset" (policy also sets U and D)
    mode: str = "cpg"  #: "cpg" (the paper's DRL+CPG) or "direct" (DRL-only baseline)
    freq_hz: float = 1.0  #: CPG frequency f held during training (Table 2)
    amp_rad: float = 0.3  #: CPG amplitude U held during training (Table 2)
    offsets_rad: float = 0.0  #: CPG offsets D (0: straight)
    control_timestep_s: float = 3.0  #: physics time per policy decision
    episode_steps: int = 1  #: decisions per episode
    warmup_s: float = 0.0  #: run at the initial lags before the first decision
    #: the first decision of an episode (robot at rest) also sets the CPG's phase-locked
    #: initial condition, so F_a carries no transient from arbitrary initial lags
    lock_first_action: bool = True
    #: draw a new F_d from the range before every decision after the first (goal mode:
    #: the policy learns to switch gait from a running one)
    retarget_each_step: bool = False
    initial_lag_range_rad: tuple = (0.0, np.pi / 2)  #: initial lags drawn uniformly (thrust task: [0, pi/2])
    #: bounds of the lag action (rad). F_a is nearly even in psi (a head-ward wave loads the
    #: mount as a tail-ward one does), so bounds spanning 0 leave a saddle at psi = 0 where a
    #: mean starting at 0 gets no gradient: forward targets use [0, pi], backward [-pi, 0];
    #: (-pi, pi) reproduces the dm_control task's bounds.
    lag_bounds_rad: tuple = (0.0, np.pi)
    #: the parameter set, whole (saved with the run, so a run is evaluated on the robot it was trained
    #: on); default: the set ``default`` names when the config is made. Names are resolved by the
    #: entry points (``bcfrepl train --params``, notebooks), never here.
    params: RobotParams = field(default_factory=lambda: PRESETS["default"])
    head: str = ""  #: "" = the parameter set's head; "big" | "small"
    nthread: int = 0  #: MuJoCo threads (0: every core)
    log_joint_cmd: bool = True  #: record the per-physics-step joint commands under joint_cmd_rad
    #: direct mode: the servo command's top speed towards the policy's target (rad/s); a
    #: 15 kg cm hobby servo turns 60 deg in ~0.17 s at no load (~6 rad/s); 0 = no limit
    servo_speed_rad_s: float = 6.0

    def __post_init__(self):
        if not isinstance(self.params, RobotParams):
            raise TypeError(
                f"EnvConfig.params: a RobotParams, got {type(self.params).__name__} {self.params!r} "
                "(resolve a name once where the run starts: bcfrepl.params.load_params)"
            )

    def with_(self, **kw) -> EnvConfig:
        return dataclasses.replace(self, **kw)

    @property
    def target_range(self) -> tuple:
        t = self.target_force_N
        lo, hi = (float(t), float(t)) if np.ndim(t) == 0 else (float(t[0]), float(t[-1]))
        return lo, hi


class ThrustEnv(EnvBase):
    """The thrust task over ``n_envs`` simulations (see module doc).

    Output keys besides ``observation``/``reward``/``done``: ``force_N`` (F_a of the last
    cycle), ``target_force_N`` (F_d), ``lags_rad`` (measured), ``joint_cmd_rad``.
    """

    batch_locked = True

    def __init__(self, config: EnvConfig = EnvConfig(), seed: int = 0, device="cpu"):
        c = config
        if c.mode not in ("cpg", "direct"):
            raise ValueError(f"mode must be 'cpg' or 'direct', got {c.mode!r}")
        if c.control not in ("psi", "psi+amp+offset"):
            raise ValueError(f"control must be 'psi' or 'psi+amp+offset', got {c.control!r}")
        params = c.params
        if c.head:
            params = params.replace(head=c.head)
        N = params.n_joints
        if c.n_lags not in (1, N - 1):
            raise ValueError(f"n_lags must be 1 or {N - 1}, got {c.n_lags}")
        super().__init__(device=device, batch_size=torch.Size([c.n_envs]))
        self.config, self.params, self.N = c, params, N
        self.sim = BatchSim(params, "thrust", nsim=c.n_envs, nthread=c.nthread, cpg_config=CPGConfig())
        self.dt_s = self.sim.dt_s
        self.substeps = int(round(c.control_timestep_s / self.dt_s))
        self.warmup_steps = int(round(c.warmup_s / self.dt_s))
        self.cycle_steps = int(round(1.0 / c.freq_hz / self.dt_s))
        if self.substeps < 1:
            raise ValueError("control_timestep_s is shorter than one physics step")
        B = c.n_envs
        # last-cycle history per env (the dm_control physics keeps the same buffer)
        self._hF = np.zeros((B, self.cycle_steps, 2))
        self._hq = np.zeros((B, self.cycle_steps, N))
        self._hqd = np.zeros((B, self.cycle_steps, N))
        self._hn = np.zeros(B, int)
        self._t = np.zeros(B)  # episode time per env (s)
        self._steps = np.zeros(B, int)
        self.target = np.full(B, c.target_range[0])
        #: per-env F_d used at every reset instead of drawing from the range (evaluation)
        self.fixed_targets: np.ndarray | None = None
        #: per-env initial lags (n_envs, n_lags) used at every reset instead of drawing
        self.fixed_initial_lags: np.ndarray | None = None
        self._hold_cmd = np.zeros((B, N))  # direct mode: the policy's joint-angle targets
        self._servo_cmd = np.zeros((B, N))  # direct mode: the rate-limited command now
        self.rng = np.random.default_rng(seed)
        self.physics_s = 0.0  #: wall time spent stepping the simulations (benchmarks)
        self._make_specs()

    # --- specs -------------------------------------------------------------------------
    @property
    def action_dim(self) -> int:
        c, N = self.config, self.N
        if c.mode == "direct":
            return N
        return c.n_lags + (2 * N if c.control == "psi+amp+offset" else 0)

    @property
    def obs_dim(self) -> int:
        return (self.N - 1) + 1 + (3 * self.N if self.config.mode == "direct" else 0)

    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c, N, jr = self.config, self.N, self.params.joint_range_rad
        if c.mode == "direct":
            return -np.full(N, jr), np.full(N, jr)
        lo, hi = [float(c.lag_bounds_rad[0])] * c.n_lags, [float(c.lag_bounds_rad[1])] * c.n_lags
        if c.control == "psi+amp+offset":
            lo += [0.0] * N + [-jr] * N
            hi += [jr] * N + [jr] * N
        return np.array(lo), np.array(hi)

    def _make_specs(self):
        B, c = self.config.n_envs, self.config
        lo, hi = self.action_bounds()
        f32 = torch.float32
        self.action_spec = Bounded(
            low=torch.tensor(lo, dtype=f32).expand(B, -1).clone(),
            high=torch.tensor(hi, dtype=f32).expand(B, -1).clone(),
            shape=(B, len(lo)),
            dtype=f32,
        )
        obs = {
            "observation": Unbounded((B, self.obs_dim), dtype=f32),
            "force_N": Unbounded((B, 1), dtype=f32),
            "target_force_N": Unbounded((B, 1), dtype=f32),
            "lags_rad": Unbounded((B, self.N - 1), dtype=f32),
        }
        if c.log_joint_cmd:
            obs["joint_cmd_rad"] = Unbounded((B, self.substeps, self.N), dtype=f32)
        self.observation_spec = Composite(obs, shape=(B,))
        self.reward_spec = Unbounded((B, 1), dtype=f32)
        self.done_spec = Composite(
            {k: Categorical(2, shape=(B, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")}, shape=(B,)
        )

    # --- seeding -------------------------------------------------------------------------
    def _set_seed(self, seed):
        self.rng = np.random.default_rng(seed)

    # --- the action side: set points -> CPG ---------------------------------------------
    def _apply_action(self, action: np.ndarray, idx=None):
        """Clip the policy's action to its bounds and hand it to the CPG (or hold it)."""
        c, N = self.config, self.N
        lo, hi = self.action_bounds()
        a = np.clip(np.asarray(action, float), lo, hi)
        idx = slice(None) if idx is None else idx
        if c.mode == "direct":
            self._hold_cmd[idx] = a
            return a
        k = c.n_lags
        psi = np.repeat(a[:, :1], N - 1, axis=1) if k == 1 else a[:, :k]
        if c.control == "psi+amp+offset":
            amp, off = a[:, k : k + N], a[:, k + N :]
            off = np.clip(off, -(self.params.joint_range_rad - amp), self.params.joint_range_rad - amp)
            self.sim.cpg.set(psi_rad=psi, amp_rad=amp, offset_rad=off, robots=idx)
        else:
            self.sim.cpg.set(psi_rad=psi, robots=idx)
        return a

    def _run(self, nsteps: int) -> tuple[Trace, np.ndarray]:
        """Advance every simulation; return the trace and the joint commands (B, nsteps, N).
        The wall time spent here (physics and CPG) accumulates in ``physics_s``."""
        t0 = time.perf_counter()
        try:
            return self._run_physics(nsteps)
        finally:
            self.physics_s += time.perf_counter() - t0

    def _run_physics(self, nsteps: int) -> tuple[Trace, np.ndarray]:
        if self.config.mode == "cpg":
            tr = self.sim.run(nsteps)
            return tr, tr.joint_cmd_rad
        sim = self.sim
        ctrl = np.zeros((sim.nsim, nsteps, sim.model.nu))
        ctrl[..., : self.N] = self.servo_commands(nsteps)
        self._servo_cmd = ctrl[:, -1, : self.N].copy()
        rec = sim.batch.rollout(nsteps, ctrl, record=("sensordata",))
        cmds = ctrl[..., : self.N]
        tr = Trace(rec["sensordata"], sim.layout, self.params, sim.time_s, self.dt_s, cmds)
        sim.time_s += nsteps * self.dt_s
        return tr, cmds

    def _record(self, tr: Trace):
        """Push the new physics steps into the last-cycle history."""
        F, q, qd = tr.mount_force_N, tr.joint_pos_rad, tr.joint_vel_rad_s
        L, n = self.cycle_steps, F.shape[1]
        for buf, new in ((self._hF, F), (self._hq, q), (self._hqd, qd)):
            if n >= L:
                buf[:] = new[:, -L:]
            else:
                buf[:, :-n] = buf[:, n:].copy()
                buf[:, -n:] = new
        self._hn = np.minimum(L, self._hn + n)
        self._t += n * self.dt_s

    def servo_commands(self, nsteps: int) -> np.ndarray:
        """Direct mode: the commands (B, nsteps, N) of the next ``nsteps`` physics steps, each
        moving from the current command towards the held target by at most
        ``servo_speed_rad_s * dt`` per step (the target is constant over the control step,
        so the rate-limited path is a straight ramp that stops at the target)."""
        v = self.config.servo_speed_rad_s
        c0, tgt = self._servo_cmd[:, None, :], self._hold_cmd[:, None, :]
        if v <= 0:
            return np.broadcast_to(tgt, (len(c0), nsteps, self.N)).copy()
        reach = v * self.dt_s * np.arange(1, nsteps + 1)[None, :, None]
        d = tgt - c0
        return c0 + np.sign(d) * np.minimum(np.abs(d), reach)

    # --- reward and observation (shared with the dm_control task) ------------------------
    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """(F_a (B,), measured lags (B, N-1)) from each env's last cycle of history."""
        B, L = self.config.n_envs, self.cycle_steps
        fa = np.zeros(B)
        lags = np.zeros((B, self.N - 1))
        for n in np.unique(self._hn):
            sel = self._hn == n
            if n == 0:
                continue
            F = self._hF[sel, L - n :]
            fa[sel] = rw.cycle_mean_force_N(F, signed=self.target[sel] < 0)
            t = self.dt_s * np.arange(n)
            lags[sel] = rw.joint_lags_rad(self._hq[sel, L - n :], t, self.config.freq_hz, self.dt_s)
        return fa, lags

    def _observation(self, lags: np.ndarray) -> np.ndarray:
        obs = rw.thrust_observation(lags, self.target)
        if self.config.mode == "direct":
            q, qd = self._hq[:, -1], self._hqd[:, -1]
            obs = np.concatenate([q, 0.1 * qd, self._servo_cmd, obs], axis=1)
        return obs

    def _out(self, fa, lags, cmds, reward=None, done=None) -> TensorDict:
        B, f32 = self.config.n_envs, torch.float32
        d = {
            "observation": torch.as_tensor(self._observation(lags), dtype=f32),
            "force_N": torch.as_tensor(fa, dtype=f32)[:, None],
            "target_force_N": torch.as_tensor(self.target, dtype=f32)[:, None],
            "lags_rad": torch.as_tensor(lags, dtype=f32),
        }
        if self.config.log_joint_cmd:
            d["joint_cmd_rad"] = torch.as_tensor(cmds, dtype=f32)
        if reward is not None:
            d["reward"] = torch.as_tensor(reward, dtype=f32)[:, None]
        dn = torch.as_tensor(np.zeros(B, bool) if done is None else done)[:, None]
        d.update(done=dn, terminated=dn.clone(), truncated=torch.zeros_like(dn))
        return TensorDict(d, batch_size=[B])

    # --- EnvBase API -------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        c, B = self.config, self.config.n_envs
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(B).cpu().numpy().astype(bool)
        ids = np.arange(B) if mask is None else np.flatnonzero(mask)
        if len(ids) == 0:
            ids = np.arange(B)
        n = len(ids)
        lo, hi = c.target_range
        self.target[ids] = self.rng.uniform(lo, hi, n) if hi > lo else lo
        if self.fixed_targets is not None:
            self.target[ids] = np.broadcast_to(self.fixed_targets, (B,))[ids]
        lag_lo, lag_hi = c.initial_lag_range_rad
        lag0 = self.rng.uniform(lag_lo, lag_hi, (n, c.n_lags)) if lag_hi > lag_lo else np.full((n, c.n_lags), lag_lo)
        if self.fixed_initial_lags is not None:
            lag0 = np.broadcast_to(self.fixed_initial_lags, (B, c.n_lags))[ids]
        sim = self.sim
        sim.batch.reset(ids=ids.tolist())
        N = self.N
        psi0 = np.repeat(lag0[:, :1], N - 1, axis=1) if c.n_lags == 1 else lag0
        sim.cpg.set(freq_hz=c.freq_hz, psi_rad=psi0, amp_rad=c.amp_rad, offset_rad=c.offsets_rad, robots=ids)
        sim.cpg.reset(robots=ids)
        self._hold_cmd[ids] = 0.0
        self._servo_cmd[ids] = 0.0
        self._hn[ids] = 0
        self._t[ids] = 0.0
        self._steps[ids] = 0
        cmds = np.zeros((B, self.substeps, N))
        if self.warmup_steps > 0:
            if n != B:
                raise NotImplementedError("partial resets with a warm-up: every env of a batch resets together")
            tr, _ = self._run(self.warmup_steps)
            self._record(tr)
        fa, lags = self.measured()
        return self._out(fa, lags, cmds)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict["action"].detach().cpu().numpy().astype(float)
        c = self.config
        self._apply_action(a)
        if c.lock_first_action and c.mode == "cpg":
            first = np.flatnonzero((self._steps == 0) & (self._hn == 0))
            if len(first):
                self.sim.cpg.reset(robots=first)
        tr, cmds = self._run(self.substeps)
        self._record(tr)
        self._steps += 1
        fa, lags = self.measured()
        r = rw.thrust_reward(self.target, fa)
        done = self._steps >= c.episode_steps
        out = self._out(fa, lags, cmds, reward=r, done=done)
        lo, hi = c.target_range
        if c.retarget_each_step and hi > lo and not done.all():
            # the next decision's F_d (in the next observation; the reward above used the old one)
            cont = np.flatnonzero(~done)
            self.target[cont] = self.rng.uniform(lo, hi, len(cont))
            out["observation"] = torch.as_tensor(self._observation(lags), dtype=torch.float32)
        return out

    # --- helpers for evaluation --------------------------------------------------------------
    def set_target(self, target_force_N) -> None:
        """Change F_d of every env now (the goal-conditioned switching experiment)."""
        self.target[:] = np.broadcast_to(np.asarray(target_force_N, float), self.target.shape)

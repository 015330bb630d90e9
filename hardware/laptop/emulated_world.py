"""What the emulated load cell and cameras measure: the physical world behind the emulated rig.

:class:`PhysicalWorld` is a MuJoCo simulation of the robot (:class:`bcfrepl.sim.BatchSim`) fed, chunk
by chunk, with the angles the emulated servos reach, on the mount or free in the pool; its robot is
the hidden parameter set (:data:`HIDDEN_PARAMS`, :func:`hidden_params`) and its sensors add the noise
of :class:`WorldNoise`. :class:`ToyWorld` is a kinematic toy driven by the servo angles (no physics).
The devices that read them are :mod:`hardware.laptop.emulated_devices`; :mod:`hardware.laptop.emulators`
re-exports every name here.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from .emulated_devices import DynamixelBusEmulator


# ---------------------------------------------------------------- the toy world
class ToyWorld:
    """Force on the mount and head pose from the emulated servo angles (a kinematic toy, no physics)."""

    def __init__(
        self,
        bus: DynamixelBusEmulator,
        mount: str = "thrust",
        start_xy_m=(0.5, 1.25),
        speed_gain_m_per_rad: float = 0.1,
        yaw_gain_per_s: float = 1.5,
        seed: int = 0,
    ):
        self.bus, self.mount = bus, mount
        self.start_xy = np.array(start_xy_m, float)
        self.kv, self.kyaw = speed_gain_m_per_rad, yaw_gain_per_s
        self.rng = np.random.default_rng(seed)
        self.lock = threading.Lock()
        self._t = None
        self._q = None
        self.xy = self.start_xy.copy()
        self.yaw = 0.0
        self.act = self.dirn = self.mean_q = 0.0
        self.force_N = np.zeros(2)

    def step(self, now: float) -> None:
        with self.lock:
            q = self.bus.positions_rad()
            if self._t is None:
                self._t, self._q = now, q
                return
            dt = now - self._t
            if dt <= 1e-4:
                return
            w = (q - self._q) / dt
            self._t, self._q = now, q
            a = min(1.0, dt / 0.5)  # 0.5 s low-pass of the tail's activity and wave direction
            self.act += a * (abs(w[-1]) - self.act)
            self.dirn += a * (q[0] * w[1] - q[1] * w[0] - self.dirn)
            self.mean_q += a * (q.mean() - self.mean_q)
            self.force_N = np.array([0.15 * w[-1] ** 2, 1.0 * w[-1]]) + self.rng.normal(0, 0.01, 2)
            if self.mount != "thrust":
                v = self.kv * self.act * np.tanh(self.dirn / 0.05)
                self.yaw += self.kyaw * self.mean_q * dt
                self.xy = self.xy + v * dt * np.array([math.cos(self.yaw), math.sin(self.yaw)])

    def pose(self):
        with self.lock:
            return np.array([self.xy[0], self.xy[1], 0.03]), self.yaw


# ---------------------------------------------------------------- the physical world
#: the emulated robot's true parameters: the elongated-body family's free parameters
#: (bcfrepl.selection.design.FAMILIES["ebt"]), each inside its declared bounds and away from the default
#: (calibrated-ebt-speed). Only this process knows them; nothing it writes holds them.
HIDDEN_PARAMS = {
    "fin_span_m": 0.072,
    "fin_chord_m": 0.075,
    "big_head_mass_kg": 0.32,
    "head_yaw_inertia_rel": 1.3,
    "fin_fluidcoef[0]": 1.1,
    "all_fluidcoef[3]": 1.7,
    "body_fluidcoef[0]": 0.45,
    "ebt_added_mass_coef": 0.8,
}


def hidden_params(head: str = "big"):
    """The hidden set as a parameter set (the elongated-body family applied to its base, whose head
    is the big one; ``head='small'`` then swaps in the small head of the base set, as a trial does)."""
    from bcfrepl.selection.design import FAMILIES

    fam = FAMILIES["ebt"]
    return fam.apply([HIDDEN_PARAMS[f.key] for f in fam.free]).replace(name="emulated-robot", head=head)


class WorldNoise:
    """What the emulated sensors add (assumptions of the emulator, declared here)."""

    load_cell_noise_N = 0.02  #: white noise per axis (std)
    load_cell_bias_N = 0.15  #: std of the per-session zero offset (the trial's tare removes it)
    mocap_noise_m = 0.0005  #: position noise per axis (std)
    mocap_yaw_noise_rad = 0.004  #: heading noise (std)
    mocap_dropout = 0.02  #: probability that a camera frame is dropped
    marker_height_m = 0.03  #: head markers above the water


class PhysicalWorld:
    """The robot's physics behind the emulated load cell and cameras (see the module doc).

    A thread steps a one-robot :class:`bcfrepl.sim.BatchSim` of the hidden parameter set up to
    the wall clock every ``chunk_s``; the commands of each physics step are the emulated servos'
    positions (the bus's history) at that step's time, so the model's stiff position servos
    follow the angles the servos really reached. Forces and head poses are kept with their
    monotonic times for the sensors to sample (:meth:`force_at`, :meth:`pose_stamped`).
    """

    def __init__(
        self,
        bus: DynamixelBusEmulator,
        mount: str = "thrust",
        head: str = "big",
        seed: int = 0,
        start_xy_m=(0.5, 1.25),
        chunk_s: float = 0.01,
        lag_s: float = 0.0,
        noise: WorldNoise | None = None,
        params=None,
    ):
        from bcfrepl.sim import BatchSim

        self.bus, self.mount, self.head, self.noise = bus, mount, head, noise or WorldNoise()
        #: the robot's true set: :func:`hidden_params`, or another hidden one (a fit study's draw)
        self.params = hidden_params(head) if params is None else params.replace(head=head)
        self.sim = BatchSim(self.params, mount, nsim=1, nthread=1)
        #: every physics step's command is interpolated between two servo positions (the bus's own
        #: model is sampled at the end of each chunk, :meth:`advance`): holding the last recorded one
        #: instead puts a step into the commands wherever the daemon's bus traffic pauses, and the
        #: model's stiff servos turn steps into jerks (a backward gait then swam forward, and a loaded
        #: machine's stalls put several newtons of chatter into the force: measured). ``lag_s`` keeps
        #: the simulation that far behind the wall clock (0: the bus is sampled at the chunk's end)
        self.dt_s, self.chunk_s, self.lag_s = self.sim.dt_s, float(chunk_s), float(lag_s)
        self.n = self.params.n_joints
        self.start_xy = np.array(start_xy_m, float)
        self.rng = np.random.default_rng(seed)
        self.lock = threading.Lock()
        self.resets = 0
        self.unstable = 0
        self.wall_per_sim = []  #: wall time per simulated second of each chunk (the cost)
        self.reset()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="physical-world")
        self._thread.start()

    def reset(self) -> None:
        """The robot straight and at rest at the start (the operator puts it back between trials)."""
        with self.lock:
            self.sim.reset()
            self._t0 = time.monotonic()
            self._steps = 0
            self._t = np.zeros(0)
            self._F = np.zeros((0, 2))
            self._tp = np.array([self._t0])
            self._P = np.array([[*self.start_xy, 0.0]])  # head x, y (pool frame) and yaw
            self.bias_N = self.rng.normal(0, self.noise.load_cell_bias_N, 2) if self.mount == "thrust" else np.zeros(2)
            self.resets += 1

    def _angles_at(self, ts: np.ndarray) -> np.ndarray:
        h = self.bus.history[-400:]
        if not h:
            return np.zeros((len(ts), self.n))
        th = np.array([e[0] for e in h])
        q = np.array([e[1] for e in h])
        return np.stack([np.interp(ts, th, q[:, i]) for i in range(self.n)], -1)

    def advance(self, now: float) -> None:
        with self.lock:
            n = int((now - self._t0) / self.dt_s) - self._steps
            if n <= 0:
                return
            w0 = time.perf_counter()
            if hasattr(self.bus, "positions_rad"):
                self.bus.positions_rad()  # the servos' own model advanced to now: a recorded position at now
            ts = self._t0 + (self._steps + np.arange(n)) * self.dt_s  # each step's start
            tr = self.sim.run(n, commands=self._angles_at(ts)[None])
            self._steps += n
            t_end = ts + self.dt_s
            if tr.unstable[0]:  # never seen inside the bounds; the operator would restart the trial
                self.unstable += 1
            if self.mount == "thrust":
                keep = self._t > t_end[-1] - 2.0
                self._t = np.concatenate([self._t[keep], t_end])
                self._F = np.concatenate([self._F[keep], tr.mount_force_N[0]])
            keep = self._tp > t_end[-1] - 2.0
            yaw = np.unwrap(np.concatenate([self._P[keep][-1:, 2], tr.heading_rad[0]]))[1:]
            pose = np.concatenate([tr.head_xy_m[0] + self.start_xy, yaw[:, None]], 1)
            self._tp = np.concatenate([self._tp[keep], t_end])
            self._P = np.concatenate([self._P[keep], pose])
            self.wall_per_sim.append((time.perf_counter() - w0) / (n * self.dt_s))
            del self.wall_per_sim[:-500]

    def _run(self) -> None:
        while not self._stop.wait(self.chunk_s):
            try:
                self.advance(time.monotonic() - self.lag_s)
            except Exception as e:  # keep the site up; the trial sees frozen sensors and faults on them
                print(f"physical world: {type(e).__name__}: {e}", flush=True)
                time.sleep(0.5)

    # --- what the sensors read -------------------------------------------------------
    def step(self, now: float) -> None:  # the ToyWorld interface: the thread does the stepping
        pass

    def time_mono(self) -> float:
        """The monotonic time the simulation has reached."""
        with self.lock:
            return self._t0 + self._steps * self.dt_s

    def force_at(self, t_mono: np.ndarray) -> np.ndarray:
        """The force on the mount (N, x y) at these times, with the session's bias and noise."""
        t_mono = np.atleast_1d(np.asarray(t_mono, float))
        with self.lock:
            if not len(self._t):
                F = np.zeros((len(t_mono), 2))
            else:
                F = np.stack([np.interp(t_mono, self._t, self._F[:, i]) for i in range(2)], -1)
        return F + self.bias_N + self.rng.normal(0, self.noise.load_cell_noise_N, F.shape)

    @property
    def force_N(self) -> np.ndarray:
        return self.force_at([self.time_mono()])[0]

    def pose_at(self, t_mono: float):
        """(position in the pool frame m, yaw rad) of the head at this time, with the cameras' noise."""
        with self.lock:
            x, y, yaw = (np.interp(t_mono, self._tp, self._P[:, i]) for i in range(3))
        nz = self.noise
        p = np.array([x, y, nz.marker_height_m]) + self.rng.normal(0, nz.mocap_noise_m, 3)
        return p, float(yaw + self.rng.normal(0, nz.mocap_yaw_noise_rad))

    def pose(self):
        return self.pose_at(self.time_mono())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

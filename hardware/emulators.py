"""Emulated devices of the rig, for tests and for trying the suite without a robot (paper Sec. 4).

Each emulator speaks the real device's protocol, so the real drivers run unchanged:

- :class:`DynamixelBusEmulator`: Dynamixel Protocol 2.0 servos on a pseudo-terminal:
  packets with header, byte stuffing and CRC-16, status replies, PING / READ / WRITE /
  SYNC READ / SYNC WRITE / REBOOT, the X-series control-table addresses
  :mod:`hardware.servos` uses; each servo's position follows its goal as a first-order
  system (time constant ``tau_s``) with a speed limit. ``dynamixel-sdk`` opens the pty's
  device name like a USB adapter;
- :class:`NatNetServerEmulator`: a NatNet 3.1 server on loopback UDP streaming the head's
  rigid body (in Motive's y-up frame);
- :class:`SerialLoggerEmulator`: a load-cell data recorder on a pty writing ``t_ms,raw_x,raw_y``;
- (the I2C and GPIO fakes, :class:`hardware.fakes.FakeSMBus` and ``FakeHX711Pins``, live in
  :mod:`hardware.fakes`: the daemon itself runs on them);
- :class:`PhysicalWorld`: what the emulated load cell and cameras measure: a MuJoCo
  simulation of the robot (:class:`bcfrepl.sim.BatchSim`, the suite's physics core) fed, chunk
  by chunk, with the angles the emulated servos actually reach, on the mount or free in the
  pool. Its robot is a **hidden parameter set** (:data:`HIDDEN_PARAMS`: a fin, a head mass and
  fluid coefficients of the elongated-body family, inside the model-selection bounds and away
  from the suite's default), which lives in this process alone: no log, configuration or file
  of the site holds it, so ``bcfrepl rig fit`` has to find it from the measurements. The
  sensors add a per-session load-cell bias and white noise, mocap noise, latency and dropped
  camera frames (:class:`WorldNoise`);
- :class:`ToyWorld`: a kinematic toy driven by the servo angles (no physics), kept for the
  device tests that need only a signal;
- :class:`EmulatedSite`: all of the above plus ``bcfrepl-robotd`` as a subprocess, and the
  laptop configuration that points at them.
"""

from __future__ import annotations

import math
import os
import select
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np

from . import natnet
from .servos import (
    ADDR,
    CENTER_TICK,
    CURRENT_A_PER_UNIT,
    RAD_PER_TICK,
    VELOCITY_RAD_S_PER_UNIT,
)

# ---------------------------------------------------------------- Protocol 2.0 framing
_CRC_TABLE = []
for _i in range(256):
    _c = _i << 8
    for _ in range(8):
        _c = ((_c << 1) ^ 0x8005) if _c & 0x8000 else (_c << 1)
    _CRC_TABLE.append(_c & 0xFFFF)


def crc16(data: bytes) -> int:
    """CRC-16 (polynomial 0x8005, init 0, no reflection) of Dynamixel Protocol 2.0."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in the instruction/parameter field."""
    out = bytearray()
    for b in body:
        out.append(b)
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if len(out) >= 3 and out[-3:] == b"\xff\xff\xfd" and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def make_packet(dxl_id: int, instr: int, params: bytes, error: int | None = None) -> bytes:
    body = bytes([instr]) + (bytes([error]) if error is not None else b"") + params
    body = stuff(body)
    head = b"\xff\xff\xfd\x00" + bytes([dxl_id]) + struct.pack("<H", len(body) + 2)
    pkt = head + body
    return pkt + struct.pack("<H", crc16(pkt))


class _Servo:
    def __init__(self, dxl_id, model=1060, voltage_V=12.0):
        self.id = dxl_id
        self.table = bytearray(256)
        self.table[0:2] = struct.pack("<H", model)
        self.table[2] = 52  # firmware
        self.table[11] = 3  # position control
        self.pos_rad = 0.0  # servo frame, from the centre
        self.vel_rad_s = 0.0
        self.voltage_V = voltage_V
        self.set_u("Goal_Position", CENTER_TICK)
        self.sync_table()

    def u(self, key):
        a, n = ADDR[key]
        return int.from_bytes(self.table[a : a + n], "little")

    def set_u(self, key, v):
        a, n = ADDR[key]
        self.table[a : a + n] = int(v % (1 << (8 * n))).to_bytes(n, "little")

    def sync_table(self):
        self.set_u("Present_Position", int(round(CENTER_TICK + self.pos_rad / RAD_PER_TICK)))
        self.set_u("Present_Velocity", int(round(self.vel_rad_s / VELOCITY_RAD_S_PER_UNIT)))
        cur = 0.05 + 0.15 * abs(self.vel_rad_s)  # A: holding + speed-dependent draw (a toy)
        self.set_u("Present_Current", int(round(cur / CURRENT_A_PER_UNIT)))
        self.set_u("Present_Input_Voltage", int(round(self.voltage_V * 10)))
        self.table[ADDR["Present_Temperature"][0]] = 31


class _PtyDevice:
    """A device behind a pseudo-terminal, served by a daemon thread (``_run``): the driver opens
    ``port`` as it would the real serial device."""

    def _open_pty(self, blocking: bool = True) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        if not blocking:
            os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)

    def _start(self, name: str) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name=name)
        self._thread.start()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=1)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class DynamixelBusEmulator(_PtyDevice):
    """Dynamixel X-series servos on a pty (see module doc). ``port`` is the device to open."""

    def __init__(
        self,
        ids=(1, 2, 3, 4),
        tau_s: float = 0.02,
        max_speed_rad_s: float = 6.0,
        voltage_V: float = 12.0,
        record: bool = True,
    ):
        self.servos = {i: _Servo(i, voltage_V=voltage_V) for i in ids}
        self.tau_s, self.max_speed_rad_s = float(tau_s), float(max_speed_rad_s)
        self._open_pty()
        self.lock = threading.Lock()
        self.packets = {"ok": 0, "crc_error": 0}
        self.record = record
        self.history: list = []  # (t, positions rad (servo frame) by id order, goals rad)
        self._t = time.monotonic()
        self._start("dxl-emulator")

    # --- the servo model -----------------------------------------------------------
    def _advance(self, now: float) -> None:
        dt = now - self._t
        if dt <= 0:
            return
        self._t = now
        a = math.exp(-dt / self.tau_s)
        for s in self.servos.values():
            if s.table[ADDR["Torque_Enable"][0]]:
                goal = (s.u("Goal_Position") - CENTER_TICK) * RAD_PER_TICK
                new = goal + (s.pos_rad - goal) * a
                lim = self.max_speed_rad_s * dt
                new = s.pos_rad + max(-lim, min(lim, new - s.pos_rad))
                s.vel_rad_s = (new - s.pos_rad) / dt
                s.pos_rad = new
            else:
                s.vel_rad_s = 0.0
            s.sync_table()
        if self.record:
            self.history.append(
                (
                    now,
                    [s.pos_rad for s in self.servos.values()],
                    [(s.u("Goal_Position") - CENTER_TICK) * RAD_PER_TICK for s in self.servos.values()],
                )
            )
            if len(self.history) > 200_000:
                del self.history[:100_000]

    def positions_rad(self) -> np.ndarray:
        with self.lock:
            self._advance(time.monotonic())
            return np.array([s.pos_rad for s in self.servos.values()])

    def set_position_rad(self, dxl_id: int, servo_rad: float) -> None:
        """Move a servo by hand (torque off), as the calibration asks the user to."""
        with self.lock:
            self.servos[dxl_id].pos_rad = float(servo_rad)
            self.servos[dxl_id].sync_table()

    def inject_error(self, dxl_id: int, bit: int = 5) -> None:
        """Set a Hardware_Error_Status bit (5 = overload) on one servo."""
        with self.lock:
            self.servos[dxl_id].table[ADDR["Hardware_Error_Status"][0]] |= 1 << bit

    # --- the wire ------------------------------------------------------------------
    def _run(self):
        buf = b""
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            while True:
                i = buf.find(b"\xff\xff\xfd\x00")
                if i < 0:
                    buf = buf[-3:]
                    break
                buf = buf[i:]
                if len(buf) < 7:
                    break
                n = struct.unpack_from("<H", buf, 5)[0]
                if len(buf) < 7 + n:
                    break
                pkt, buf = buf[: 7 + n], buf[7 + n :]
                if crc16(pkt[:-2]) != struct.unpack_from("<H", pkt, len(pkt) - 2)[0]:
                    self.packets["crc_error"] += 1
                    continue
                self.packets["ok"] += 1
                body = unstuff(pkt[7:-2])
                with self.lock:
                    self._advance(time.monotonic())
                    out = self._handle(pkt[4], body[0], body[1:])
                if out:
                    os.write(self.master, out)

    def _status(self, s: _Servo, params: bytes = b"") -> bytes:
        err = 0x80 if s.table[ADDR["Hardware_Error_Status"][0]] else 0
        return make_packet(s.id, 0x55, params, err)

    def _handle(self, dxl_id: int, instr: int, p: bytes) -> bytes:
        out = b""
        if instr == 0x82 and dxl_id == 0xFE:  # sync read
            a, n = struct.unpack_from("<HH", p)
            for i in p[4:]:
                if i in self.servos:
                    out += self._status(self.servos[i], bytes(self.servos[i].table[a : a + n]))
            return out
        if instr == 0x83 and dxl_id == 0xFE:  # sync write
            a, n = struct.unpack_from("<HH", p)
            k = 4
            while k + 1 + n <= len(p):
                i = p[k]
                if i in self.servos:
                    self.servos[i].table[a : a + n] = p[k + 1 : k + 1 + n]
                k += 1 + n
            return b""
        s = self.servos.get(dxl_id)
        if s is None:
            return b""
        if instr == 0x01:  # ping
            return self._status(s, bytes(s.table[0:3]))
        if instr == 0x02:  # read
            a, n = struct.unpack_from("<HH", p)
            return self._status(s, bytes(s.table[a : a + n]))
        if instr == 0x03:  # write
            (a,) = struct.unpack_from("<H", p)
            s.table[a : a + len(p) - 2] = p[2:]
            return self._status(s)
        if instr == 0x08:  # reboot: clears the hardware error
            s.table[ADDR["Hardware_Error_Status"][0]] = 0
            return self._status(s)
        return make_packet(s.id, 0x55, b"", 0x02)  # instruction error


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
#: (bcfrepl.selection.FAMILIES["ebt"]), each inside its declared bounds and away from the default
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
    from bcfrepl.selection import FAMILIES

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


# ---------------------------------------------------------------- NatNet server
def _yup(pos_pool, yaw):
    """Pool frame (z up) -> Motive's default y-up frame: (x, y, z)_pool = (x, -z, y)_motive."""
    x, y, z = pos_pool
    p = (x, z, -y)
    # a yaw about pool z is a rotation about Motive's +y: q = (0, sin(yaw/2), 0, cos(yaw/2))
    return p, (0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2))


class NatNetServerEmulator:
    """Answers NAT_CONNECT on a loopback UDP port and streams frames to the client at ``rate_hz``."""

    def __init__(
        self,
        world: ToyWorld,
        rate_hz: float = 100.0,
        rigid_body_id: int = 1,
        host: str = "127.0.0.1",
        version=(3, 1),
        latency_s: float = 0.004,
        dropout: float = 0.0,
        seed: int = 0,
    ):
        self.world, self.rate_hz, self.rb = world, float(rate_hz), int(rigid_body_id)
        self.dropout, self._rng = float(dropout), np.random.default_rng(seed)
        self.dropped = 0
        self.version, self.latency_s = version, latency_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.clients: set = set()
        self.frames = 0
        self.paused = threading.Event()  # set: stream nothing (tracking lost)
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._listen, daemon=True, name="natnet-cmd"),
            threading.Thread(target=self._stream, daemon=True, name="natnet-data"),
        ]
        for t in self._threads:
            t.start()

    def _listen(self):
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, OSError):
                continue
            if len(data) >= 4 and struct.unpack_from("<H", data)[0] == natnet.NAT_CONNECT:
                self.clients.add(addr)
                self.sock.sendto(natnet.pack_server_info((*self.version, 0, 0)), addr)

    def _stream(self):
        k = 0
        t_next = time.monotonic()
        while not self._stop.is_set():
            t_next += 1.0 / self.rate_hz
            time.sleep(max(0.0, t_next - time.monotonic()))
            now = time.monotonic()
            self.world.step(now)
            k += 1
            if self.paused.is_set() or not self.clients:
                continue
            if self.dropout and self._rng.random() < self.dropout:  # a frame the cameras missed
                self.dropped += 1
                continue
            t_exp = now - self.latency_s  # the exposure
            p, q = _yup(*(self.world.pose_at(t_exp) if hasattr(self.world, "pose_at") else self.world.pose()))
            ts = t_exp - self._t0  # Motive's timestamp: s since its start, at exposure
            pkt = natnet.pack_frame(k, [(self.rb, p, q, True)], ts, self.version)
            for c in list(self.clients):
                try:
                    self.sock.sendto(pkt, c)
                except OSError:
                    pass
            self.frames += 1

    def close(self):
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1)
        self.sock.close()


# ---------------------------------------------------------------- serial logger
class SerialLoggerEmulator(_PtyDevice):
    """A load-cell recorder on a pty: ``t_ms,raw_x,raw_y`` lines at ``rate_hz`` (raw = zero + F / slope)."""

    def __init__(self, world: ToyWorld, rate_hz: float = 500.0, n_per_unit=(1e-4, 1e-4), zero_raw=(8000, -5000)):
        self.world, self.rate_hz = world, float(rate_hz)
        self.n_per_unit, self.zero_raw = np.array(n_per_unit), np.array(zero_raw, float)
        self.extra_N = np.zeros(2)  #: a known load hung on the cell (calibration tests)
        self._open_pty(blocking=False)
        self.lines = 0
        self._t0 = time.monotonic()
        self._start("serial-logger-emulator")

    def _run(self):
        k = 0  # the recorder's sample clock: sample k is taken at k / rate_hz
        while not self._stop.is_set():
            time.sleep(0.01)  # a recorder sends in bursts
            now = time.monotonic()
            self.world.step(now)
            out = []
            upto = self.world.time_mono() if hasattr(self.world, "force_at") else now
            kk = np.arange(k, max(k, int((upto - self._t0) * self.rate_hz)))
            if len(kk):
                if hasattr(self.world, "force_at"):  # the force at each sample's own time
                    F = self.world.force_at(self._t0 + kk / self.rate_hz) + self.extra_N
                else:
                    F = np.broadcast_to(self.world.force_N + self.extra_N, (len(kk), 2))
                raw = np.round(self.zero_raw + F / self.n_per_unit)
                out = [f"{i * 1000 / self.rate_hz:.1f},{r[0]:.0f},{r[1]:.0f}\n" for i, r in zip(kk, raw)]
                k = int(kk[-1]) + 1
            try:
                os.write(self.master, "".join(out).encode())
                self.lines += len(out)
            except (BlockingIOError, OSError):
                pass  # nobody reading: the recorder's buffer overflows, samples are lost


# ---------------------------------------------------------------- the whole site
def _die_with_parent():
    """Linux: the child gets SIGTERM when the process that started it dies (no orphans left running)."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class EmulatedSite:
    """Emulators + ``bcfrepl-robotd`` (subprocess) + the laptop's config, in ``workdir``.

    ``start()`` returns the path of the laptop configuration (``rig.toml``) a trial uses
    (``bcfrepl rig run ... --backend hardware --config workdir/rig.toml``); ``stop()`` ends it all,
    and with ``remove_dir`` also deletes ``workdir`` (a temporary one: keys and configs only).
    """

    def __init__(
        self,
        workdir,
        mount: str = "thrust",
        loop_hz: float = 100.0,
        load_cell: str = "serial",
        seed: int = 0,
        watchdog_s: float = 0.2,
        in_process: bool = True,
        heartbeat_s: float = 0.5,
        gait_ramp_s: float = 0.5,
        world: str = "physics",
        head: str = "big",
        remove_dir: bool = False,
        linger_s: float | None = None,
        log_path: str | os.PathLike | None = None,
        hidden: str | os.PathLike | None = None,
    ):
        self.dir = Path(workdir)
        self.remove_dir = remove_dir
        self.mount, self.loop_hz, self.load_cell, self.seed = mount, loop_hz, load_cell, seed
        self.watchdog_s = watchdog_s
        self.heartbeat_s, self.gait_ramp_s = heartbeat_s, gait_ramp_s
        self.world_kind, self.head = world, head
        self.proc = None
        self.echo = None  #: a callable that also gets each of the daemon's log lines (the hosted site's own log)
        self.daemon_log: list = []
        self.bus = self.world = self.natnet = self.logger = None
        self.in_process = in_process
        self.host = None
        #: hosted apart (``in_process=False``), the site outlives its laptop as a robot does: when the
        #: process that started it dies (killed, crashed) the daemon keeps running for this long,
        #: enough for its heartbeat watchdog and the gait's ramp out, then the site stops
        self.linger_s = heartbeat_s + gait_ramp_s + 2.0 if linger_s is None else float(linger_s)
        self.log_path = None if log_path is None else Path(log_path)  #: hosted: the site's log is also appended here
        #: a parameter file of the robot's true set instead of :data:`HIDDEN_PARAMS` (a fit study's
        #: hidden draw); only the emulator reads it
        self.hidden = None if hidden is None else Path(hidden)

    def start(self, timeout_s: float = 30.0) -> Path:
        if not self.in_process:  # the emulators in their own process (no GIL shared with the caller)
            return self._start_host(timeout_s)
        from .keys import generate_keys

        self.dir.mkdir(parents=True, exist_ok=True)
        keys = generate_keys(self.dir / "keys", quiet=True)
        self.bus = DynamixelBusEmulator()
        if self.world_kind == "physics":
            truth = None
            if self.hidden is not None:
                from bcfrepl.params import load_params

                truth = load_params(self.hidden)
            self.world = PhysicalWorld(self.bus, self.mount, self.head, seed=self.seed, params=truth)
            self.natnet = NatNetServerEmulator(
                self.world,
                latency_s=self.world.lag_s + self.world.chunk_s + 0.005,  # the world runs behind the wall clock
                dropout=self.world.noise.mocap_dropout,
                seed=self.seed + 1,
            )
        else:
            self.world = ToyWorld(self.bus, self.mount, seed=self.seed)
            self.natnet = NatNetServerEmulator(self.world)
        if self.load_cell == "serial":
            self.logger = SerialLoggerEmulator(self.world)
        with socket.socket() as s:  # a free loopback port for the daemon
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        self.endpoint = f"tcp://127.0.0.1:{port}"
        dcfg = self.dir / "robotd.toml"
        dcfg.write_text(f"""# generated by hardware.emulators.EmulatedSite
[daemon]
bind = "{self.endpoint}"
loop_hz = {self.loop_hz}
watchdog_s = {self.watchdog_s}
heartbeat_s = {self.heartbeat_s}
gait_ramp_s = {self.gait_ramp_s}
server_secret_key = "{keys["server_secret"]}"
authorized_keys = "{keys["authorized"]}"

# the emulated bus is a Python thread of a process that also steps the physics, on a machine that
# may be loaded: a few late status packets in a row are not a servo fault here (the robot's own
# robotd.example.toml keeps 3)
fault_after_bus_errors = 20

[servos]
kind = "dynamixel"
port = "{self.bus.port}"
baud = 1000000
latency_timer_ms = 100  # the emulator is a Python thread on a shared machine, not an FTDI chip

[power]
kind = "ina219"
i2c_bus = "emulated"
""")
        lc = ""
        if self.load_cell == "serial":
            (self.dir / "load_cell_calibration.toml").write_text(
                f"n_per_unit = [{self.logger.n_per_unit[0]}, {self.logger.n_per_unit[1]}]\n"
                f'zero_raw = [{self.logger.zero_raw[0]}, {self.logger.zero_raw[1]}]\nsource = "emulator"\n'
            )
            lc = f"""
[load_cell]
kind = "serial"
port = "{self.logger.port}"
baud = 115200
rate_hz = {self.logger.rate_hz}
timeout_s = 1.0
calibration = "load_cell_calibration.toml"
"""
        rcfg = self.dir / "rig.toml"
        rcfg.write_text(f"""# generated by hardware.emulators.EmulatedSite: the laptop side, pointing at the emulators
[link]
# the laptop-side timeouts are relaxed for emulators sharing a loaded machine (the real robot's
# rig.example.toml keeps 0.3 s); the daemon's watchdog stays at {self.watchdog_s} s
link_timeout_s = 1.0
endpoint = "{self.endpoint}"
server_public_key = "{keys["server_public"]}"
client_secret_key = "{keys["client_secret"]}"
{lc}
[mocap]
kind = "natnet"
server = "127.0.0.1"
command_port = {self.natnet.port}
rigid_body_id = 1
up_axis = "y"
rate_hz = {self.natnet.rate_hz}
timeout_s = 1.0
""")
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hardware.robotd", "--config", str(dcfg)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=root,
            preexec_fn=_die_with_parent,
        )
        t_end = time.monotonic() + timeout_s
        while True:
            line = self.proc.stdout.readline()
            if line:
                self.daemon_log.append(line.rstrip())
            if line.startswith("READY"):
                break
            if (not line and self.proc.poll() is not None) or time.monotonic() > t_end:
                self.stop()
                raise RuntimeError("emulated robotd did not start: " + " | ".join(self.daemon_log[-5:]))
        threading.Thread(target=self._pump, daemon=True, name="robotd-log").start()
        return rcfg

    def _start_host(self, timeout_s):
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.host = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hardware.emulators",
                "--dir",
                str(self.dir),
                "--mount",
                self.mount,
                "--loop-hz",
                str(self.loop_hz),
                "--seed",
                str(self.seed),
                "--world",
                self.world_kind,
                "--head",
                self.head,
                "--heartbeat-s",
                str(self.heartbeat_s),
                "--gait-ramp-s",
                str(self.gait_ramp_s),
                "--watchdog-s",
                str(self.watchdog_s),
                "--linger-s",
                str(self.linger_s),
                "--parent-pid",
                str(os.getpid()),
            ]
            + (["--remove-dir"] if self.remove_dir else [])
            + (["--log", str(self.log_path)] if self.log_path else [])
            + (["--hidden", str(self.hidden)] if self.hidden else []),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=root,
            start_new_session=True,  # a Ctrl-C or kill of the laptop's process group does not reach the robot
        )
        t_end = time.monotonic() + timeout_s
        lines = []
        while True:
            line = self.host.stdout.readline()
            if line.startswith("SITE "):
                break
            lines.append(line.rstrip())
            if (not line and self.host.poll() is not None) or time.monotonic() > t_end:
                self.stop()
                raise RuntimeError("emulated site did not start: " + " | ".join(lines[-5:]))
        self.proc = None
        threading.Thread(
            target=lambda: [self.daemon_log.append(x.rstrip()) for x in self.host.stdout], daemon=True
        ).start()
        return Path(line.split(" ", 1)[1].strip())

    def reset_world(self) -> None:
        """Put the robot back at the start, straight and at rest (between trials, as the operator does)."""
        if self.host is not None and self.host.poll() is None:
            self.host.stdin.write("reset\n")
            self.host.stdin.flush()
        elif self.world is not None and hasattr(self.world, "reset"):
            self.world.reset()

    def _pump(self):
        for line in self.proc.stdout:
            self.daemon_log.append(line.rstrip())
            if self.echo is not None:
                self.echo(line.rstrip())

    def stop(self) -> None:
        if self.host is not None and self.host.poll() is None:
            self.host.terminate()
            try:
                self.host.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.host.kill()
                self.host.wait()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for d in (self.natnet, self.logger, self.world if hasattr(self.world, "close") else None, self.bus):
            if d is not None:
                d.close()
        self.natnet = self.logger = self.bus = None
        if self.remove_dir:
            shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()


def main(argv=None) -> int:
    """``python -m hardware.emulators --dir D``: host an EmulatedSite until SIGTERM; prints ``SITE <rig.toml>``."""
    import argparse
    import signal

    ap = argparse.ArgumentParser(prog="python -m hardware.emulators")
    ap.add_argument("--dir", required=True)
    ap.add_argument("--mount", default="thrust", choices=("thrust", "swim"))
    ap.add_argument("--loop-hz", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--world", default="physics", choices=("physics", "toy"))
    ap.add_argument("--head", default="big", choices=("big", "small"))
    ap.add_argument("--heartbeat-s", type=float, default=0.5)
    ap.add_argument("--gait-ramp-s", type=float, default=0.5)
    ap.add_argument("--watchdog-s", type=float, default=0.2)
    ap.add_argument("--linger-s", type=float, default=3.0, help="how long the site outlives --parent-pid")
    ap.add_argument("--parent-pid", type=int, default=0, help="the laptop's process (0: none watched)")
    ap.add_argument("--remove-dir", action="store_true", help="delete --dir when the site stops")
    ap.add_argument("--log", default=None, help="also append the site's log (the daemon's lines) to this file")
    ap.add_argument("--hidden", default=None, help="the robot's true parameter file (default: HIDDEN_PARAMS)")
    a = ap.parse_args(argv)
    log_file = open(a.log, "a", buffering=1) if a.log else None  # noqa: SIM115  (open for the site's life)

    def say(line: str) -> None:
        """One log line: to the file first (it outlives the laptop), then to stdout while the laptop reads it."""
        if log_file is not None:
            log_file.write(f"{time.monotonic():.4f} {line}\n")
        try:
            print(line, flush=True)
        except (BrokenPipeError, OSError):
            pass  # the laptop is gone; the robot carries on

    site = EmulatedSite(
        a.dir,
        a.mount,
        a.loop_hz,
        seed=a.seed,
        world=a.world,
        head=a.head,
        watchdog_s=a.watchdog_s,
        heartbeat_s=a.heartbeat_s,
        gait_ramp_s=a.gait_ramp_s,
        remove_dir=a.remove_dir,
        hidden=a.hidden,
    )
    site.echo = say
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    cfg = site.start()
    say(f"SITE {cfg}")

    def commands():  # one word a line on stdin: "reset" puts the robot back at the start
        for line in sys.stdin:
            if line.strip() == "reset" and site.world is not None and hasattr(site.world, "reset"):
                site.world.reset()

    threading.Thread(target=commands, daemon=True, name="site-commands").start()
    t_gone = None
    try:
        while not stop.wait(0.05):
            if site.proc.poll() is not None:
                say("robotd exited: " + " | ".join(site.daemon_log[-3:]))
                return 1
            if a.parent_pid and t_gone is None and os.getppid() != a.parent_pid:
                t_gone = time.monotonic()  # the laptop died: the robot runs on, as a real one does
                say(f"site: laptop process {a.parent_pid} gone; the site stops in {a.linger_s:g} s")
            if t_gone is not None and time.monotonic() - t_gone > a.linger_s:
                break
    finally:
        site.stop()
        say("site: stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The rig's devices emulated over their real protocols, so the real drivers run unchanged.

- :class:`DynamixelBusEmulator`: Dynamixel Protocol 2.0 servos on a pseudo-terminal (packets with
  header, byte stuffing and CRC-16: :func:`make_packet`, :func:`stuff`, :func:`unstuff`,
  :func:`crc16`), each servo's position following its goal as a first-order system with a speed limit;
- :class:`NatNetServerEmulator`: a NatNet 3.1 server on loopback UDP streaming the head's rigid body
  (in Motive's y-up frame);
- :class:`SerialLoggerEmulator`: a load-cell data recorder on a pty writing ``t_ms,raw_x,raw_y``.

What they measure comes from a world (:mod:`hardware.laptop.emulated_world`); the site that runs them
with the daemon is :mod:`hardware.laptop.emulators`, which re-exports every name here.
"""

from __future__ import annotations

import math
import os
import select
import socket
import struct
import threading
import time
import tty

import numpy as np

from ..robot.servos import (
    ADDR,
    CENTER_TICK,
    CURRENT_A_PER_UNIT,
    RAD_PER_TICK,
    VELOCITY_RAD_S_PER_UNIT,
)
from . import natnet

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
        world,  # an emulated_world.ToyWorld or PhysicalWorld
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

    def __init__(self, world, rate_hz: float = 500.0, n_per_unit=(1e-4, 1e-4), zero_raw=(8000, -5000)):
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

"""OptiTrack NatNet client for the head's rigid body (paper Sec. 4.2: four infrared cameras).

Implements the documented NatNet UDP protocol (message = uint16 id, uint16 payload size,
payload; little endian) for streams of NatNet 3.x and 4.x: ``NAT_CONNECT`` to the server's
command port (1510), ``NAT_SERVERINFO`` reply (application name, versions, clock
frequency), then ``NAT_FRAMEOFDATA`` frames: on the multicast group (Motive's default,
239.255.42.99:1511) or, in unicast, to the client's own sockets (read from both, as
NaturalPoint's sample client does). Only the rigid bodies of a frame are decoded; the
other sections are skipped with their counts (and, from 4.1, their byte sizes).
:func:`pack_frame` / :func:`pack_server_info` write the same format (the emulator).

The maintained PyPI options were weighed: ``natnet`` 0.3.0 targets NatNet 2.x/3.0 and is
unmaintained since 2019; NaturalPoint's own client is not on PyPI. ~150 lines of protocol
here are cheaper than either. Qualisys (``qtm-rt``) is not implemented: our rig is OptiTrack.
"""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np

NAT_CONNECT, NAT_SERVERINFO, NAT_FRAMEOFDATA, NAT_KEEPALIVE = 0, 1, 7, 10
MULTICAST = "239.255.42.99"


def _msg(msg_id: int, payload: bytes) -> bytes:
    return struct.pack("<HH", msg_id, len(payload)) + payload


def pack_server_info(version=(3, 1, 0, 0), app="Motive", clock_hz: int = 10_000_000) -> bytes:
    name = app.encode()[:255].ljust(256, b"\0")
    return _msg(
        NAT_SERVERINFO,
        name + bytes([2, 3, 0, 0]) + bytes(version) + struct.pack("<QH?4s", clock_hz, 1511, False, b"\0" * 4),
    )


def pack_frame(frame: int, bodies, timestamp_s: float, version=(3, 1), stamps=(0, 0, 0)) -> bytes:
    """A NAT_FRAMEOFDATA of NatNet ``version`` with rigid bodies [(id, (x, y, z), (qx, qy, qz, qw), valid)]."""
    major, minor = version
    size = (major == 4 and minor > 0) or major > 4
    empty = struct.pack("<i", 0) + (struct.pack("<i", 0) if size else b"")
    rb = b"".join(struct.pack("<i3f4ffh", i, *p, *q, 0.0, 1 if ok else 0) for i, p, q, ok in bodies)
    out = struct.pack("<i", frame) + empty + empty  # marker sets, legacy other markers
    out += struct.pack("<i", len(bodies)) + (struct.pack("<i", len(rb)) if size else b"") + rb
    out += empty  # skeletons
    if size:
        out += empty  # assets (4.1)
    out += empty + empty + empty  # labeled markers, force plates, devices
    out += struct.pack("<IId", 0, 0, timestamp_s) + struct.pack("<QQQ", *stamps)
    if major >= 4:
        out += struct.pack("<II", 0, 0)
    out += struct.pack("<h", 0)
    return _msg(NAT_FRAMEOFDATA, out)


def parse_frame(payload: bytes, version=(3, 1)) -> dict:
    """The rigid bodies and timestamps of a frame payload (NatNet 3.x / 4.x); ValueError if cut short."""
    major, minor = version
    size = (major == 4 and minor > 0) or major > 4
    o = 0

    def i32():
        nonlocal o
        (v,) = struct.unpack_from("<i", payload, o)
        o += 4
        return v

    try:
        frame = i32()
        n = i32()  # marker sets: name + markers
        if size:
            i32()
        for _ in range(n):
            o = payload.index(b"\0", o) + 1
            o += 12 * i32()
        n = i32()  # legacy other markers
        if size:
            i32()
        o += 12 * n
        n = i32()
        if size:
            i32()
        bodies = []
        for _ in range(n):
            rid, x, y, z, qx, qy, qz, qw, err, par = struct.unpack_from("<i3f4ffh", payload, o)
            o += 38
            bodies.append((rid, (x, y, z), (qx, qy, qz, qw), bool(par & 1)))
        stamps = None
        # the suffix sits at a fixed distance from the end of the payload
        tail = 8 + 8 + 24 + (8 if major >= 4 else 0) + 2
        tc, tcs, ts = struct.unpack_from("<IId", payload, len(payload) - tail)
        stamps = struct.unpack_from("<QQQ", payload, len(payload) - tail + 16)
    except (struct.error, ValueError) as e:
        raise ValueError(f"natnet: malformed frame ({e})") from None
    return {"frame": frame, "bodies": bodies, "timestamp_s": ts, "stamps": stamps}


class NatNetClient:
    """Streams one rigid body's pose; frames buffered with the server time and the arrival time."""

    def __init__(
        self,
        server: str = "127.0.0.1",
        command_port: int = 1510,
        data_port: int = 1511,
        rigid_body_id: int = 1,
        multicast: str = "",
        local_ip: str = "0.0.0.0",
        timeout_s: float = 2.0,
    ):
        self.server, self.command_port, self.rigid_body_id = server, int(command_port), int(rigid_body_id)
        self.cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.cmd.bind((local_ip, 0))
        self.cmd.settimeout(0.2)
        self.data = None
        if multicast:
            self.data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.data.bind(("", int(data_port)))
            mreq = socket.inet_aton(multicast) + socket.inet_aton(local_ip)
            self.data.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
            self.data.settimeout(0.2)
        self.version, self.app, self.clock_hz = None, "", 0
        t_end = time.monotonic() + timeout_s
        while self.version is None:
            if time.monotonic() > t_end:
                self.close()
                raise ConnectionError(f"natnet: no server info from {server}:{command_port} within {timeout_s} s")
            self.cmd.sendto(_msg(NAT_CONNECT, b"Ping\0" + bytes([4, 1, 0, 0])), (server, self.command_port))
            try:
                data, _ = self.cmd.recvfrom(65536)
            except TimeoutError:
                continue
            mid, n = struct.unpack_from("<HH", data)
            if mid == NAT_SERVERINFO:
                p = data[4 : 4 + n]
                self.app = p[:256].split(b"\0")[0].decode(errors="replace")
                self.version = tuple(p[260:264])
                if len(p) >= 272:
                    (self.clock_hz,) = struct.unpack_from("<Q", p, 264)
        self._lock = threading.Lock()
        self._rows: list = []
        self.frames = self.malformed = 0
        self.last_arrival_s = None
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._run, args=(s,), daemon=True, name="natnet")
            for s in (self.cmd, self.data)
            if s is not None
        ]
        for t in self._threads:
            t.start()
        self._keepalive = threading.Thread(target=self._keep, daemon=True, name="natnet-keepalive")
        self._keepalive.start()

    def _keep(self):
        while not self._stop.wait(1.0):
            try:
                self.cmd.sendto(_msg(NAT_KEEPALIVE, b""), (self.server, self.command_port))
            except OSError:
                pass

    def _run(self, sock):
        while not self._stop.is_set():
            try:
                data, _ = sock.recvfrom(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            now = time.monotonic()
            if len(data) < 4:
                self.malformed += 1
                continue
            mid, n = struct.unpack_from("<HH", data)
            if mid != NAT_FRAMEOFDATA:
                continue
            try:
                f = parse_frame(data[4 : 4 + n], self.version[:2])
            except ValueError:
                self.malformed += 1
                continue
            for rid, p, q, ok in f["bodies"]:
                if rid == self.rigid_body_id and ok:
                    with self._lock:
                        self._rows.append((f["timestamp_s"], now, *p, *q))
                        self.last_arrival_s = now
            self.frames += 1

    def take(self):
        """(server time s, arrival s, position (n, 3), quat xyzw (n, 4)) since the last call."""
        with self._lock:
            rows, self._rows = self._rows, []
        a = np.array(rows, float).reshape(-1, 9)
        return a[:, 0], a[:, 1], a[:, 2:5], a[:, 5:9]

    def close(self):
        if getattr(self, "_stop", None) is not None:
            self._stop.set()
        for s in (self.cmd, self.data):
            if s is not None:
                s.close()

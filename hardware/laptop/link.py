"""The laptop's client of the robot daemon: one ZeroMQ CURVE link to ``bcfrepl-robotd`` (:class:`RobotLink`).

It sends the link's messages (:mod:`hardware.robot.protocol`), receives the daemon's feedback stream and
maps its times onto the laptop's clock (:mod:`hardware.robot.clock`); the devices of
:mod:`hardware.laptop.backends` read and command the robot through it.
"""

from __future__ import annotations

import time

from bcfrepl.rig.devices import (
    DeviceFault,
)

from ..robot import protocol as P
from ..robot.clock import RoundTripAligner


class RobotLink:
    """The laptop's end of the link: a CURVE DEALER socket owned by its own I/O thread.

    After the session's ``hello`` and the 16 clock-alignment pings, one thread (:meth:`_io`) does
    every send and receive: it stamps each outgoing message with its sequence number, sends the
    **heartbeat** every ``heartbeat_period_s`` while a gait runs on the robot, and queues what
    arrives with its arrival time. The trial's loop (logging, sensors, analysis) only hands it
    messages and drains the queue, so a stall of that loop delays neither the heartbeat nor the
    timestamps of the feedback. The heartbeat stops when the loop has not drained the queue for
    ``main_liveness_s`` (a hung laptop program then lets the robot's watchdog stop the gait).
    """

    def __init__(
        self,
        endpoint: str,
        server_public: bytes,
        client_public: bytes,
        client_secret: bytes,
        timeout_s: float = 2.0,
        link_timeout_s: float = 0.3,
        heartbeat_period_s: float = 0.1,
        main_liveness_s: float = 2.0,
    ):
        import zmq

        self.zmq = zmq
        self.ctx = zmq.Context()
        s = self.ctx.socket(zmq.DEALER)
        s.curve_serverkey, s.curve_publickey, s.curve_secretkey = server_public, client_public, client_secret
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDTIMEO, 1000)  # no authenticated connection (refused key, daemon down): fail, not hang
        s.connect(endpoint)
        self.sock, self.endpoint = s, endpoint
        self.seq = int(time.time() * 1e6)  # see hardware.robot.protocol: strictly increasing across restarts
        self.link_timeout_s = float(link_timeout_s)
        self.heartbeat_period_s, self.main_liveness_s = float(heartbeat_period_s), float(main_liveness_s)
        self.queues: dict = {}  # fb entry -> [(value, arrival)] for each consumer registered
        self.events: list = []
        self.errors: list = []
        self.last = None  # the newest fb
        self.last_fb_arrival = None
        self.replies: dict = {}
        self.align = RoundTripAligner("robot")
        self._io_thread = None
        self.io_errors: list = []  #: what went wrong inside the I/O thread (it carries on)
        self._heartbeat = False
        self.heartbeats_sent = 0
        self.hello = self.request("hello", timeout_s=timeout_s)
        if not self.hello.get("ok"):
            raise DeviceFault(f"robot refused the session: {self.hello.get('error')}")
        self.config = self.hello["config"]
        for _ in range(16):
            t0 = time.monotonic()
            r = self.request("ping", timeout_s=timeout_s)
            self.align.add(t0, r["t_robot_s"], r["_arrival_s"])
        self._start_io()

    # --- the I/O thread ---------------------------------------------------------------
    def _start_io(self) -> None:
        import collections
        import itertools
        import threading

        zmq = self.zmq
        addr = f"inproc://robotlink-{id(self)}"
        self._pull = self.ctx.socket(zmq.PULL)
        self._pull.bind(addr)
        self._push = self.ctx.socket(zmq.PUSH)
        self._push.setsockopt(zmq.LINGER, 0)
        self._push.connect(addr)
        self.sock.setsockopt(zmq.SNDTIMEO, 0)
        self._tokens = itertools.count(1)
        self._seq_of: dict = {}  # token -> seq (set by the I/O thread when it sent the message)
        self._inbound: collections.deque = collections.deque()
        self._arrived = threading.Event()
        self._send_errors: list = []
        self._main_seen = time.monotonic()
        self._io_stop = False
        self._io_thread = threading.Thread(target=self._io, daemon=True, name="robot-link-io")
        self._io_thread.start()

    def _emit(self, kind: str, fields: dict) -> int | None:
        try:
            data = P.encode({"v": P.VERSION, "type": kind, "seq": self.seq + 1, "t_s": time.monotonic(), **fields})
        except P.ProtocolError as e:  # checked in send() already: never reached by the caller's messages
            self.io_errors.append(f"{kind}: {e}")
            return None
        self.seq += 1
        try:
            self.sock.send(data, flags=self.zmq.NOBLOCK)
        except self.zmq.Again:
            self._send_errors.append(kind)
            return None
        return self.seq

    def _io(self) -> None:
        """The I/O thread: :meth:`_io_once` until :meth:`close`; no error ends it but the context's end."""
        zmq = self.zmq
        poller = zmq.Poller()
        poller.register(self.sock, zmq.POLLIN)
        poller.register(self._pull, zmq.POLLIN)
        t_hb = [time.monotonic()]
        while not self._io_stop:
            try:
                if not self._io_once(poller, t_hb):
                    return
            except zmq.ZMQError as e:
                if e.errno == zmq.ETERM:
                    return
                self.io_errors.append(f"{type(e).__name__}: {e}")
            except Exception as e:  # a bug must not silence the heartbeat for the rest of the session
                self.io_errors.append(f"{type(e).__name__}: {e}")
                time.sleep(0.001)

    def _io_once(self, poller, t_hb: list) -> bool:
        """One pass of the I/O thread (False: the thread is asked to end)."""
        zmq = self.zmq
        now = time.monotonic()
        wait_ms = max(0.0, (t_hb[0] - now) * 1000) if self._heartbeat else 100.0
        try:
            ready = dict(poller.poll(timeout=wait_ms))
        except zmq.ZMQError:
            return False
        if self._pull in ready:
            while True:
                try:
                    token, kind, fields = self._pull.recv_pyobj(flags=zmq.NOBLOCK)
                except zmq.Again:
                    break
                if kind is None:
                    return False
                self._seq_of[token] = self._emit(kind, fields)
        if self.sock in ready:
            while True:
                try:
                    data = self.sock.recv(flags=zmq.NOBLOCK)
                except zmq.Again:
                    break
                self._inbound.append((data, time.monotonic()))
            self._arrived.set()
        now = time.monotonic()
        if self._heartbeat and now >= t_hb[0]:
            if now - self._main_seen < self.main_liveness_s:
                if self._emit("hb", {}) is not None:
                    self.heartbeats_sent += 1
            t_hb[0] = max(t_hb[0] + self.heartbeat_period_s, now)
        return True

    def start_heartbeat(self) -> None:
        """Heartbeats from now on, every ``heartbeat_period_s`` (the robot's gait watchdog watches them)."""
        self._heartbeat = True

    def stop_heartbeat(self) -> None:
        self._heartbeat = False

    # --- the caller's side ------------------------------------------------------------
    def send(self, kind: str, **fields) -> int:
        """Queue one message; before the I/O thread runs, send it now. Returns its seq (or a token).
        A message JSON cannot hold (NaN, inf, an object) is refused here: ProtocolError (a ValueError)."""
        P.encode({"v": P.VERSION, "type": kind, "seq": 0, "t_s": 0.0, **fields})
        if self._io_thread is None:
            self.seq += 1
            try:
                self.sock.send(
                    P.encode({"v": P.VERSION, "type": kind, "seq": self.seq, "t_s": time.monotonic(), **fields})
                )
            except self.zmq.Again:
                raise DeviceFault(
                    f"link: cannot send to the robot at {self.endpoint} (not connected: daemon down, "
                    f"or this laptop's key is not on its allowlist)"
                ) from None
            return self.seq
        if self._send_errors:
            raise DeviceFault(f"link: cannot send {self._send_errors[0]!r} to the robot at {self.endpoint}")
        token = -next(self._tokens)
        self._push.send_pyobj((token, kind, fields))
        return token

    def _process(self, data: bytes, now: float) -> None:
        try:
            m = P.decode(data, P.ROBOT_TYPES, max_bytes=1 << 20)
        except P.ProtocolError:
            return
        m["_arrival_s"] = now
        if m["type"] == "fb":
            self.last, self.last_fb_arrival = m, now
            for key, q in self.queues.items():  # fan out to the consumers (power, load cell, the log)
                if key == "*":
                    q.append((m, now))
                elif m.get(key):
                    q.append((m[key], now))
        elif m["type"] == "event":
            self.events.append(m)
        else:
            if m.get("ref") is not None:
                self.replies[m["ref"]] = m
            if not m.get("ok"):
                self.errors.append(m)

    def drain(self, timeout_ms: int = 0) -> None:
        zmq = self.zmq
        if self._io_thread is None:
            while self.sock.poll(timeout_ms, zmq.POLLIN):
                timeout_ms = 0
                data = self.sock.recv()
                self._process(data, time.monotonic())
            return
        self._main_seen = time.monotonic()
        if timeout_ms > 0 and not self._inbound:
            self._arrived.wait(timeout_ms / 1000)
        self._arrived.clear()
        while self._inbound:
            self._process(*self._inbound.popleft())

    def request(self, kind: str, timeout_s: float = 2.0, **fields) -> dict:
        token = self.send(kind, **fields)
        t_end = time.monotonic() + timeout_s
        while True:
            seq = token if self._io_thread is None else self._seq_of.get(token)
            if seq is not None and seq in self.replies:
                self._seq_of.pop(token, None) if self._io_thread is not None else None
                return self.replies.pop(seq)
            left = t_end - time.monotonic()
            if left <= 0:
                raise DeviceFault(
                    f"robot at {self.endpoint}: no reply to {kind!r} within {timeout_s} s "
                    f"(daemon down, wrong keys, or not on the allowlist)"
                )
            self.drain(min(int(left * 1000) + 1, 20))

    def check(self) -> None:
        """DeviceFault for a lost link, a refused command, or a robot-side fault or watchdog."""
        self.drain()
        now = time.monotonic()
        if self.errors:
            e = self.errors.pop(0)
            raise DeviceFault(f"robot refused a message: {e.get('error')}")
        if self._io_thread is not None and self._send_errors:
            raise DeviceFault(f"link: cannot send {self._send_errors[0]!r} to the robot at {self.endpoint}")
        for ev in self.events:
            what = ev.get("what")
            if what in ("watchdog", "heartbeat"):
                kind = "watchdog" if what == "watchdog" else "heartbeat watchdog"
                raise DeviceFault(f"robot: {kind} after {ev.get('silence_s', 0) * 1000:.0f} ms of silence")
            if what in ("fault", "estop"):
                raise DeviceFault(f"robot: {what}" + (f": {ev.get('error')}" if ev.get("error") else ""))
        if self.last_fb_arrival is not None and now - self.last_fb_arrival > self.link_timeout_s:
            raise DeviceFault(f"link lost: no feedback from the robot for {now - self.last_fb_arrival:.2f} s")
        if self.last is not None and self.last.get("state") in ("fault", "estop"):
            raise DeviceFault(f"robot in {self.last['state']}: {self.last.get('fault') or ''}".rstrip(": "))

    def subscribe(self, key: str) -> None:
        self.queues.setdefault(key, [])

    def take(self, key: str) -> list:
        self.drain()
        out, self.queues[key] = self.queues[key], []
        return out

    def close(self) -> None:
        self._heartbeat = False
        try:
            self.send("bye")
            self.drain(50)
        except Exception:
            pass
        if self._io_thread is not None:
            try:
                self._push.send_pyobj((0, None, None))
            except Exception:
                pass
            self._io_stop = True
            self._io_thread.join(timeout=2)
            self._push.close(0)
            self._pull.close(0)
        self.sock.close(0)
        self.ctx.destroy(linger=0)

"""The robot daemon's explicit state and its message handlers: the lifecycle table and one method per message.

:class:`Phase` (named states, rclpy lifecycle-style) and :data:`TRANSITIONS` (the allowed moves) are the
state machine; :class:`MessageHandlers` holds :meth:`~MessageHandlers.handle` (framing, schema, sequence,
then the message's handler from the daemon's dispatch table ``handlers``) and one ``_on_<type>`` method per
message kind of :mod:`hardware.robot.protocol`. It is a base of :class:`hardware.robot.robotd.Daemon`,
which owns the socket, the servos, the CPG and the servo loop these methods act on.
"""

from __future__ import annotations

import json
import time
from enum import Enum
from pathlib import Path

import numpy as np

from . import protocol as P


class Phase(Enum):
    """The daemon's explicit state (rclpy lifecycle-style: named states and :data:`TRANSITIONS`).

    Each value: (its name on the wire, what drives the joints, why a gait ramps out)."""

    IDLE = ("idle", None, None)  #: joints straight, nothing commanded
    STREAMING = ("running", "stream", None)  #: ``cmd`` targets drive the joints (200 ms watchdog)
    STREAM_SAFE = ("watchdog", "stream", None)  #: the stream went silent: safe pose until a new command
    GAIT = ("gait", "cpg", None)  #: the robot's CPG drives the joints (heartbeat watchdog)
    GAIT_STOPPING = ("gait", "cpg", "stop")  #: a ``stop`` / ``bye`` / SIGTERM: the gait ramps out
    GAIT_LOST = ("watchdog", "cpg", "heartbeat")  #: the heartbeat was lost: the gait ramps out
    HELD = ("watchdog", None, None)  #: ramped out after a lost heartbeat: straight until a new command
    ESTOP = ("estop", None, None)  #: latched until ``release``
    FAULT = ("fault", None, None)  #: a servo or sensor fault, latched until ``release``

    @property
    def wire(self) -> str:
        return self.value[0]

    @property
    def mode(self) -> str | None:
        return self.value[1]

    @property
    def ramping(self) -> str | None:
        return self.value[2]


_MOVE = {Phase.STREAMING, Phase.GAIT}  #: a valid ``cmd`` or ``gait`` starts these from any unlatched state
_SAFE = {Phase.ESTOP, Phase.FAULT}  #: an e-stop or a fault: from every state
#: the allowed transitions (any other is a bug: :meth:`Daemon._go` raises)
TRANSITIONS: dict = {
    Phase.IDLE: _MOVE | _SAFE,
    Phase.STREAMING: _MOVE | _SAFE | {Phase.STREAM_SAFE, Phase.IDLE},
    Phase.STREAM_SAFE: _MOVE | _SAFE | {Phase.IDLE},
    Phase.GAIT: _MOVE | _SAFE | {Phase.GAIT_STOPPING, Phase.GAIT_LOST},
    Phase.GAIT_STOPPING: _MOVE | _SAFE | {Phase.IDLE},
    Phase.GAIT_LOST: _MOVE | _SAFE | {Phase.HELD, Phase.IDLE},
    Phase.HELD: _MOVE | _SAFE | {Phase.IDLE},
    Phase.ESTOP: _SAFE | {Phase.IDLE},
    Phase.FAULT: _SAFE | {Phase.IDLE},
}


class MessageHandlers:
    """The daemon's moves between states and its message handlers (a base of ``robotd.Daemon``, whose
    ``__init__`` sets what they use: ``phase``, ``cfg``, ``cpg``, ``counters``, ``last_seq``, ``handlers``)."""

    def _go(self, new: Phase) -> None:
        """Move to ``new``; a move the table :data:`TRANSITIONS` does not allow is a bug (RuntimeError)."""
        if new is not self.phase and new not in TRANSITIONS[self.phase]:
            raise RuntimeError(f"robotd: transition {self.phase.name} -> {new.name} is not allowed")
        self.phase = new

    # --- messages -------------------------------------------------------------------
    def handle(self, frames, now: float) -> None:
        """One message: framing, schema, sequence, then its handler in :attr:`handlers`."""
        self.counters["received"] += 1
        ident = frames[0].bytes if len(frames) else b""
        if len(frames) != 2:
            self.counters["malformed"] += 1
            if ident:
                self._reply(ident, None, False, f"malformed: {len(frames) - 1} frames, expected 1")
            return
        user = frames[1].get("User-Id") or "?"
        try:
            msg = P.decode(frames[1].bytes)
        except P.ProtocolError as e:
            self.counters["oversized" if str(e).startswith("oversized") else "malformed"] += 1
            self._reply(ident, None, False, f"malformed: {e}")
            return
        kind, seq = msg["type"], msg["seq"]
        if kind == "estop":  # always obeyed (an authenticated peer; a replay only makes things safer)
            self.last_seq[user] = max(seq, self.last_seq.get(user, -1))
            self._on_estop(ident, seq, msg, now, user)
            return
        last = self.last_seq.get(user)
        if last is not None and seq <= last:
            self.counters["replayed"] += 1  # replayed or out of order: dropped without effect
            return
        self.last_seq[user] = seq
        self.handlers[kind](ident, seq, msg, now)

    def _rejected(self, ident, seq, text: str) -> None:
        self.counters["rejected"] += 1
        self._reply(ident, seq, False, f"rejected: {text}")

    def _latched(self) -> str | None:
        """Why no motion command is obeyed now (an e-stop or a fault), else None."""
        if self.phase in (Phase.ESTOP, Phase.FAULT):
            return f"{self.state} latched ({self.fault or 'send release'})"
        return None

    def _on_estop(self, ident, seq, msg, now, user="?") -> None:
        self.counters["estops"] += 1
        self._go(Phase.ESTOP)
        self.target = np.zeros(self.n)
        self._event("estop", by=user[:8])
        self._reply(ident, seq, True)

    def _on_hello(self, ident, seq, msg, now) -> None:
        self.client = ident
        cfg = self.cfg
        config = {
            "n_joints": self.n,
            "loop_hz": cfg.loop_hz,
            "watchdog_s": cfg.watchdog_s,
            "heartbeat_s": cfg.heartbeat_s,
            "gait_ramp_s": cfg.gait_ramp_s,
            "cpg": {
                "c1_per_s": cfg.cpg_c1_per_s,
                "coupling_per_s": cfg.cpg_coupling_per_s,
                "step_s": self.rcpg.dt_s,
                "kernel": self.rcpg.kernel,
                "gaits": sorted(q.stem for q in Path(cfg.gaits_dir).glob("*.json")),
                "min_freq_hz": P.MIN_FREQ_HZ,
                "max_freq_hz": P.MAX_FREQ_HZ,
            },
            "max_slew_rad_s": cfg.max_slew_rad_s,
            "min_rad": self.lo.tolist(),
            "max_rad": self.hi.tolist(),
            "reject_margin_rad": cfg.reject_margin_rad,
            "feedback": self.driver.feedback,
            "servo_kind": self.driver.cal.kind,
            "power": type(self.power).__name__ if self.power else None,
            "load_cell": "hx711" if self.hx else None,
            "state": self.state,
            "version": P.VERSION,
        }
        self._reply(ident, seq, True, config=config, t_robot_s=now)

    def _on_ping(self, ident, seq, msg, now) -> None:
        self._reply(ident, seq, True, t_robot_s=time.monotonic())

    def _on_status(self, ident, seq, msg, now) -> None:
        self._reply(
            ident,
            seq,
            True,
            counters=dict(self.counters),
            state=self.state,
            fault=self.fault,
            watchdog_latency_s=self.watchdog_latency_s[-20:],
            heartbeat_latency_s=self.heartbeat_latency_s[-20:],
            mode=self.mode,
            endpoint=self.endpoint,
        )

    def _on_release(self, ident, seq, msg, now) -> None:
        if self.phase in (Phase.ESTOP, Phase.FAULT):
            self._event("release", previous=self.state)
            self._go(Phase.IDLE)
            self.fault = None
        self._reply(ident, seq, True)

    def _ramp_out(self) -> None:
        """A running gait ramps out (a lost heartbeat's ramp keeps its reason); a stream stops."""
        if self.phase is Phase.GAIT:
            self._go(Phase.GAIT_STOPPING)
        elif self.phase in (Phase.STREAMING, Phase.STREAM_SAFE, Phase.HELD):
            self._go(Phase.IDLE)
            self.target = np.zeros(self.n)

    def _on_bye(self, ident, seq, msg, now) -> None:
        self._ramp_out()
        if self.mode != "cpg":
            self.target = np.zeros(self.n)
        self.client = None if self.client == ident else self.client
        self.last_cmd_s = None
        self._reply(ident, seq, True)

    def _on_hb(self, ident, seq, msg, now) -> None:
        self.last_hb_s = now

    def _on_stop(self, ident, seq, msg, now) -> None:
        self._ramp_out()
        self._reply(ident, seq, True)

    def _on_cmd(self, ident, seq, msg, now) -> None:
        try:
            x = np.array(P.check_targets(msg, self.n))
        except P.ProtocolError as e:
            return self._rejected(ident, seq, str(e))
        m = self.cfg.reject_margin_rad
        bad = np.nonzero((x < self.lo - m) | (x > self.hi + m))[0]
        if len(bad):
            i = int(bad[0])
            return self._rejected(
                ident,
                seq,
                f"joint {i + 1} target {x[i]:+.3f} rad is outside [{self.lo[i] - m:+.3f}, {self.hi[i] + m:+.3f}]",
            )
        if why := self._latched():
            return self._rejected(ident, seq, why)
        self.counters["accepted"] += 1
        self.client = ident
        if self.state == "watchdog":
            self._event("resume")
        self._go(Phase.STREAMING)
        self.envelope = 1.0
        self.target, self.last_cmd_s, self.cmd_seq = x, now, seq

    def _on_gait(self, ident, seq, msg, now) -> None:
        """New set points for the robot's CPG (started from rest if it was not running)."""
        try:
            sp = self.rcpg.setpoints(P.check_setpoints(msg, self.n))
        except P.ProtocolError as e:
            return self._rejected(ident, seq, str(e))
        reach_hi = np.asarray(sp["offset_rad"]) + np.asarray(sp["amp_rad"])
        reach_lo = np.asarray(sp["offset_rad"]) - np.asarray(sp["amp_rad"])
        m = self.cfg.reject_margin_rad
        bad = np.nonzero((reach_lo < self.lo - m) | (reach_hi > self.hi + m))[0]
        if len(bad):
            i = int(bad[0])
            return self._rejected(
                ident,
                seq,
                f"joint {i + 1} swings over [{reach_lo[i]:+.3f}, {reach_hi[i]:+.3f}] rad, "
                f"outside [{self.lo[i] - m:+.3f}, {self.hi[i] + m:+.3f}]",
            )
        if why := self._latched():
            return self._rejected(ident, seq, why)
        start = self.mode != "cpg"
        if start:
            self.envelope = 1.0
        if self.state == "watchdog":
            self._event("resume")
        self.rcpg.apply(sp, msg.get("name") or ("custom" if start else self.rcpg.name), start)
        if start:
            self.log(
                f"robotd: gait started {json.dumps({'name': self.rcpg.name, 'freq_hz': sp['freq_hz'], 't_s': now})}"
            )
        self.counters["accepted"] += 1
        self.counters["gaits"] += 1
        self.client = ident
        self._go(Phase.GAIT)
        self.last_hb_s, self.cmd_seq = now, seq
        self.setpoints = sp
        self._reply(ident, seq, True, setpoints=sp, started=start, t_robot_s=now)

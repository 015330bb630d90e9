"""The laptop <-> robot link's message schema, version 1 (paper Sec. 4.1: a laptop drives the Pi).

Every message is one ZeroMQ frame holding one UTF-8 JSON object of at most
:data:`MAX_MESSAGE_BYTES` bytes with these fields:

========  =====================================================================
``v``     schema version, :data:`VERSION` (a message of another version is refused)
``type``  one of :data:`CLIENT_TYPES` (laptop -> robot) or :data:`ROBOT_TYPES`
``seq``   sequence number: an integer, strictly increasing per client key. A client
          starts at its wall-clock time in microseconds, so a restarted client keeps
          increasing; the daemon drops any message whose ``seq`` is not larger than
          the last one it accepted from that key (replay or out of order)
``t_s``   the sender's monotonic clock (s) when it sent the message
========  =====================================================================

Client messages: ``hello`` (start of a session: the daemon replies with its
configuration), ``gait`` (set points of the robot's CPG, :func:`check_setpoints`: any of
``name`` (a named gait of the daemon's gait directory), ``freq_hz``, ``psi_rad`` (N - 1
neighbour lags), ``amp_rad`` and ``offset_rad`` (N each); the CPG's own dynamics carry a
change over, eq. 9), ``hb`` (the heartbeat that keeps a gait running), ``stop`` (the gait's
amplitude ramps to zero, then the joints hold straight), ``cmd`` (the low-level mode:
``targets_rad``, one finite number per joint, head to tail),
``ping`` (clock alignment: the reply carries the daemon's clock), ``status`` (counters), ``estop`` (always
obeyed, even out of sequence: joints to the safe pose, latched), ``release`` (clears
the e-stop), ``bye``. Robot messages: ``reply`` (``ref`` = the seq answered, ``ok``,
``error``), ``fb`` (feedback at the servo-loop rate) and ``event``.

Every number is checked by :func:`finite_number`: finite, and an integer of any size beyond a
float's range is refused by name, never overflowed; each set point within its declared range
(:func:`check_setpoints`). The laptop checks the same before it sends
(:meth:`hardware.backends.RemoteServoBus.check_gait`), and the daemon answers any message it
refuses, malformed headers included, with an error reply naming the field.
"""

from __future__ import annotations

import json
import math

VERSION = 1
MAX_MESSAGE_BYTES = 2048  #: larger messages are dropped and counted
CLIENT_TYPES = ("hello", "gait", "hb", "stop", "cmd", "ping", "status", "estop", "release", "bye")
ROBOT_TYPES = ("reply", "fb", "event")


class ProtocolError(ValueError):
    """A message that does not follow the schema (the text says what is wrong, in one line)."""


def encode(msg: dict) -> bytes:
    """One message as bytes (compact JSON); ProtocolError for NaN/inf (not valid JSON) or a value
    JSON cannot hold."""
    try:
        data = json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()
    except (TypeError, ValueError) as e:
        raise ProtocolError(f"cannot encode the message: {e}") from None
    if len(data) > MAX_MESSAGE_BYTES * 16:
        raise ProtocolError(f"message of {len(data)} bytes is too large")
    return data


def _reject_constant(name: str):
    raise ProtocolError(f"non-finite number {name} in message")


def decode(data: bytes, allowed_types=CLIENT_TYPES, max_bytes: int = MAX_MESSAGE_BYTES) -> dict:
    """Parse and check one message; raises :class:`ProtocolError` naming what is wrong."""
    if len(data) > max_bytes:
        raise ProtocolError(f"oversized message ({len(data)} > {max_bytes} bytes)")
    try:
        msg = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except ProtocolError:
        raise
    except (UnicodeDecodeError, ValueError, RecursionError) as e:  # ValueError: JSON, or an int of > 4300 digits
        raise ProtocolError(f"not UTF-8 JSON ({type(e).__name__})") from None
    if not isinstance(msg, dict):
        raise ProtocolError("not a JSON object")
    if msg.get("v") != VERSION or isinstance(msg.get("v"), bool):
        raise ProtocolError(f"schema version {msg.get('v')!r} is not {VERSION}")
    if msg.get("type") not in allowed_types:
        raise ProtocolError(f"unknown message type {str(msg.get('type'))[:32]!r}")
    seq = msg.get("seq")
    if not isinstance(seq, int) or isinstance(seq, bool) or not (0 <= seq < 2**63):
        raise ProtocolError("seq must be an integer in [0, 2^63)")
    finite_number(msg.get("t_s"), "t_s")
    return msg


MAX_FREQ_HZ = 5.0  #: the servos follow no faster tail beat (the trials refuse more too)
#: no slower tail beat either: a 20 s cycle is far below any gait of the paper, and a frequency
#: near zero freezes the CPG into a static bend (its phase no longer moves)
MIN_FREQ_HZ = 0.05
MAX_AMP_RAD = math.pi / 2  #: no joint swings more than this either side (each servo's own limits are tighter)
MAX_OFFSET_RAD = math.pi / 2  #: nor bends further from straight on average


def finite_number(v, field: str) -> float:
    """``v`` as a float when it is a finite JSON number (an int of any size included: one beyond
    a float's range is refused, not overflowed); else ProtocolError naming ``field``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"{field} is non-numeric (a {type(v).__name__}): a finite number is expected")
    try:
        x = float(v)
    except OverflowError:
        raise ProtocolError(f"{field} is out of range (an integer of {len(str(abs(v)))} digits)") from None
    if not math.isfinite(x):
        raise ProtocolError(f"{field} is non-finite ({x!r})")
    return x


def check_targets(msg: dict, n_joints: int) -> list[float]:
    """The ``targets_rad`` of a ``cmd``: exactly ``n_joints`` finite numbers, else ProtocolError."""
    x = msg.get("targets_rad")
    if not isinstance(x, list) or len(x) != n_joints:
        raise ProtocolError(f"targets_rad must be a list of {n_joints} numbers")
    return [finite_number(v, f"targets_rad[{i}]") for i, v in enumerate(x)]


def _numbers(msg: dict, key: str, n: int, lo: float, hi: float, lo_open: bool = False) -> list[float] | None:
    """``msg[key]``: None, or one number (every joint or lag) or a list of ``n``, each finite and
    in [lo, hi] ((lo, hi] with ``lo_open``); else ProtocolError naming the field and element."""
    x = msg.get(key)
    if x is None:
        return None
    if not isinstance(x, list):
        x = [x] * n  # one number for every joint (or lag); a non-number is refused below
    if len(x) != n:
        raise ProtocolError(f"{key} must be a number or a list of {n} numbers")
    out = []
    for i, v in enumerate(x):
        name = f"{key}[{i}]" if n > 1 else key
        f = finite_number(v, name)
        if f > hi or f < lo or (lo_open and f == lo):
            raise ProtocolError(f"{name} = {f:.6g} is outside {'(' if lo_open else '['}{lo:.6g}, {hi:.6g}]")
        out.append(f)
    return out


def check_setpoints(msg: dict, n_joints: int) -> dict:
    """The set points of a ``gait`` message, checked: {name, freq_hz, psi_rad, amp_rad, offset_rad},
    each None when absent (the daemon keeps its value, or takes the named gait's). Declared
    ranges: ``freq_hz`` in [:data:`MIN_FREQ_HZ`, :data:`MAX_FREQ_HZ`], each lag ``psi_rad`` in
    (-pi, pi], ``amp_rad`` in [0, :data:`MAX_AMP_RAD`], ``offset_rad`` within
    +-:data:`MAX_OFFSET_RAD` (the daemon then checks every joint's swing against its limits)."""
    name = msg.get("name")
    if name is not None and (
        not isinstance(name, str)
        or not name.replace("-", "").replace("_", "").isalnum()
        or not name.isascii()
        or len(name) > 64
    ):
        raise ProtocolError("name must be a gait name (letters, digits, - and _)")
    f = msg.get("freq_hz")
    if isinstance(f, list):
        raise ProtocolError("freq_hz must be a number, got a list")
    return {
        "name": name,
        "freq_hz": None if f is None else _numbers(msg, "freq_hz", 1, MIN_FREQ_HZ, MAX_FREQ_HZ)[0],
        "psi_rad": _numbers(msg, "psi_rad", n_joints - 1, -math.pi, math.pi, lo_open=True),
        "amp_rad": _numbers(msg, "amp_rad", n_joints, 0.0, MAX_AMP_RAD),
        "offset_rad": _numbers(msg, "offset_rad", n_joints, -MAX_OFFSET_RAD, MAX_OFFSET_RAD),
    }

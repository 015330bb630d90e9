"""MCAP trial logs: a crash-safe writer and readers giving numpy arrays / pandas frames.

Every trial of the rig (paper Sec. 4-6: thrust on the mount, free swimming, turning,
backward), simulated or physical, writes one MCAP file with the topics of
:mod:`bcfrepl.logs.schemas` (JSON messages, JSON schemas) and a metadata record
``trial`` (rig configuration, calibrations, gait, frequency, commit, parameters).

Crash safety. MCAP's own chunked writer keeps the open chunk (1 MiB by default, i.e. tens
of seconds of a trial) in memory, and its seeking reader needs the footer: a trial killed
mid-way (SIGKILL, power cut) leaves a file from which that pair recovers *nothing*
(measured in tests/test_logs_crash.py). :class:`TrialWriter` therefore

- closes a chunk when it is ``max_chunk_age_s`` old (default 0.25 s, wall clock) or
  ``chunk_size_bytes`` big, whichever comes first, then flushes and ``fsync``s, so at
  most the last ~0.25 s (plus what the OS had not yet written at a power cut) is lost;
- writes the ``trial`` metadata record first, so it survives too;

and :func:`read_log` reads records in file order with MCAP's streaming reader, keeping
every complete record before a truncation (``TrialLog.complete`` says whether the
footer was there). The files stay standard MCAP (zstd-compressed chunks, with chunk and
message indexes and a summary when finished): the plain ``mcap`` reader and Foxglove open
them without this module.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsageError
from . import schemas as S


class LogError(UsageError):
    """A log file that cannot be read as a trial log (names the file or topic)."""


def _stamp(ns: int) -> dict:
    if ns < 0:
        raise ValueError(f"timestamps must be >= 0, got {ns} ns")
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def stamp_ns(ts: dict) -> int:
    return int(ts["sec"]) * 1_000_000_000 + int(ts["nsec"])


class TrialWriter:
    """Write one trial log. Times are seconds on the trial clock (t = 0 at the start);
    ``epoch_s`` (default: wall clock now) is added to form the MCAP times, and recorded.

    ``write(topic, msg, stamp_s, log_time_s=None)``: ``msg`` without ``timestamp`` (it is
    filled from ``stamp_s``, the measurement time); ``log_time_s`` is the arrival time
    (default: the measurement time). Topics must be in :data:`schemas.TOPICS`.
    """

    def __init__(
        self,
        path,
        metadata: dict | None = None,
        *,
        epoch_s: float | None = None,
        chunk_size_bytes: int = 64 * 1024,
        max_chunk_age_s: float = 0.25,
        compression: str = "zstd",
        fsync: bool = True,
        validate: bool = False,
    ):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        # integer nanoseconds: a float epoch of ~1.7e9 s would blur sub-microsecond times
        self.epoch_ns = int(round((time.time() if epoch_s is None else float(epoch_s)) * 1e6)) * 1000
        self.max_chunk_age_s = float(max_chunk_age_s)
        self.fsync = fsync
        self.validate = validate
        self._f = open(self.path, "wb")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._w = Writer(self._f, chunk_size=chunk_size_bytes, compression=comp)
        # mcap's Writer closes chunks only by size; we also close them by age (private API,
        # pinned by the lock; tests/test_logs_crash.py fails if it goes away).
        self._finalize = self._w._Writer__finalize_chunk
        self._w.start(profile="", library="bcfrepl.logs")
        self._channels: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self.counts: dict[str, int] = {}
        self._closed = False
        md = dict(metadata or {})
        md.setdefault("epoch_ns", self.epoch_ns)
        self.add_metadata("trial", md)

    # --- writing ------------------------------------------------------------------
    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            if topic not in S.TOPICS:
                raise ValueError(f"unknown topic {topic!r}; known: {', '.join(S.TOPICS)}")
            schema = S.TOPICS[topic]
            sid = self._w.register_schema(schema["title"], S.SCHEMA_ENCODING, S.schema_bytes(schema))
            cid = self._w.register_channel(topic, S.ENCODING, sid)
            self._channels[topic] = cid
        return cid

    def write(self, topic: str, msg: dict, stamp_s: float, log_time_s: float | None = None) -> None:
        cid = self._channel(topic)
        body = {"timestamp": _stamp(self.epoch_ns + int(round(stamp_s * 1e9))), **msg}
        if self.validate:
            err = S.check(body, S.TOPICS[topic])
            if err:
                raise ValueError(f"topic {topic}: {err}")
        lt = self.epoch_ns + int(round((stamp_s if log_time_s is None else log_time_s) * 1e9))
        n = self.counts.get(topic, 0)
        self._w.add_message(
            cid, log_time=lt, publish_time=lt, sequence=n, data=json.dumps(body, separators=(",", ":")).encode()
        )
        self.counts[topic] = n + 1
        if time.monotonic() - self._last_flush >= self.max_chunk_age_s:
            self.flush()

    def log(self, level: str, message: str, stamp_s: float, name: str = "bcfrepl.rig") -> None:
        """An event on ``/events`` (foxglove.Log): level DEBUG | INFO | WARNING | ERROR | FATAL."""
        self.write(
            "/events", {"level": S.LOG_LEVELS[level], "message": message, "name": name, "file": "", "line": 0}, stamp_s
        )

    def add_metadata(self, name: str, data: dict) -> None:
        """A metadata record; values are JSON-encoded (MCAP metadata maps strings to strings)."""
        self._w.add_metadata(name, {str(k): json.dumps(v, default=_jsonable) for k, v in data.items()})
        self.flush()

    def flush(self) -> None:
        """Close the open chunk and push everything to the disk."""
        self._finalize()
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the indexes and summary and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._w.finish()
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


# --- reading ----------------------------------------------------------------------
@dataclass
class Topic:
    name: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    schema: dict | None
    log_time_ns: list = field(default_factory=list)
    data: list = field(default_factory=list)  #: raw message bytes

    def problem(self) -> str | None:
        """Why this topic cannot be decoded by the trial-log readers, or None."""
        if self.message_encoding != S.ENCODING:
            return f"message encoding {self.message_encoding!r} (expected 'json')"
        if self.schema_name not in S.BY_NAME:
            return f"unknown schema {self.schema_name!r} (known: {', '.join(S.BY_NAME)})"
        return None


@dataclass
class TrialLog:
    """Everything recovered from one MCAP file; see :func:`read_log`."""

    path: Path
    topics: dict  #: topic name -> Topic
    metadata: dict  #: record name -> {key: decoded JSON value}
    complete: bool  #: the footer was read (the writer finished)
    truncation: str | None  #: what stopped the reading early, if anything
    size_bytes: int

    @property
    def epoch_ns(self) -> int:
        """MCAP time of the trial's t = 0 (from the metadata; else the first message)."""
        ep = self.metadata.get("trial", {}).get("epoch_ns")
        if isinstance(ep, int):
            return ep
        firsts = [t.log_time_ns[0] for t in self.topics.values() if t.log_time_ns]
        return min(firsts) if firsts else 0

    def count(self, topic: str) -> int:
        return len(self.topics[topic].data) if topic in self.topics else 0

    def messages(self, topic: str) -> list[dict]:
        """Decoded messages of ``topic``, each checked against its schema."""
        if topic not in self.topics:
            raise LogError(f"{self.path.name}: no topic {topic!r} (has: {', '.join(self.topics) or 'none'})")
        t = self.topics[topic]
        why = t.problem()
        if why:
            raise LogError(f"{self.path.name}: topic {topic!r}: {why}")
        schema = S.BY_NAME[t.schema_name]
        out = []
        for i, raw in enumerate(t.data):
            try:
                msg = json.loads(raw)
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                raise LogError(f"{self.path.name}: topic {topic!r}: message {i} is not valid JSON ({e.msg})") from None
            err = S.check(msg, schema)
            if err:
                raise LogError(
                    f"{self.path.name}: topic {topic!r}: message {i} does not match {t.schema_name}: {err}"
                ) from None
            out.append(msg)
        return out

    def arrays(self, topic: str) -> dict[str, np.ndarray]:
        """Columns of ``topic``: ``time_s`` (measurement, trial clock), ``log_time_s`` (arrival),
        and every field flattened with dots (``force_N.x``); numeric lists become (n, k) arrays."""
        msgs = self.messages(topic)
        ep = self.epoch_ns
        cols: dict[str, list] = {
            "time_s": [(stamp_ns(m["timestamp"]) - ep) * 1e-9 for m in msgs],
            "log_time_s": [(x - ep) * 1e-9 for x in self.topics[topic].log_time_ns],
        }
        for m in msgs:
            for k, v in _flatten(m):
                if k.startswith("timestamp."):
                    continue
                cols.setdefault(k, []).append(v)
        out = {}
        for k, v in cols.items():
            if len(v) != len(msgs):
                raise LogError(f"{self.path.name}: topic {topic!r}: field {k!r} missing in some messages")
            try:
                out[k] = np.asarray(v, float) if k.endswith("_s") or _numeric(v) else np.asarray(v, object)
            except ValueError:
                raise LogError(
                    f"{self.path.name}: topic {topic!r}: field {k!r} changes length between messages"
                ) from None
        return out

    def frame(self, topic: str):
        """A pandas DataFrame of ``topic`` (list fields expanded into ``field.0``, ``field.1`` ...)."""
        import pandas as pd

        cols = {}
        for k, v in self.arrays(topic).items():
            if v.ndim == 2:
                for j in range(v.shape[1]):
                    cols[f"{k}.{j}"] = v[:, j]
            else:
                cols[k] = v
        return pd.DataFrame(cols)

    def events(self) -> list[tuple[float, str, str]]:
        """(time_s, level name, message) of ``/events``."""
        if "/events" not in self.topics:
            return []
        names = {v: k for k, v in S.LOG_LEVELS.items()}
        ep = self.epoch_ns
        return [
            ((stamp_ns(m["timestamp"]) - ep) * 1e-9, names.get(m["level"], "?"), m["message"])
            for m in self.messages("/events")
        ]

    def problems(self) -> list[str]:
        """One line per topic the readers cannot decode (unknown schema, malformed message)."""
        out = []
        for name in self.topics:
            try:
                self.messages(name)
            except LogError as e:
                out.append(str(e))
        return out

    def info(self) -> dict:
        """Topics, message counts, duration, rates and gaps (what ``bcfrepl log info`` prints)."""
        ep = self.epoch_ns
        rows = []
        all_t = []
        for name, t in self.topics.items():
            lt = (np.asarray(t.log_time_ns, np.int64) - ep) * 1e-9
            all_t.append(lt)
            row = {"topic": name, "schema": t.schema_name, "count": len(lt)}
            if len(lt) >= 2:
                dt = np.diff(np.sort(lt))
                med = float(np.median(dt))
                row.update(
                    start_s=float(lt.min()),
                    end_s=float(lt.max()),
                    rate_hz=float((len(lt) - 1) / (lt.max() - lt.min())) if lt.max() > lt.min() else float("nan"),
                    max_gap_s=float(dt.max()),
                    gaps=int((dt > 3 * med).sum()) if med > 0 else 0,
                )
            elif len(lt) == 1:
                row.update(
                    start_s=float(lt[0]), end_s=float(lt[0]), rate_hz=float("nan"), max_gap_s=float("nan"), gaps=0
                )
            rows.append(row)
        cat = np.concatenate(all_t) if all_t else np.zeros(0)
        return {
            "file": str(self.path),
            "size_bytes": self.size_bytes,
            "complete": self.complete,
            "truncation": self.truncation,
            "duration_s": float(cat.max() - cat.min()) if cat.size else 0.0,
            "messages": int(cat.size),
            "topics": rows,
            "metadata": sorted(self.metadata),
        }


def _numeric(v: list) -> bool:
    x = v[0]
    if isinstance(x, bool):
        return False
    if isinstance(x, (int, float)):
        return True
    return isinstance(x, list) and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in x)


def _flatten(d: dict, prefix: str = ""):
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _flatten(v, key + ".")
        else:
            yield key, v


def read_log(path) -> TrialLog:
    """Read every complete record of an MCAP file, finished or cut short.

    Uses MCAP's streaming reader in file order (no footer or index needed): a trial killed
    mid-way gives all messages of its closed chunks. Raises :class:`LogError` (one line)
    for a missing file or one that is not MCAP.
    """
    from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    size = path.stat().st_size
    if size == 0:
        raise LogError(f"{path}: empty file (nothing reached the disk before the writer stopped)")
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise LogError(f"{path}: not an MCAP file (bad magic bytes)")
        f.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        topics: dict[str, Topic] = {}
        metadata: dict[str, dict] = {}
        complete, truncation = False, None

        def handle(rec):
            nonlocal complete
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
                if rec.topic not in topics:
                    sc = schemas.get(rec.schema_id)
                    sdict = None
                    if sc is not None and sc.encoding == S.SCHEMA_ENCODING:
                        try:
                            sdict = json.loads(sc.data)
                        except ValueError:
                            sdict = None
                    topics[rec.topic] = Topic(
                        rec.topic, sc.name if sc else "", sc.encoding if sc else "", rec.message_encoding, sdict
                    )
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is not None:
                    t = topics[ch.topic]
                    t.log_time_ns.append(rec.log_time)
                    t.data.append(rec.data)
            elif isinstance(rec, Metadata):
                md = {}
                for k, v in rec.metadata.items():
                    try:
                        md[k] = json.loads(v)
                    except ValueError:
                        md[k] = v
                metadata.setdefault(rec.name, {}).update(md)
            elif isinstance(rec, Footer):
                complete = True

        in_summary = False
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if type(rec).__name__ == "DataEnd":
                    in_summary = True  # the summary repeats schemas/channels: nothing new
                if isinstance(rec, Chunk):
                    for inner in breakup_chunk(rec):
                        handle(inner)
                elif not in_summary or isinstance(rec, Footer):
                    handle(rec)
        except Exception as e:  # a record cut short by the crash: keep what came before
            truncation = f"{type(e).__name__}: {e}".strip()[:200]
    return TrialLog(path, topics, metadata, complete, truncation, size)

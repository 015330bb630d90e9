"""Clock alignment of the rig's streams onto the laptop's monotonic clock (paper Sec. 4.2).

Each device stamps its samples with its own clock (the robot's monotonic clock, the load-cell
logger's ms counter, Motive's frame timestamp). Two methods, stated in each log's
``rig.clock_alignment`` metadata with their residuals:

- **round trip** (the robot daemon, Cristian's method as in NTP): the laptop sends ``ping``
  at t0, the daemon answers with its clock t1, the reply arrives at t2; offset =
  t1 - (t0 + t2) / 2 from the exchange with the smallest round trip of N. The error of
  that offset is bounded by half that round trip (``residual_s``).
- **lower envelope** (one-way streams: load cell, mocap): offset = min(arrival - device time)
  over the samples so far, i.e. the sample that travelled fastest; device time + offset
  is then the arrival time of a zero-queueing sample. The residual is the spread of
  (arrival - device - offset) (median and 95th percentile: the transport jitter), and a
  linear fit of the envelope gives the clocks' drift.
"""

from __future__ import annotations

import numpy as np


class EnvelopeAligner:
    """Maps a one-way stream's device times onto the laptop clock (lower envelope)."""

    def __init__(self, name: str, extra_latency_s: float = 0.0):
        self.name = name
        self.extra_latency_s = float(extra_latency_s)  #: known device-side latency (e.g. mocap's reported one)
        self.offset_s = None
        self._delays: list = []
        self._pairs: list = []

    def update(self, device_t_s: np.ndarray, arrival_s: np.ndarray) -> None:
        if not len(device_t_s):
            return
        d = np.asarray(arrival_s, float) - np.asarray(device_t_s, float)
        m = float(d.min())
        self.offset_s = m if self.offset_s is None else min(self.offset_s, m)
        if len(self._delays) < 200_000:
            self._delays.extend(d.tolist())
            i = int(np.argmin(d))
            self._pairs.append((float(device_t_s[i]), float(d[i])))

    def to_local(self, device_t_s: np.ndarray) -> np.ndarray:
        """Device times -> laptop clock (s, time.monotonic) of the measurement."""
        if self.offset_s is None:
            raise RuntimeError(f"{self.name}: no sample to align on yet")
        return np.asarray(device_t_s, float) + self.offset_s - self.extra_latency_s

    def report(self) -> dict:
        d = np.asarray(self._delays) - (self.offset_s or 0.0)
        out = {
            "method": "lower envelope of arrival - device time",
            "samples": int(len(d)),
            "offset_s": self.offset_s,
            "extra_latency_s": self.extra_latency_s,
        }
        if len(d):
            out["residual_median_s"] = float(np.median(d))
            out["residual_p95_s"] = float(np.percentile(d, 95))
        if len(self._pairs) > 10:
            t, e = np.array(self._pairs).T
            if np.ptp(t) > 0:
                out["drift_ppm"] = float(np.polyfit(t, e, 1)[0] * 1e6)
        return out


class RoundTripAligner:
    """Offset of a request/reply peer's clock: the exchange with the smallest round trip wins."""

    def __init__(self, name: str):
        self.name = name
        self.best = None  # (rtt, offset)
        self.n = 0

    def add(self, t0_s: float, t_peer_s: float, t2_s: float) -> None:
        rtt = t2_s - t0_s
        self.n += 1
        if rtt >= 0 and (self.best is None or rtt < self.best[0]):
            self.best = (rtt, t_peer_s - (t0_s + t2_s) / 2)

    @property
    def offset_s(self) -> float:
        if self.best is None:
            raise RuntimeError(f"{self.name}: no round trip yet")
        return self.best[1]

    def to_local(self, peer_t_s):
        return np.asarray(peer_t_s, float) - self.offset_s

    def report(self) -> dict:
        return {
            "method": "round trip (Cristian / NTP): offset at the smallest of N round trips",
            "exchanges": self.n,
            "offset_s": None if self.best is None else self.best[1],
            "min_round_trip_s": None if self.best is None else self.best[0],
            "residual_s": None if self.best is None else self.best[0] / 2,
        }

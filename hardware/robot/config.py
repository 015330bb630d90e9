"""The rig's TOML configuration files: the robot daemon's and the laptop's (paper Sec. 4).

One file per side; relative paths inside a file are relative to that file. Every value is
checked when the file is read and a bad one fails with one line naming file, key and
what was expected (:class:`ConfigError`). See hardware/README.md for every key; the files
``hardware/robot/robotd.example.toml``, ``hardware/laptop/rig.example.toml`` and
``hardware/laptop/EMULATED.toml`` are complete examples.
"""

from __future__ import annotations

import ipaddress
import math
import tomllib
from pathlib import Path


class ConfigError(ValueError):
    """A bad configuration file or value (one line)."""


def read_toml(path) -> dict:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    doc["_path"] = str(path.resolve())
    doc["_dir"] = str(path.resolve().parent)
    return doc


class Section:
    """Typed access to one table of a config file, with one-line errors."""

    def __init__(self, doc: dict, name: str):
        self.doc, self.name = doc, name
        self.t = doc.get(name, {})
        if not isinstance(self.t, dict):
            raise ConfigError(f"{doc['_path']}: [{name}] must be a table")

    def _err(self, key, what):
        return ConfigError(f"{self.doc['_path']}: [{self.name}] {key}: {what}")

    def has(self, key) -> bool:
        return key in self.t

    def str(self, key, default=None, choices=None) -> str:
        v = self.t.get(key, default)
        if not isinstance(v, str):
            raise self._err(key, f"expected a string, got {v!r}")
        if choices and v not in choices:
            raise self._err(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def num(self, key, default=None, lo=-math.inf, hi=math.inf, integer=False) -> float:
        v = self.t.get(key, default)
        ok = isinstance(v, int) if integer else isinstance(v, (int, float))
        if isinstance(v, bool) or not ok or not math.isfinite(v) or not (lo <= v <= hi):
            kind = "an integer" if integer else "a number"
            raise self._err(key, f"expected {kind} in [{lo}, {hi}], got {v!r}")
        return int(v) if integer else float(v)

    def bool(self, key, default=False) -> bool:
        v = self.t.get(key, default)
        if not isinstance(v, bool):
            raise self._err(key, f"expected true or false, got {v!r}")
        return v

    def path(self, key, default=None, must_exist=True) -> Path:
        v = self.str(key, default)
        p = Path(v)
        p = p if p.is_absolute() else Path(self.doc["_dir"]) / p
        if must_exist and not p.exists():
            raise self._err(key, f"{p} does not exist")
        return p

    def list(self, key, default=None, n=None) -> list:
        v = self.t.get(key, default)
        if not isinstance(v, list) or (n is not None and len(v) != n):
            raise self._err(key, f"expected a list{f' of {n}' if n else ''}, got {v!r}")
        return v


def check_bind(endpoint: str, allow_any: bool, where: str) -> str:
    """A tcp://ADDRESS:PORT endpoint on one interface (no wildcard unless allowed)."""
    if not endpoint.startswith("tcp://") or ":" not in endpoint[6:]:
        raise ConfigError(f"{where}: expected tcp://ADDRESS:PORT, got {endpoint!r}")
    host, _, port = endpoint[6:].rpartition(":")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"{where}: bad port in {endpoint!r}")
    if host in ("*", "0.0.0.0", "::", "[::]") and not allow_any:
        raise ConfigError(
            f"{where}: {endpoint!r} listens on every interface; give the wired link's address "
            f"(e.g. tcp://192.168.50.2:{port}) or set allow_any_interface = true"
        )
    if host not in ("*",):
        try:
            ipaddress.ip_address(host.strip("[]"))
        except ValueError:
            raise ConfigError(f"{where}: {host!r} is not an IP address (interface names are not accepted)") from None
    return endpoint

"""Where the rig finds its physical backend: a backend registers itself here, the trials look it up.

bcfrepl.rig names no package above it. The laptop side of the hardware package
(:mod:`hardware.laptop`) registers its rig factory when imported (its ``__init__`` is the
registration point, declared in tests/test_architecture.py); the command line
(:mod:`bcfrepl.rig.cli`), the notebooks and the tests import it before a trial on ``--backend
hardware``. Imports nothing of bcfrepl.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: the package that registers each physical backend when imported (never imported from here)
PROVIDERS = {"hardware": "hardware.laptop"}


@dataclass(frozen=True)
class Backend:
    name: str
    make_rig: Callable  #: (mount, params, seed, config path or None) -> bcfrepl.rig.devices.Rig
    config_error: type[Exception] = ValueError  #: what make_rig raises for a bad configuration
    provider: str = ""  #: the module that registered it


_BACKENDS: dict[str, Backend] = {}


def register(name: str, make_rig: Callable, config_error: type[Exception] = ValueError, provider: str = "") -> Backend:
    """Register (or replace) the rig factory of backend ``name``; returns the entry."""
    if not name or name == "sim":
        raise ValueError(f"register: a physical backend needs a name other than 'sim', got {name!r}")
    entry = Backend(name, make_rig, config_error, provider)
    _BACKENDS[name] = entry
    return entry


def lookup(name: str) -> Backend | None:
    """The registered backend ``name``, or None when its provider was not imported."""
    return _BACKENDS.get(name)


def missing(name: str) -> str:
    """One line saying why backend ``name`` is unavailable and what registers it."""
    who = PROVIDERS.get(name)
    how = f"import {who} first (bcfrepl rig does)" if who else "no package provides it"
    return f"no {name!r} backend registered: {how}"

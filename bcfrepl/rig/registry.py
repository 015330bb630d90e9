"""Where the rig finds its physical backend: a backend registers itself here, the trials look it up.

bcfrepl.rig names no package above it. The laptop side of the hardware package
(:mod:`hardware.laptop`) registers its rig factory when imported (its ``__init__`` is the
registration point, declared in tests/test_architecture.py). A backend's package is declared as
a plugin, an entry point of the group ``bcfrepl.rig_backends`` in pyproject.toml (the standard
Python plugin declaration), so the first lookup of a backend not yet registered loads the package
its entry point names: a user's script needs no import of its own before a trial on ``--backend
hardware``. Imports nothing of bcfrepl.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

#: the entry-point group under which a package declares the physical backend it registers
ENTRY_POINT_GROUP = "bcfrepl.rig_backends"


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


def _declared(name: str):
    """The entry point declaring backend ``name`` (pyproject.toml's group), or None."""
    from importlib.metadata import entry_points

    return next(iter(entry_points(group=ENTRY_POINT_GROUP, name=name)), None)


def lookup(name: str) -> Backend | None:
    """The registered backend ``name``; a backend declared as an entry point is loaded (and so
    registered) on its first lookup. None when no package declares it or its package fails to load."""
    if name not in _BACKENDS and (ep := _declared(name)) is not None:
        try:
            ep.load()
        except ImportError:
            return None
    return _BACKENDS.get(name)


def missing(name: str) -> str:
    """One line saying why backend ``name`` is unavailable and what registers it."""
    ep = _declared(name)
    if ep is None:
        return f"no {name!r} backend: no installed package declares it (entry point group {ENTRY_POINT_GROUP!r})"
    return f"no {name!r} backend: its package {ep.value!r} could not be imported (is the project installed whole?)"

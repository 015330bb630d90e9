#!/usr/bin/env python3
"""The package moves that make the packages match the floors (DESIGN.md): a re-runnable codemod.

Run from the repository's root (any checkout, before or after other branches are merged):

    python scripts/restructure.py            # move, rewrite, format; prints every change
    python scripts/restructure.py --dry-run  # print what would change, touch nothing
    python scripts/restructure.py --graph    # print the package graph's circles and floors only

It is idempotent (a second run prints "nothing to do" and changes nothing) and moves files with
``git mv``, so history follows them. What it does:

1. **Moves.** The studies of ``bcfrepl/fluid/`` (the factor study, the speed diagnostics, the
   plugin's benchmark: each imports the model or a study above it) into ``bcfrepl/speed_limits/``,
   so that ``fluid`` holds the physics below the model only; the twin's benchmark
   ``bcfrepl/logs/bench.py`` into ``bcfrepl/rig/bench.py``; ``hardware/`` split by folder into
   ``hardware/robot/`` (the Pi: daemon, drivers, protocol, keys, config; numpy only) and
   ``hardware/laptop/`` (backends, NatNet, emulators, measurements), each with its data files.
   A file another branch added beside the moved ones moves with the module whose name it extends
   (``hardware/emulators_world.py`` with ``emulators``); a hardware module it cannot place stops
   the run before anything changes (exit 2, naming it).
2. **Imports** in bcfrepl/, hardware/, notebooks/, scripts/, tests/: every ``import`` and
   ``from ... import`` naming a moved module (relative ones resolved and written relative again),
   and every name imported through ``bcfrepl.selection`` other than its run and its rule,
   imported from the submodule that defines it (``S.FAMILIES`` through an alias becomes
   ``design.FAMILIES`` with ``design`` imported). Located with ``ast``, rewritten line by line.
3. **Names and paths in text** (docstrings, comments, strings, docs/, README.md, Makefile,
   pyproject.toml, the systemd unit, the TOML files): dotted module names (``bcfrepl.fluid.study``)
   and file paths (``hardware/robotd.py``, ``"hardware" / "EMULATED.toml"``) of moved files.
4. **Targeted edits** (regexes on the lines concerned, each reported, each skipped when already
   done): the rig's hardware backend found through :mod:`bcfrepl.rig.registry` (hardware.laptop
   registers into it) instead of ``importlib``; ``bcfrepl/selection/__init__.py`` exporting
   ``run`` and ``choose_default`` only (lazily); pyproject's package data; the package-level
   layers contract in tests/test_architecture.py (the block between its markers is written from
   :data:`LAYERS_BLOCK`); callers of ``--backend hardware`` outside the command line importing
   ``hardware.laptop``.
5. ``ruff check --fix --select I001`` and ``ruff format`` on the Python files it changed.

What it cannot do is printed at the end under "by hand" (e.g. a ``from bcfrepl import selection``
inside a string of a test's message).
"""

from __future__ import annotations

import argparse
import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path.cwd()
SELF = Path(__file__).resolve()

#: where text is rewritten (directories recursively, files as named)
ROOTS = ("bcfrepl", "hardware", "notebooks", "scripts", "tests", "docs", "Makefile", "README.md", "pyproject.toml")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".service", ".txt", ".cfg", ".ini", ""}
SKIP_DIRS = {"node", "node_modules", "__pycache__", ".venv", ".git"}

#: the robot side (the Raspberry Pi) and the laptop side of hardware/, by module stem
ROBOT = ("robotd", "messages", "protocol", "servos", "sensors", "clock", "keys", "config", "fakes", "rig_calibration")
LAPTOP = ("backends", "link", "natnet", "emulators", "emulated_devices", "emulated_world", "measurements")
#: data files of hardware/ and the side they belong to (README.md stays: it covers both sides)
HARDWARE_DATA = {
    "robotd.example.toml": "robot",
    "bcfrepl-robotd.service": "robot",
    "EMULATED.toml": "laptop",
    "rig.example.toml": "laptop",
}
#: the studies in bcfrepl/fluid/ (each imports the model or a study above it), by module stem
FLUID_STUDIES = ("study", "diagnostics", "bench")
#: what stays in bcfrepl/fluid/: the physics below the model
FLUID_PHYSICS = ("__init__", "ebt")

INIT_TEXT = {
    "bcfrepl/speed_limits/__init__.py": '''\
"""What limits the BCFbot's speed (paper Sec. 4.1, 5.1, 6.1, 6.3; notebook 06_4): studies over the fluid models.

:mod:`~bcfrepl.speed_limits.diagnostics` reads, from any midline time series, head recoil, the
fin edge's lateral velocity and slope, slip, Lighthill's mean thrust, the zero-thrust speed and
the thrust-drag balance; :mod:`~bcfrepl.speed_limits.study` runs the factor study (each factor
alone and combined); :mod:`~bcfrepl.speed_limits.bench` times the reactive-force plugin against
the quasi-steady model (``make bench``). The fluid physics itself is :mod:`bcfrepl.fluid`, below
the model; this package sits above the gaits, the replication and the model selection it uses.
"""
''',
    "hardware/robot/__init__.py": '''\
"""The robot side of the rig (the Raspberry Pi 4B in the head, paper Sec. 4.1): daemon, drivers, protocol.

:mod:`~hardware.robot.robotd` (``bcfrepl-robotd``, or ``python -m hardware.robot``) with
:mod:`~hardware.robot.protocol`, :mod:`~hardware.robot.servos`, :mod:`~hardware.robot.sensors`,
:mod:`~hardware.robot.clock`, :mod:`~hardware.robot.config`, :mod:`~hardware.robot.keys`,
:mod:`~hardware.robot.fakes` and :mod:`~hardware.robot.rig_calibration`. They import numpy,
pyzmq and the device packages (inside the drivers that need them), and of bcfrepl only
:mod:`bcfrepl.cpg` (with :mod:`bcfrepl.native`); never mujoco, dm_control or torch, and nothing
of :mod:`hardware.laptop` (tests/test_architecture.py).
"""
''',
    "hardware/robot/__main__.py": '''\
"""``python -m hardware.robot``: the robot daemon (the same as ``bcfrepl-robotd``)."""

import sys

from .robotd import main

sys.exit(main())
''',
    "hardware/laptop/__init__.py": '''\
"""The laptop side of the rig (paper Sec. 4.1 - 4.2): the rig backend, NatNet, the emulators, the measurements.

:mod:`~hardware.laptop.backends` builds a :class:`bcfrepl.rig.devices.Rig` from a TOML
configuration (servos and power through the robot's daemon, load cell, motion capture through
:mod:`~hardware.laptop.natnet`, clock alignment); :mod:`~hardware.laptop.emulators` stands in
for every device in tests, its physical world through bcfrepl.sim (MuJoCo);
:mod:`~hardware.laptop.measurements` writes the measured blocks of hardware/README.md.

Importing this package registers the rig's ``hardware`` backend with
:mod:`bcfrepl.rig.registry` (the registration point, declared in tests/test_architecture.py):
bcfrepl.rig never imports this package; the command line (:mod:`bcfrepl.rig.cli`), the
notebooks and the tests import it before a trial on ``--backend hardware``.
"""

from bcfrepl.rig.registry import register

from ..robot.config import ConfigError
from .backends import make_rig

register("hardware", make_rig, config_error=ConfigError, provider=__name__)
''',
    "hardware/__init__.py": '''\
"""The physical rig of the paper (Sec. 4.1 - 4.2), in two folders that run on two machines.

- :mod:`hardware.robot`: the robot side, on the Raspberry Pi in the head (daemon, drivers,
  protocol, keys, config; numpy only, never mujoco or torch);
- :mod:`hardware.laptop`: the laptop side (the rig backend, NatNet, emulators, measurements),
  which registers the rig's ``hardware`` backend with :mod:`bcfrepl.rig.registry` when imported.

hardware/README.md describes both; bcfrepl imports neither below its command line.
"""
''',
    "bcfrepl/rig/registry.py": '''\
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
''',
}

MAKE_RIG_BRANCH = """    if backend == "hardware":
        # the physical backend registers itself (hardware.laptop, imported by the command line,
        # the notebooks and the tests): bcfrepl.rig imports nothing of the hardware package
        from .registry import lookup, missing

        found = lookup(backend)
        if found is None:
            raise HardwareNotImplemented(missing(backend))
        try:
            return found.make_rig(mount, params, seed, hardware_config or None)
        except found.config_error as e:
            raise UsageError(f"--config: {e}") from None
"""

CLI_HARDWARE = '''def _hardware():
    """The sibling package hardware/, imported statically (importing its laptop side registers the
    rig's hardware backend with bcfrepl.rig.registry); the set-up commands use modules of both sides."""
    import types

    from .. import paths

    if str(paths.ROOT) not in sys.path:
        sys.path.insert(0, str(paths.ROOT))
    try:
        import hardware.laptop  # noqa: F401  (registers the backend)
{imports}
    except ImportError as e:
        raise UsageError(f"the hardware package does not import ({{e}})") from None
    return types.SimpleNamespace({names})
'''

SELECTION_INIT_BODY = """
# The package exports its run and its rule only, and loads neither until asked (importing
# bcfrepl.selection.design does not load the study): every other name is imported from the
# submodule that defines it (tests/test_architecture.py).
__all__ = ["choose_default", "run"]


def __getattr__(name: str):
    if name == "run":
        from .study import run

        return run
    if name == "choose_default":
        from ..claims import choose_default

        return choose_default
    raise AttributeError(f"module {__name__!r} has no attribute {name!r} (import it from its submodule)")
"""

BEGIN = "# ---- package layers (written by scripts/restructure.py; edit LAYERS_BLOCK there) ----"
END = "# ---- end of package layers ----"
LAYERS_BLOCK = '''
#: The floors of the house, top to bottom (DESIGN.md): a package imports packages on its own floor
#: or below, never above; among the packages no circle. A package is a subpackage or a top-level
#: module of bcfrepl, or a side of hardware/; every ``cli`` and ``__main__`` module is on the top
#: floor (the command lines). A package missing from this table fails the test: place it here.
FLOORS = (
    ("command lines", "bcfrepl.cli", "bcfrepl.bench", "bcfrepl.notebooks"),
    ("laptop", "hardware", "hardware.laptop"),
    ("learning, video, rig", "bcfrepl.rl", "bcfrepl.video", "bcfrepl.rig"),
    ("studies", "bcfrepl.replication", "bcfrepl.selection", "bcfrepl.speed_limits"),
    ("gaits", "bcfrepl.gaits", "bcfrepl.tasks", "bcfrepl.mapping", "bcfrepl.render"),
    ("physics core", "bcfrepl.sim"),
    ("model", "bcfrepl.model", "bcfrepl.fluid"),
    ("robot", "hardware.robot"),
    ("base", "bcfrepl", "bcfrepl.params", "bcfrepl.paper", "bcfrepl.claims", "bcfrepl.cpg", "bcfrepl.native",
     "bcfrepl.analysis", "bcfrepl.logs", "bcfrepl.cache", "bcfrepl.blocks", "bcfrepl.provenance",
     "bcfrepl.report", "bcfrepl.paths", "bcfrepl.errors", "bcfrepl.cli_args"),
)
#: Imports no ``import`` statement shows, declared here and counted as edges: (importer, imported,
#: how). Every module that calls ``importlib.import_module`` (or loads a module from a file) must
#: be listed, with every module it can load; a registration point is listed the same way.
DYNAMIC_EDGES = (
    ("bcfrepl.cli", "bcfrepl.rl.cli", "importlib: the subcommands' CLI modules"),
    ("bcfrepl.cli", "bcfrepl.rig.cli", "importlib: the subcommands' CLI modules"),
    ("bcfrepl.cli", "bcfrepl.logs.cli", "importlib: the subcommands' CLI modules"),
    ("bcfrepl.cli", "bcfrepl.video.cli", "importlib: the subcommands' CLI modules"),
    ("bcfrepl.cli", "bcfrepl.mapping.cli", "importlib: the subcommands' CLI modules"),
    ("bcfrepl.bench", "bcfrepl.rl.bench", "importlib: make bench's plugins"),
    ("bcfrepl.bench", "bcfrepl.video.bench", "importlib: make bench's plugins"),
    ("bcfrepl.bench", "bcfrepl.rig.bench", "importlib: make bench's plugins"),
    ("bcfrepl.bench", "bcfrepl.speed_limits.bench", "importlib: make bench's plugins"),
    ("bcfrepl.video.bench", "bcfrepl.video.analyze", "importlib: another commit's video package, from its files"),
    ("hardware.laptop", "bcfrepl.rig.registry", "registration point: the rig's hardware backend"),
)
#: the modules allowed to load modules by name (each one's loads are declared above)
DYNAMIC_LOADERS = ("bcfrepl.cli", "bcfrepl.bench", "bcfrepl.video.bench")
_LOADS = re.compile(r"importlib\\.import_module\\(|spec_from_file_location\\(|__import__\\(")


def _package(module: str) -> str:
    """The node of the package graph that ``module`` belongs to."""
    parts = module.split(".")
    if parts[-1] in ("cli", "__main__") and len(parts) > 2:
        return module
    if parts[0] == "hardware":
        return ".".join(parts[:2]) if len(parts) > 1 and parts[1] in ("robot", "laptop") else "hardware"
    return ".".join(parts[:2])


def _floor_of() -> dict[str, int]:
    return {p: i for i, (_, *pkgs) in enumerate(FLOORS) for p in pkgs}


def _floor(floors: dict[str, int], package: str) -> int | None:
    """A package's floor; the command-line modules are on the top floor."""
    return 0 if package.endswith((".cli", ".__main__")) else floors.get(package)


def package_edges(graph) -> dict[str, dict[str, tuple[str, str]]]:
    """package -> {package it imports: (one module edge that shows it)}, the declared dynamic edges
    included; edges inside a package left out."""
    out: dict[str, dict[str, tuple[str, str]]] = {}
    pairs = [(m, d) for m in _ours(graph) for d in graph.find_modules_directly_imported_by(m)]
    pairs += [(a, b) for a, b, _ in DYNAMIC_EDGES]
    for m in _ours(graph):
        out.setdefault(_package(m), {})
    for m, d in pairs:
        if d.split(".")[0] not in PROJECT:
            continue
        a, b = _package(m), _package(d)
        out.setdefault(a, {})
        out.setdefault(b, {})
        if a != b:
            out[a].setdefault(b, (m, d))
    return out


def test_every_package_has_a_floor(graph):
    floors = _floor_of()
    loose = sorted(p for p in package_edges(graph) if p not in floors and not p.endswith((".cli", ".__main__")))
    assert not loose, f"packages on no floor (add them to FLOORS in tests/test_architecture.py): {loose}"


def _upward(edges: dict[str, dict[str, tuple[str, str]]]) -> list[str]:
    """Every package edge that points to a higher floor, with one module edge showing it."""
    floors = _floor_of()
    up = []
    for a, deps in edges.items():
        for b, (m, d) in deps.items():
            fa, fb = _floor(floors, a), _floor(floors, b)
            if fa is not None and fb is not None and fb < fa:
                up.append(f"{a} ({FLOORS[fa][0]}) imports {b} ({FLOORS[fb][0]}): {m} -> {d}")
    return sorted(up)


def test_no_package_imports_a_package_above_it(graph):
    up = _upward(package_edges(graph))
    assert not up, "imports pointing up:\\n" + "\\n".join(up)


def test_no_package_circles(graph):
    edges = {a: set(deps) for a, deps in package_edges(graph).items()}
    assert not _cycles(edges), f"package circles (imports folded to packages, importlib counted): {_cycles(edges)}"


def test_every_dynamic_import_is_declared():
    """A module that loads modules by name is a declared loader, and what it loads is declared:
    the loaders' name lists hold only modules declared as its edges."""
    loaders = set()
    for d in PROJECT:
        for p in (ROOT / d).rglob("*.py"):
            if _LOADS.search(p.read_text()):
                rel = p.relative_to(ROOT).with_suffix("")
                loaders.add(".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts))
    assert loaders == set(DYNAMIC_LOADERS), f"modules loading modules by name: {sorted(loaders)}"
    declared = {(a, b) for a, b, _ in DYNAMIC_EDGES}
    for loader in DYNAMIC_LOADERS:
        text = (ROOT / (loader.replace(".", "/") + ".py")).read_text()
        named = set(re.findall(r"[\\"'](bcfrepl(?:\\.\\w+)+|hardware(?:\\.\\w+)+)[\\"']", text))
        loads = sorted(n for n in named if n.rsplit(".", 1)[-1] in ("bench", "cli"))
        undeclared = [n for n in loads if (loader, n) not in declared]
        assert not undeclared, f"{loader} loads modules not in DYNAMIC_EDGES: {undeclared}"
    for _, b, _ in DYNAMIC_EDGES:
        assert (ROOT / (b.replace(".", "/") + ".py")).exists() or (ROOT / b.replace(".", "/")).is_dir(), b


def test_the_hardware_backend_registers_itself_with_the_rig():
    """bcfrepl.rig names no hardware module; hardware.laptop registers the backend on import."""
    import hardware.laptop  # noqa: F401
    from bcfrepl.rig import registry

    entry = registry.lookup("hardware")
    assert entry is not None and entry.provider == "hardware.laptop"
    rig_text = "".join(p.read_text() for p in (ROOT / "bcfrepl" / "rig").glob("*.py") if p.name != "cli.py")
    assert "import_module" not in rig_text
    graph = grimp.build_graph(*PROJECT)
    up = [b for b in package_edges(graph).get("bcfrepl.rig", {}) if b.split(".")[0] == "hardware"]
    assert not up, f"bcfrepl.rig imports {up}"


def test_the_layers_check_finds_a_planted_upward_import():
    fake = {
        "bcfrepl.params": {"bcfrepl.sim": ("bcfrepl.params", "bcfrepl.sim")},
        "bcfrepl.sim": {"bcfrepl.params": ("bcfrepl.sim", "bcfrepl.params")},
        "bcfrepl.gaits": {"bcfrepl.rig.cli": ("bcfrepl.gaits", "bcfrepl.rig.cli")},
    }
    assert _upward(fake) == [
        "bcfrepl.gaits (gaits) imports bcfrepl.rig.cli (command lines): bcfrepl.gaits -> bcfrepl.rig.cli",
        "bcfrepl.params (base) imports bcfrepl.sim (physics core): bcfrepl.params -> bcfrepl.sim",
    ]
    assert _package("hardware.laptop.emulators") == "hardware.laptop"
    assert _package("bcfrepl.fluid.ebt") == "bcfrepl.fluid" and _package("bcfrepl.rig.cli") == "bcfrepl.rig.cli"


def print_package_graph() -> None:
    """``python tests/test_architecture.py``: the package graph's strongly connected groups and each
    package's floor (what the tests above check)."""
    import sys

    sys.path.insert(0, str(ROOT))
    graph = grimp.build_graph(*PROJECT, include_external_packages=True)
    edges = package_edges(graph)
    circles = _cycles({a: set(d) for a, d in edges.items()})
    print("package circles:", circles or "none")
    for c in circles:
        for a in c:
            print("  ", a, "->", ", ".join(f"{b} ({' -> '.join(edges[a][b])})" for b in sorted(edges[a]) if b in c))
    floors = _floor_of()
    for p in sorted(edges, key=lambda p: (_floor(floors, p) if _floor(floors, p) is not None else -1, p)):
        name = FLOORS[_floor(floors, p)][0] if _floor(floors, p) is not None else "ON NO FLOOR"
        print(f"{name:21s} {p:28s} -> {', '.join(sorted(edges[p]))}")


if __name__ == "__main__":
    print_package_graph()
'''


class Report:
    def __init__(self, dry: bool):
        self.dry = dry
        self.lines: list[str] = []
        self.manual: list[str] = []
        self.changed_py: set[Path] = set()

    def did(self, what: str) -> None:
        self.lines.append(what)
        print(("would " if self.dry else "") + what)

    def by_hand(self, what: str) -> None:
        self.manual.append(what)


# ---------------------------------------------------------------- the plan


def module_of(rel: Path) -> str:
    parts = rel.with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _stop(message: str) -> None:
    """One line on stderr, exit 2, nothing changed."""
    print(message, file=sys.stderr)
    sys.exit(2)


def plan_moves(rep: Report) -> dict[Path, Path]:
    """old path -> new path (relative to ROOT) of every file still to move."""
    moves: dict[Path, Path] = {}
    hw = ROOT / "hardware"
    unknown = []
    for p in sorted(hw.iterdir()) if hw.is_dir() else []:
        if p.name in ("robot", "laptop", "README.md", "__init__.py", "__pycache__") or p.name.startswith("."):
            continue
        side = HARDWARE_DATA.get(p.name)
        stem = p.name.split(".")[0] if p.suffix == ".py" or p.is_dir() else None
        if side is None and stem is not None:
            for s, names in (("robot", ROBOT), ("laptop", LAPTOP)):
                if any(stem == n or stem.startswith(n + "_") for n in names):
                    side = s
        if side is None:
            unknown.append(p.name)
            continue
        moves[p.relative_to(ROOT)] = Path("hardware", side, p.name)
    if unknown:
        _stop(
            f"restructure: hardware/ holds files of no known side: {', '.join(unknown)} "
            "(add them to ROBOT, LAPTOP or HARDWARE_DATA in scripts/restructure.py); nothing changed"
        )
    fluid = ROOT / "bcfrepl" / "fluid"
    for p in sorted(fluid.glob("*.py")):
        if any(p.stem == n or p.stem.startswith(n + "_") for n in FLUID_STUDIES):
            moves[p.relative_to(ROOT)] = Path("bcfrepl", "speed_limits", p.name)
        elif not any(p.stem == n or p.stem.startswith(n + "_") for n in FLUID_PHYSICS):
            rep.by_hand(f"bcfrepl/fluid/{p.name}: neither physics nor a known study; left in place (check its imports)")
    bench = Path("bcfrepl", "logs", "bench.py")
    if (ROOT / bench).exists():
        moves[bench] = Path("bcfrepl", "rig", "bench.py")
    for old, new in moves.items():
        if (ROOT / new).exists():
            _stop(f"restructure: {new} exists already, {old} cannot move there; nothing changed")
    return moves


def settled_moves() -> dict[Path, Path]:
    """old path -> new path of the files already moved (by an earlier run), so that names of the
    old places that came in since (a merge of work begun before the moves) are still rewritten."""
    out: dict[Path, Path] = {}
    for side in ("robot", "laptop"):
        for p in sorted((ROOT / "hardware" / side).glob("*")) if (ROOT / "hardware" / side).is_dir() else []:
            if p.is_file() and p.name != "__init__.py" and p.name != "__main__.py":
                out[Path("hardware", p.name)] = p.relative_to(ROOT)
    for p in sorted((ROOT / "bcfrepl" / "speed_limits").glob("*.py")):
        if p.name != "__init__.py":
            out[Path("bcfrepl", "fluid", p.name)] = p.relative_to(ROOT)
    if (ROOT / "bcfrepl" / "rig" / "bench.py").exists() and not (ROOT / "bcfrepl" / "logs" / "bench.py").exists():
        out[Path("bcfrepl", "logs", "bench.py")] = Path("bcfrepl", "rig", "bench.py")
    return out


def module_map(moves: dict[Path, Path]) -> dict[str, str]:
    out = {}
    for old, new in moves.items():
        if old.suffix == ".py":
            out[module_of(old)] = module_of(new)
        elif (ROOT / old).is_dir():
            for p in (ROOT / old).rglob("*.py"):
                r = p.relative_to(ROOT / old)
                out[module_of(old / r)] = module_of(new / r)
    return out


def selection_exports() -> dict[str, str]:
    """name -> the module that defines it, for the names bcfrepl.selection re-exports today."""
    init = ROOT / "bcfrepl" / "selection" / "__init__.py"
    out: dict[str, str] = {}
    if not init.exists():
        return out
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = resolve(node.level, node.module, "bcfrepl.selection", True)
            for a in node.names:
                out[a.asname or a.name] = base
    if out:
        return out
    # already rewritten: what each submodule defines at its top level (for callers added since)
    for p in sorted((ROOT / "bcfrepl" / "selection").glob("*.py")):
        if p.stem.startswith("__"):
            continue
        for node in ast.parse(p.read_text()).body:
            names = []
            if isinstance(node, ast.FunctionDef | ast.ClassDef):
                names = [node.name]
            elif isinstance(node, ast.Assign | ast.AnnAssign):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                names = [t.id for t in targets if isinstance(t, ast.Name)]
            for n in names:
                if not n.startswith("_") and not (ROOT / "bcfrepl" / "selection" / f"{n}.py").exists():
                    out.setdefault(n, f"bcfrepl.selection.{p.stem}")
    return out


KEPT_EXPORTS = {"run", "choose_default"}
_EXPORTS: dict[str, str] = {}  #: selection_exports() of this run, for the text rules


# ---------------------------------------------------------------- imports


def resolve(level: int, module: str | None, current: str, is_pkg: bool) -> str:
    base = current.split(".") if is_pkg else current.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, *(module.split(".") if module else [])])


def relativize(target: str, current: str, is_pkg: bool) -> str | None:
    """``target`` written relative to module ``current`` (None when in another top package)."""
    base = current.split(".") if is_pkg else current.split(".")[:-1]
    t = target.split(".")
    if not base or t[0] != base[0]:
        return None
    common = 0
    while common < min(len(base), len(t)) and base[common] == t[common]:
        common += 1
    level = len(base) - common + 1
    return "." * level + ".".join(t[common:])


def _all_modules() -> set[str]:
    out = set()
    for top in ("bcfrepl", "hardware"):
        for p in (ROOT / top).rglob("*.py"):
            out.add(module_of(p.relative_to(ROOT)))
    return out


def rewrite_imports(text: str, old_mod: str, new_mod: str, is_pkg: bool, mods: dict[str, str], exports, known):
    """The source with its imports of moved modules (and of selection's re-exports) rewritten,
    and what could not be rewritten."""
    try:
        tree = ast.parse(text)
    except SyntaxError as e:
        return text, [f"does not parse ({e}); imports not rewritten"]
    lines = text.splitlines(keepends=True)
    edits = []  # (first line, last line, replacement lines) 0-based inclusive
    problems = []
    moved_file = old_mod != new_mod
    aliases = {}  # local name bound to the bcfrepl.selection package -> import node
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = resolve(node.level, node.module, old_mod, is_pkg) if node.level else node.module
            groups: dict[str, list[str]] = {}
            for a in node.names:
                full = f"{base}.{a.name}"
                if full in mods:
                    src = mods[full].rsplit(".", 1)[0]
                elif base in mods:
                    src = mods[base]
                elif base == "bcfrepl.selection" and a.name in exports and a.name not in KEPT_EXPORTS:
                    src = exports[a.name]
                else:
                    src = base
                if src == "bcfrepl" and a.name == "selection":
                    aliases[a.asname or a.name] = node
                groups.setdefault(src, []).append(a.name + (f" as {a.asname}" if a.asname else ""))
            if list(groups) == [base] and not (moved_file and node.level):
                continue
            stmts = []
            for src, names in groups.items():
                mod = src
                if node.level:
                    mod = relativize(src, new_mod, is_pkg) or src
                stmts.append(f"from {mod} import {', '.join(names)}")
            original = "".join(lines[node.lineno - 1 : node.end_lineno])
            if len(stmts) == 1:
                # keep the layout: change only the module part of the first line
                first = lines[node.lineno - 1]
                m = re.compile(r"(\s*from\s+)([.\w]+)(\s+import\b)").match(first, 0)
                if m is None:
                    problems.append(f"line {node.lineno}: import not understood: {first.strip()}")
                    continue
                new_src = stmts[0].split()[1]
                if m.group(2) != new_src:
                    edits.append(
                        (node.lineno - 1, node.lineno - 1, [first[: m.start(2)] + new_src + first[m.end(2) :]])
                    )
                continue
            indent = re.match(r"\s*", lines[node.lineno - 1]).group(0)
            tail = lines[node.end_lineno - 1][node.end_col_offset :]
            if node.col_offset != len(indent) or tail.strip() and not tail.strip().startswith("#"):
                problems.append(f"line {node.lineno}: import shares its line with other code: {original.strip()}")
                continue
            edits.append((node.lineno - 1, node.end_lineno - 1, [indent + s + "\n" for s in stmts]))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "bcfrepl.selection" and a.asname:
                    aliases[a.asname] = node
                if a.name in mods:
                    first = lines[node.lineno - 1]
                    new = re.sub(rf"(?<![\w.]){re.escape(a.name)}(?![\w])", mods[a.name], first, count=1)
                    if new != first:
                        edits.append((node.lineno - 1, node.lineno - 1, [new]))
                    else:
                        problems.append(f"line {node.lineno}: could not rewrite import of {a.name}")
    # bcfrepl.selection bound to a local name: ALIAS.NAME of a re-export -> SUBMODULE.NAME
    attr_edits: dict[int, list[tuple[int, int, str]]] = {}
    needed: dict[str, str] = {}  # local name of the submodule -> its module
    if aliases and exports:
        stored = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        stored |= {a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in [*n.args, *n.kwonlyargs]}
        stored |= {
            (a.asname or a.name).split(".")[0]
            for n in ast.walk(tree)
            if isinstance(n, ast.Import | ast.ImportFrom)
            for a in n.names
        }
        bound = {}  # local name -> the module it stands for (from PKG import MODULE [as NAME])
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom):
                b = resolve(n.level, n.module, old_mod, is_pkg) if n.level else n.module
                for a in n.names:
                    if f"{b}.{a.name}" in known and f"{b}.{a.name}" != "bcfrepl.selection":
                        if not (b == "bcfrepl.selection" and a.name in exports):
                            bound[a.asname or a.name] = f"{b}.{a.name}"
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr in exports
                and node.attr not in KEPT_EXPORTS
                and node.lineno == node.end_lineno
            ):
                src = exports[node.attr]
                short = src.rsplit(".", 1)[1]
                if src in bound.values():  # the file imports that module already
                    local = next(k for k, v in bound.items() if v == src)
                else:
                    local = short if short not in stored else f"selection_{short}"
                    needed[local] = src
                attr_edits.setdefault(node.value.lineno - 1, []).append(
                    (node.value.col_offset, node.value.end_col_offset, local)
                )
    for i, spans in attr_edits.items():
        line = lines[i].encode()
        for start, end, local in sorted(spans, reverse=True):
            line = line[:start] + local.encode() + line[end:]
        edits.append((i, i, [line.decode()]))
    if needed:
        # the submodules' imports, after the alias's own import line
        node = next(iter(aliases.values()))
        indent = re.match(r"\s*", lines[node.lineno - 1]).group(0)
        by_mod: dict[str, list[str]] = {}
        for local, src in sorted(needed.items()):
            pkg, short = src.rsplit(".", 1)
            by_mod.setdefault(pkg, []).append(short if local == short else f"{short} as {local}")
        extra = [f"{indent}from {pkg} import {', '.join(names)}\n" for pkg, names in by_mod.items()]
        edits.append((node.end_lineno - 1, node.end_lineno - 1, None, extra))
    if not edits:
        return text, problems
    out = list(lines)
    for e in sorted(edits, key=lambda e: e[0], reverse=True):
        if len(e) == 4:  # insertion after line e[0]
            out[e[0] + 1 : e[0] + 1] = e[3]
        else:
            out[e[0] : e[1] + 1] = e[2]
    return "".join(out), problems


# ---------------------------------------------------------------- text


def text_rules(moves: dict[Path, Path], mods: dict[str, str], exports: dict[str, str]):
    """(compiled regex, replacement) for dotted names and paths of moved files, longest first."""
    rules = []
    for old, new in sorted(mods.items(), key=lambda kv: -len(kv[0])):
        rules.append((re.compile(rf"(?<![\w.]){re.escape(old)}(?![\w(])"), new))
        # ``from PACKAGE import MODULE`` written in prose or a shell line (docs, README)
        (op, on), (np_, nn) = old.rsplit(".", 1), new.rsplit(".", 1)
        if on == nn and op != np_:
            rules.append(
                (re.compile(rf"\bfrom {re.escape(op)} import {re.escape(on)}\b(?!\s*,)"), f"from {np_} import {nn}")
            )
    for old, new in sorted(moves.items(), key=lambda kv: -len(str(kv[0]))):
        o, n = old.as_posix(), new.as_posix()
        rules.append((re.compile(rf"(?<![\w/.-]){re.escape(o)}(?![\w])"), n))
        # the same path without its top folder where the folder is implied (bcfrepl/fluid/study.py
        # written fluid/study.py): only for bcfrepl/
        if o.startswith("bcfrepl/"):
            rules.append((re.compile(rf"(?<![\w/.-]){re.escape(o[len('bcfrepl/') :])}(?![\w])"), n[len("bcfrepl/") :]))
        # pathlib joins: "hardware" / "EMULATED.toml"
        parts_o, parts_n = old.parts, new.parts
        pat = r"\s*/\s*".join(rf"(['\"]){re.escape(p)}\{i + 1}" for i, p in enumerate(parts_o))
        rules.append((re.compile(pat), " / ".join(f'"{p}"' for p in parts_n)))
    for name, src in sorted(exports.items(), key=lambda kv: -len(kv[0])):
        if name in KEPT_EXPORTS or (ROOT / "bcfrepl" / "selection" / f"{name}.py").exists():
            continue  # a submodule's name (``search``) is the module in text
        rules.append((re.compile(rf"(?<![\w.])bcfrepl\.selection\.{re.escape(name)}(?![\w])"), f"{src}.{name}"))
    return rules


def text_files() -> list[Path]:
    out = []
    for r in ROOTS:
        p = ROOT / r
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            for f in sorted(p.rglob("*")):
                if f.is_file() and not SKIP_DIRS & set(f.relative_to(ROOT).parts) and f.suffix in TEXT_SUFFIXES:
                    if f.resolve() != SELF and not f.name.endswith(".ipynb"):
                        out.append(f)
    return out


# ---------------------------------------------------------------- targeted edits


def edit(path: Path, fn, rep: Report, what: str) -> None:
    if not path.exists():
        rep.by_hand(f"{path.relative_to(ROOT)} missing: {what} not done")
        return
    text = path.read_text()
    new = fn(text)
    if new is None:
        rep.by_hand(f"{path.relative_to(ROOT)}: {what}: the expected lines were not found; do it by hand")
    elif new != text:
        if not rep.dry:
            path.write_text(new)
        if path.suffix == ".py":
            rep.changed_py.add(path)
        rep.did(f"edit {path.relative_to(ROOT)}: {what}")


def _make_rig(text: str) -> str | None:
    if "from .registry import" in text:
        return text
    pat = re.compile(
        r"^    if backend == \"hardware\":\n(?:(?:        .*|)\n)*?"
        r"        except [\w.]+ as e:\n            raise UsageError\(f\"--config: \{e\}\"\) from None\n",
        re.M,
    )
    new, n = pat.subn(lambda m: MAKE_RIG_BRANCH, text, count=1)
    return new if n else None


def _rig_cli(text: str) -> str | None:
    names = set(re.findall(r"_hardware\(\"(\w+)\"\)", text)) | set(re.findall(r"_hardware\(\)\.(\w+)", text))
    text = re.sub(r"_hardware\(\"(\w+)\"\)", r"_hardware().\1", text)
    side = {**{n: "robot" for n in ROBOT}, **{n: "laptop" for n in LAPTOP}}
    if not all(n in side for n in names):
        return None
    imports = "\n".join(
        f"        from hardware.{s} import {', '.join(sorted(n for n in names if side[n] == s))}"
        for s in ("laptop", "robot")
        if any(side[n] == s for n in names)
    )
    body = CLI_HARDWARE.format(imports=imports, names=", ".join(f"{n}={n}" for n in sorted(names)))
    pat = re.compile(r"^def _hardware\(.*?(?=^\S)", re.M | re.S)
    if not pat.search(text):
        return None
    text = pat.sub(lambda m: body + "\n\n", text, count=1)
    mark = "        _hardware()  # registers the rig's hardware backend (hardware.laptop)\n"
    if mark not in text:
        text, n = re.subn(
            r"^(def cmd_run\(args\)(?: -> int)?:\n(?:    \"\"\"[\s\S]*?\"\"\"\n)?)",
            lambda m: m.group(1) + '    if args.backend == "hardware":\n' + mark,
            text,
            count=1,
            flags=re.M,
        )
        if not n:
            return None
    return text


def _selection_init(text: str) -> str | None:
    tree = ast.parse(text)
    if any(isinstance(n, ast.FunctionDef) and n.name == "__getattr__" for n in tree.body):
        return text
    doc = tree.body[0] if tree.body and isinstance(tree.body[0], ast.Expr) else None
    if doc is None or not isinstance(doc.value, ast.Constant):
        return None
    rest = tree.body[1:]
    if any(not isinstance(n, ast.ImportFrom | ast.Assign) for n in rest):
        return None  # something beyond re-exports: leave it to a person
    head = "".join(text.splitlines(keepends=True)[: doc.end_lineno])
    return head + "\n" + SELECTION_INIT_BODY


def _ruff() -> str | None:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    return ruff if Path(ruff).exists() else None


def _formatted(code: str) -> str:
    """``code`` as ruff formats it (so that a second run finds the block it wrote unchanged)."""
    ruff = _ruff()
    if ruff is None:
        return code
    r = subprocess.run(
        [ruff, "format", "-q", "--stdin-filename", "tests/x.py", "-"],
        input=code,
        text=True,
        capture_output=True,
        cwd=ROOT,
    )
    return r.stdout if r.returncode == 0 else code


def _architecture(text: str) -> str | None:
    text = re.sub(
        r"^ROBOT_SIDE = \(\n(?:    \"hardware\.[\w.]+\",\n)+\)\n",
        "ROBOT_SIDE = tuple(\n"
        '    sorted(f"hardware.robot.{p.stem}" for p in (ROOT / "hardware" / "robot").glob("*.py") '
        'if p.stem != "__init__")\n)\n',
        text,
        count=1,
        flags=re.M,
    )
    text = text.replace(
        "#: the modules that run on the robot's Raspberry Pi (hardware/README.md): no simulation, no torch",
        "#: the modules that run on the robot's Raspberry Pi (the folder hardware/robot/): no simulation, no torch",
    )
    text = text.replace(
        "statement: bcfrepl.cli's plugin loading is not counted, and needs no exception).",
        "statement: the package-level contract below counts the declared ones, DYNAMIC_EDGES).",
    )
    if not re.search(r"^import re$", text, re.M):
        text = text.replace("import ast\n", "import ast\nimport re\n", 1)
    block = BEGIN + "\n" + _formatted(LAYERS_BLOCK) + END + "\n"
    if BEGIN in text and END in text:
        i, j = text.index(BEGIN), text.index(END) + len(END) + 1
        return text[:i] + block + text[j:]
    main = text.find('\nif __name__ == "__main__":')
    if main >= 0:
        return text[:main] + "\n\n" + block + text[main:]
    return text.rstrip("\n") + "\n\n\n" + block


def _pyproject(text: str) -> str | None:
    if '"hardware.robot"' in text:
        return text
    new, n = re.subn(
        r'^hardware = \["\*\.toml", "\*\.service"\]\n',
        '"hardware.robot" = ["*.toml", "*.service"]\n"hardware.laptop" = ["*.toml"]\n',
        text,
        flags=re.M,
    )
    return new if n else None


_USES_HW = re.compile(r"make_rig\(\s*\"hardware\"|backend\s*=\s*\"hardware\"")


def _import_laptop(text: str) -> str | None:
    if not _USES_HW.search(text) or re.search(r"^\s*(import hardware\.laptop|from hardware\.laptop)", text, re.M):
        return text
    tree = ast.parse(text)
    firsts = [n for n in tree.body if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("bcfrepl")]
    if not firsts:
        return None
    lines = text.splitlines(keepends=True)
    at = firsts[0].end_lineno
    lines[at:at] = ["import hardware.laptop  # noqa: F401  (registers the rig's hardware backend)\n"]
    return "".join(lines)


def _docstrings(text: str) -> str:
    """Sentences of package docstrings that describe the old layout."""
    subs = [
        (
            r"never torch\. The physical backend, the sibling\s+package ``hardware``, is loaded by ``importlib`` "
            r"in trials and cli only\.",
            "never torch.\nThe physical backend registers itself in :mod:`~bcfrepl.rig.registry` (``hardware.laptop``\n"
            "does, when imported); the command line imports it, nothing else here names the hardware package.",
        ),
        (
            r"package ``hardware`` \(the rig's drivers and robot daemon\) is reached only through ``importlib``\.",
            "package ``hardware`` (the rig's robot side and laptop side) is imported by the rig's command line only.",
        ),
        (
            r"\s*:mod:`bcfrepl\.(?:fluid|speed_limits)\.diagnostics` measures,[\s\S]*?factor study of notebook 07\.",
            " The studies that use it\n(the speed diagnostics, the factor study, the plugin's benchmark) are "
            ":mod:`bcfrepl.speed_limits`.",
        ),
        (
            r";\s*diagnostics params, analysis and model; the study\s+gaits, paper, paths and params, and inside its "
            r"functions model, sim, analysis, replication and\s+selection; the benchmark cpg, model and params\.",
            ".",
        ),
        (r",\s*:mod:`~bcfrepl\.(?:logs|rig)\.bench` \(``make bench``\)\.", "."),
        (
            r",\s*but for the benchmark, which also runs the rig's\s+\(:func:`bcfrepl\.rig\.trials\.bench`, imported "
            r"inside its function\)\.",
            "\n(the writer's benchmark runs beside the twin's, :mod:`bcfrepl.rig.bench`).",
        ),
        # a hint in a message: the package's name imported from its submodule
        (
            r"from bcfrepl import selection; selection\.(\w+)\(",
            lambda m: f"from {_EXPORTS.get(m.group(1), 'bcfrepl.selection')} import {m.group(1)}; {m.group(1)}(",
        ),
        # lines the longer names would push past the line length
        (r"(# generated by hardware\.laptop\.emulators\.EmulatedSite: the laptop side), pointing at", r"\1, at"),
        (
            r'(""\"``python -m hardware\.laptop\.emulators --dir D``: host an EmulatedSite until SIGTERM;) '
            r'(prints ``SITE <rig\.toml>``\.""\")',
            r"\1\n    \2",
        ),
        (
            r'"(import sys, hardware\.robot\.robotd as r, hardware\.robot\.rig_calibration; )(r\.RobotCPG)',
            r'"\1"\n        "\2',
        ),
        # a notebook's parameter line that the longer path would push past the line length
        (r"(hardware_config = \"\"  # )the rig TOML; (empty: hardware/laptop/EMULATED\.toml)", r"\1rig TOML; \2"),
    ]
    for pat, rep in subs:
        text = re.sub(pat, rep, text)
    return text


README_LINES = (
    # (a regex matching a line of the README's architecture sketch before or after, its new text)
    (
        r"^  fluid/ analysis/ .*$",
        "  fluid/ analysis/  fluid models beside MuJoCo's (a C plugin, below the model); "
        "kinematics (Midline -> wavelengths ...), energetics",
    ),
    (
        r"^  selection/ .*$",
        "  selection/ speed_limits/  the model-selection study (design, fluid_fit, search: NSGA-II + CMA-ES, checks, "
        "power, study, docs, cli); what limits the speed (diagnostics, the factor study, the plugin's benchmark)",
    ),
    (
        r"^  logs/ rig/ video/ .*$",
        "  logs/ rig/ video/   MCAP trial logs; the rig (devices, twin, trials, fit, bench; a physical backend "
        "registers in rig/registry.py); overhead footage (generators, tracking)",
    ),
    (
        r"^hardware/ .*\n(?:            laptop side: .*\n)?",
        "hardware/robot/   the Pi, numpy only: robotd (`bcfrepl-robotd`, `python -m hardware.robot`), servos, sensors, "
        "protocol, clock, keys, config, fakes, rig_calibration; robotd.example.toml, the systemd unit\n"
        "hardware/laptop/  backends (registers the rig's hardware backend on import), natnet, emulators, measurements; "
        "EMULATED.toml, rig.example.toml\n",
    ),
)
README_RULES = (
    "`tests/test_architecture.py` holds the rules: no import\ncircles (function-local imports counted), torch only "
    "under `rl/`, the robot side of\n`hardware/` reaching neither MuJoCo nor torch, one CLI module per package.",
    "`tests/test_architecture.py` holds the rules: packages on floors (`FLOORS`)\n"
    "import only their floor or below (the rig above the studies: its fit reads the selection's families), "
    "`importlib`\nloads counted; no circles; torch only under `rl/`; `hardware/robot/` free of MuJoCo and torch; "
    "one CLI per package.",
)


def _readme(text: str) -> str | None:
    i = text.find("## Architecture")
    j = text.find("```", text.find("```", i) + 3) if i >= 0 else -1
    if i < 0 or j < 0:
        return None
    sketch = text[i:j]
    for pat, new in README_LINES:
        sketch = re.sub(pat, lambda m, new=new: new, sketch, count=1, flags=re.M)
    text = text[:i] + sketch + text[j:]
    return text.replace(*README_RULES) if README_RULES[1] not in text else text


def _hardware_readme(text: str) -> str:
    """The file table of hardware/README.md names each file in its folder."""
    side = {**{f"{n}.py": "robot" for n in ROBOT}, **{f"{n}.py": "laptop" for n in LAPTOP}, **HARDWARE_DATA}
    out = []
    for line in text.splitlines(keepends=True):
        if line.startswith("| `"):
            cell, sep, rest = line[2:].partition(" |")
            cell = re.sub(
                r"`([\w.-]+)`",
                lambda m: f"`{side[m.group(1)]}/{m.group(1)}`" if m.group(1) in side else m.group(0),
                cell,
            )
            line = "| " + cell + sep + rest
        out.append(line)
    return "".join(out)


def _moved_file_text(text: str, old: Path, new: Path) -> str:
    """Paths computed from ``__file__`` in a file moved one folder deeper."""
    depth = len(new.parts) - len(old.parts)
    if depth != 1:
        return text
    text = re.sub(
        r"Path\(__file__\)\.resolve\(\)\.parents\[(\d)\]",
        lambda m: f"Path(__file__).resolve().parents[{int(m.group(1)) + 1}]",
        text,
    )
    text = re.sub(
        r"Path\(__file__\)\.resolve\(\)\.parent\.parent(?![\w.])", "Path(__file__).resolve().parents[2]", text
    )

    def sibling(m):
        name = m.group(2)
        stays = (ROOT / old.parent / name).exists() and not (ROOT / new.parent / name).exists()
        moving = HARDWARE_DATA.get(name) == new.parent.name or (ROOT / new.parent / name).exists()
        return (
            f"Path(__file__).resolve().parents[1] / {m.group(1)}{name}{m.group(1)}"
            if stays and not moving
            else m.group(0)
        )

    return re.sub(r"Path\(__file__\)\.resolve\(\)\.parent / ([\"'])([\w.-]+)\1", sibling, text)


# ---------------------------------------------------------------- the run


def git_mv(old: Path, new: Path, rep: Report) -> None:
    rep.did(f"git mv {old} {new}")
    if rep.dry:
        return
    (ROOT / new).parent.mkdir(parents=True, exist_ok=True)
    tracked = (
        subprocess.run(["git", "ls-files", "--error-unmatch", str(old)], cwd=ROOT, capture_output=True).returncode == 0
    )
    if tracked:
        subprocess.run(["git", "mv", str(old), str(new)], cwd=ROOT, check=True)
    else:
        shutil.move(ROOT / old, ROOT / new)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dry-run", action="store_true", help="print what would change, touch nothing")
    ap.add_argument("--no-format", action="store_true", help="skip ruff (isort fix + format) on the changed files")
    ap.add_argument("--graph", action="store_true", help="print the package graph (tests/test_architecture.py) only")
    args = ap.parse_args(argv)
    if not (ROOT / "bcfrepl").is_dir() or not (ROOT / "hardware").exists():
        print("restructure: run from the repository's root (bcfrepl/ and hardware/ not found here)", file=sys.stderr)
        return 2
    if args.graph:
        return subprocess.run([sys.executable, "tests/test_architecture.py"], cwd=ROOT).returncode
    rep = Report(args.dry_run)
    moves = plan_moves(rep)
    settled = {o: n for o, n in settled_moves().items() if o not in moves}
    mods = module_map(moves) | {module_of(o): module_of(n) for o, n in settled.items() if o.suffix == ".py"}
    exports = selection_exports()
    _EXPORTS.update(exports)
    known = _all_modules()
    new_of = {ROOT / o: ROOT / n for o, n in moves.items()}

    # 1 + 2: imports of every Python file, rewritten where it will live, then the moves
    for top in ("bcfrepl", "hardware", "notebooks", "scripts", "tests"):
        for p in sorted((ROOT / top).rglob("*.py")):
            if SKIP_DIRS & set(p.relative_to(ROOT).parts) or p.resolve() == SELF:
                continue
            q = new_of.get(p)
            if q is None:
                q = next((new_of[d] / p.relative_to(d) for d in new_of if d in p.parents), p)
            rel_p, rel_q = p.relative_to(ROOT), q.relative_to(ROOT)
            in_pkg = rel_p.parts[0] in ("bcfrepl", "hardware")
            old_mod = module_of(rel_p) if in_pkg else "__main__"
            new_mod = module_of(rel_q) if in_pkg else "__main__"
            text = p.read_text()
            new, problems = rewrite_imports(text, old_mod, new_mod, p.name == "__init__.py", mods, exports, known)
            if p != q:
                new = _moved_file_text(new, rel_p, rel_q)
            for prob in problems:
                rep.by_hand(f"{rel_p}: {prob}")
            if new != text:
                rep.did(f"rewrite imports in {rel_p}")
                if not rep.dry:
                    p.write_text(new)
                rep.changed_py.add(q)
    for path, text in INIT_TEXT.items():
        target = ROOT / path
        if not target.exists() and (path != "hardware/__init__.py" or moves):
            rep.did(f"create {path}")
            if not rep.dry:
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(text)
            rep.changed_py.add(target)
    if (
        moves
        and (ROOT / "hardware" / "__init__.py").exists()
        and "hardware.robot" not in (ROOT / "hardware" / "__init__.py").read_text()
    ):
        rep.did("rewrite hardware/__init__.py (the two sides)")
        if not rep.dry:
            (ROOT / "hardware" / "__init__.py").write_text(INIT_TEXT["hardware/__init__.py"])
    for old, new in moves.items():
        git_mv(old, new, rep)
    if not rep.dry:
        subprocess.run(["git", "add", "--", *INIT_TEXT], cwd=ROOT, capture_output=True)

    # 3: dotted names and paths in text
    rules = text_rules(moves | settled, mods, exports)
    for f in text_files() if not rep.dry else []:
        try:
            text = f.read_text()
        except UnicodeDecodeError:
            continue
        new = text
        for rx, sub in rules:
            new = rx.sub(lambda m, sub=sub: sub, new)
        if f.suffix == ".py":
            new = _docstrings(new)
        if new != text:
            f.write_text(new)
            rep.did(f"rewrite names/paths in {f.relative_to(ROOT)}")
            if f.suffix == ".py":
                rep.changed_py.add(f)

    # 4: targeted edits
    edit(ROOT / "bcfrepl/rig/trials.py", _make_rig, rep, "the hardware backend through bcfrepl.rig.registry")
    edit(ROOT / "bcfrepl/rig/cli.py", _rig_cli, rep, "hardware modules imported statically (no importlib)")
    edit(ROOT / "bcfrepl/selection/__init__.py", _selection_init, rep, "exports its run and its rule only")
    edit(ROOT / "tests/test_architecture.py", _architecture, rep, "the package-level layers contract")
    edit(ROOT / "pyproject.toml", _pyproject, rep, "package data of hardware/robot and hardware/laptop")
    edit(ROOT / "README.md", _readme, rep, "the architecture sketch: the new folders and the floors")
    edit(ROOT / "hardware/README.md", _hardware_readme, rep, "the file table names each file's folder")
    for top in ("tests", "notebooks"):
        for p in sorted((ROOT / top).glob("*.py")):
            edit(p, _import_laptop, rep, "imports hardware.laptop (registers the hardware backend)")

    # 5: ruff on what changed
    changed = sorted(str(p.relative_to(ROOT)) for p in rep.changed_py if p.exists())
    if changed and not rep.dry and not args.no_format:
        ruff = _ruff()
        if ruff:
            subprocess.run([ruff, "check", "-q", "--fix", "--select", "I001,F401", *changed], cwd=ROOT)
            subprocess.run([ruff, "format", "-q", *changed], cwd=ROOT)
            long = subprocess.run(
                [ruff, "check", "-q", "--select", "E501", "--output-format", "concise", *changed],
                cwd=ROOT,
                capture_output=True,
                text=True,
            ).stdout
            for line in long.splitlines():
                if "E501" in line:
                    rep.by_hand(f"a line the longer names pushed past the line length (wrap it): {line}")
        else:
            rep.by_hand("ruff not found: run `ruff check --fix --select I001 . && ruff format .`")

    # what is left for a person
    left = []
    if exports:
        pat = re.compile(
            r"(?<![\w.])selection\.(" + "|".join(re.escape(n) for n in exports if n not in KEPT_EXPORTS) + r")\b"
        )
        for f in text_files():
            if f.suffix == ".py":
                for i, line in enumerate(f.read_text().splitlines(), 1):
                    if pat.search(line) and not re.search(r"bcfrepl\.selection\.\w+\.", line):
                        left.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:100]}")
    for x in left:
        rep.by_hand(f"a name of bcfrepl.selection through the package (string or unbound alias): {x}")
    if not rep.lines:
        print("restructure: nothing to do (already restructured)")
    else:
        print(f"restructure: {len(rep.lines)} changes" + (" (dry run)" if rep.dry else ""))
    if rep.manual:
        print("\nby hand:")
        for m in rep.manual:
            print("  -", m)
    return 0


if __name__ == "__main__":
    sys.exit(main())

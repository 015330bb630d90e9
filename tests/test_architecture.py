"""The shape of the house: no import circles among modules, the packages on their floors, torch
only in the RL package, a robot side free of simulation, one CLI module per package.

The import graph is grimp's (the library behind import-linter): every ``import`` statement of
every module, function-local ones included. ``importlib.import_module`` is no import statement:
each such call is declared with what it loads (:data:`DYNAMIC_EDGES`), and the package-level
contract (the floors, :data:`FLOORS`) counts those edges too.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = ("bcfrepl", "hardware")
#: third-party packages that only bcfrepl.rl (the TRPO loop and its baselines) may import
TORCH = ("torch", "torchrl", "tensordict")
#: the modules that run on the robot's Raspberry Pi (the folder hardware/robot/): no simulation, no torch
ROBOT_SIDE = tuple(
    sorted(f"hardware.robot.{p.stem}" for p in (ROOT / "hardware" / "robot").glob("*.py") if p.stem != "__init__")
)
SIMULATION = ("mujoco", "dm_control", *TORCH)


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph(*PROJECT, include_external_packages=True)


def _ours(graph) -> list[str]:
    return sorted(m for m in graph.modules if m.split(".")[0] in PROJECT)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (or a module importing itself):
    Tarjan's algorithm, iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1 or v in edges[v]:
                    out.append(sorted(comp))
    return out


def test_the_cycle_finder_finds_a_planted_circle():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}, "f": set()}
    assert sorted(_cycles(edges)) == [["a", "b", "c"], ["e"]]


def test_no_import_circles_among_the_projects_modules(graph):
    ours = _ours(graph)
    edges = {m: {d for d in graph.find_modules_directly_imported_by(m) if d.split(".")[0] in PROJECT} for m in ours}
    circles = _cycles(edges)
    assert not circles, "import circles (every import counted, function-local ones too):\n" + "\n".join(
        " <-> ".join(c) for c in circles
    )


def test_torch_is_imported_only_under_bcfrepl_rl(graph):
    bad = {
        m: sorted(d for d in graph.find_modules_directly_imported_by(m) if d.split(".")[0] in TORCH)
        for m in _ours(graph)
        if not (m == "bcfrepl.rl" or m.startswith("bcfrepl.rl."))
    }
    assert not {m: d for m, d in bad.items() if d}


@pytest.mark.parametrize("module", ROBOT_SIDE)
def test_the_robot_side_imports_no_simulation_and_no_torch(graph, module):
    reached = graph.find_upstream_modules(module)
    bad = sorted(m for m in reached if m.split(".")[0] in SIMULATION)
    chains = [graph.find_shortest_chain(module, b) for b in bad if "." not in b]
    assert not bad, f"{module} reaches {bad}: " + "; ".join(" -> ".join(c) for c in chains if c)


def test_one_cli_module_per_package():
    """A package's command line lives in its ``cli.py`` (bcfrepl/cli.py for the top level)."""
    stray = sorted(str(p.relative_to(ROOT)) for d in PROJECT for p in (ROOT / d).rglob("*_cli.py"))
    stray += sorted(
        str(p.relative_to(ROOT)) for d in PROJECT for p in (ROOT / d).rglob("cli_*.py") if p.stem != "cli_args"
    )
    assert not stray


#: openings that only say "this is a module" (a template, not what the module is for)
TEMPLATE_OPENING = re.compile(
    r"^(this |the )?(module|file|package|script|helpers?|utilities|utils|code)\b|todo|fixme|xxx|placeholder|lorem", re.I
)


def test_every_module_says_what_it_is_for_in_its_first_lines():
    """Each module's docstring opens with a sentence of its own: at least five words, a full stop
    or colon ending it within its first paragraph, not a template opening ("This module ...",
    "Helpers."), and no other module opening with the same sentence."""
    bad, openings = [], {}
    for d in PROJECT:
        for p in sorted((ROOT / d).rglob("*.py")):
            if p.name == "__main__.py":
                continue
            rel = str(p.relative_to(ROOT))
            doc = ast.get_docstring(ast.parse(p.read_text()))
            first = " ".join((doc or "").split("\n\n")[0].split())
            sentence = re.split(r"(?<=\.)\s", first)[0]
            if not doc:
                bad.append(f"{rel}: no docstring")
            elif len(sentence.split()) < 5 or not re.search(r"[.:]$", sentence):
                bad.append(f"{rel}: first sentence too short or unfinished: {sentence!r}")
            elif TEMPLATE_OPENING.search(sentence):
                bad.append(f"{rel}: a template opening: {sentence!r}")
            openings.setdefault(sentence.lower(), []).append(rel)
    bad += [f"{', '.join(fs)}: the same opening {s!r}" for s, fs in openings.items() if len(fs) > 1]
    assert not bad, "modules whose first lines do not say what they are for:\n" + "\n".join(bad)


# ---- package layers ----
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
    (
        "base",
        "bcfrepl",
        "bcfrepl.params",
        "bcfrepl.paper",
        "bcfrepl.claims",
        "bcfrepl.cpg",
        "bcfrepl.native",
        "bcfrepl.analysis",
        "bcfrepl.logs",
        "bcfrepl.cache",
        "bcfrepl.blocks",
        "bcfrepl.provenance",
        "bcfrepl.report",
        "bcfrepl.paths",
        "bcfrepl.errors",
        "bcfrepl.cli_args",
    ),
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
_LOADS = re.compile(r"importlib\.import_module\(|spec_from_file_location\(|__import__\(")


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
    assert not up, "imports pointing up:\n" + "\n".join(up)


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
        named = set(re.findall(r"[\"'](bcfrepl(?:\.\w+)+|hardware(?:\.\w+)+)[\"']", text))
        loads = sorted(n for n in named if n.rsplit(".", 1)[-1] in ("bench", "cli"))
        undeclared = [n for n in loads if (loader, n) not in declared]
        assert not undeclared, f"{loader} loads modules not in DYNAMIC_EDGES: {undeclared}"
    for _, b, _ in DYNAMIC_EDGES:
        assert (ROOT / (b.replace(".", "/") + ".py")).exists() or (ROOT / b.replace(".", "/")).is_dir(), b


def test_the_hardware_backend_registers_itself_with_the_rig():
    """bcfrepl.rig names no hardware module; hardware.laptop, declared as the entry point of the
    backend in pyproject.toml, is loaded on the first lookup and registers the backend: a fresh
    interpreter that never imported it finds the backend."""
    import subprocess
    import sys

    probe = (
        "import sys; from bcfrepl.rig import registry; assert 'hardware.laptop' not in sys.modules; "
        "e = registry.lookup('hardware'); print(e.provider if e else None); "
        "print(registry.lookup('no-such-backend'), registry.missing('no-such-backend'))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    found, unknown = out.splitlines()
    assert found == "hardware.laptop"
    assert unknown.startswith("None no 'no-such-backend' backend") and "bcfrepl.rig_backends" in unknown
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
# ---- end of package layers ----

"""The shape of the house: no import circles among modules, the packages on their floors, torch
only in the RL package, a robot side free of simulation, one CLI module per package.

The import graph is grimp's (the library behind import-linter): every ``import`` statement of
every module, function-local ones included. ``importlib.import_module`` is no import statement:
each such call is declared in :data:`DYNAMIC_IMPORTS` with what it loads, and the package-level
contract (:data:`FLOORS`) counts those edges too. Today's breaches of that contract are listed
(:data:`KNOWN_UPWARD`, :data:`KNOWN_CIRCLES`); any other fails, and so does a listed one once gone.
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
#: the modules that run on the robot's Raspberry Pi (hardware/README.md): no simulation, no torch
ROBOT_SIDE = (
    "hardware.robotd",
    "hardware.protocol",
    "hardware.servos",
    "hardware.sensors",
    "hardware.clock",
    "hardware.keys",
    "hardware.config",
    "hardware.fakes",
    "hardware.rig_calibration",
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


# --- the packages' floors ------------------------------------------------------------------------
#: The floors of the house (/work/shared/DESIGN.md; README's architecture section), declared once.
#: A unit is a package of bcfrepl (``bcfrepl.rig``, every module under it folded in, its cli.py
#: and bench.py too) or a top-level module (``bcfrepl.sim``); hardware/ is two units, its robot
#: side (:data:`ROBOT_SIDE`) and the laptop side (the rest). A unit imports units on its own
#: floor or below, never above; no two units import each other, directly or round a circle.
FLOORS = {
    7: ("bcfrepl.cli", "bcfrepl.notebooks", "bcfrepl.bench"),  # command lines, the notebook runner, benchmarks
    6: ("bcfrepl.replication", "bcfrepl.selection", "bcfrepl.report"),  # studies: ours beside the paper's
    5: ("bcfrepl.rl", "bcfrepl.video", "bcfrepl.rig", "hardware.laptop"),  # training, footage, trials
    4: ("bcfrepl.gaits", "bcfrepl.tasks", "bcfrepl.mapping", "bcfrepl.render"),  # gaits -> metrics, tasks
    3: ("bcfrepl.sim",),  # the physics core
    2: ("bcfrepl.model", "bcfrepl.fluid"),  # MJCF from a parameter set; fluid forces
    1: (  # typed parameter sets, the paper's numbers, claims, the CPG, analysis, logs, utilities; the robot side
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
        "bcfrepl.errors",
        "bcfrepl.paths",
        "bcfrepl.cli_args",
        "hardware.robot",
    ),
}

#: Imports that are no import statement (``importlib.import_module``), declared here with what
#: they load: the contract counts them as edges like any other. A project module calling
#: importlib that is not declared here fails the test.
DYNAMIC_IMPORTS = {
    "bcfrepl.cli": (
        "bcfrepl.mapping.cli",
        "bcfrepl.logs.cli",
        "bcfrepl.rig.cli",
        "bcfrepl.video.cli",
        "bcfrepl.rl.cli",
    ),
    "bcfrepl.bench": ("bcfrepl.rl.bench", "bcfrepl.video.bench", "bcfrepl.logs.bench", "bcfrepl.fluid.bench"),
    "bcfrepl.rig.trials": ("hardware.backends", "hardware.config"),  # the hardware backend
    "bcfrepl.rig.cli": ("hardware.keys", "hardware.rig_calibration", "hardware.emulators"),  # via _hardware(NAME)
    "bcfrepl.video.bench": (),  # an earlier commit's bcfrepl/video read from git, loaded under another name
}

#: Today's breaches of the floors, each an edge (importer unit, imported unit) with the modules that
#: make it. The test fails on any edge not listed here, and on a listed one that is gone (then
#: remove it): the list only shrinks.
KNOWN_UPWARD = {
    ("bcfrepl.fluid", "bcfrepl.gaits"): "fluid.study (the fluid factor study, a study above the physics)",
    ("bcfrepl.fluid", "bcfrepl.sim"): "fluid.study",
    ("bcfrepl.fluid", "bcfrepl.replication"): "fluid.study",
    ("bcfrepl.fluid", "bcfrepl.selection"): "fluid.study -> selection.fluid_fit",
    ("bcfrepl.logs", "bcfrepl.rig"): "logs.bench -> rig.trials (the twin's benchmark)",
    ("bcfrepl.rig", "bcfrepl.selection"): "rig.cli and rig.fit -> selection (FAMILIES and the fit helpers)",
    ("hardware.laptop", "bcfrepl.selection"): "hardware.emulators -> selection (a family's parameters)",
}
#: Today's package circles, each a strongly connected group of units (every import counted:
#: function-local ones and DYNAMIC_IMPORTS).
KNOWN_CIRCLES = (
    # model -> fluid (the plugin), fluid.study -> gaits, replication, selection.fluid_fit, sim -> model
    ("bcfrepl.fluid", "bcfrepl.gaits", "bcfrepl.mapping", "bcfrepl.model", "bcfrepl.replication")
    + ("bcfrepl.selection", "bcfrepl.sim"),
    # logs.bench -> rig.trials; rig.trials loads hardware.backends by importlib, which imports rig.devices
    ("bcfrepl.logs", "bcfrepl.rig", "hardware.laptop"),
)


def _unit(module: str) -> str | None:
    parts = module.split(".")
    if module in PROJECT:
        return None
    if parts[0] == "hardware":
        return "hardware.robot" if module in ROBOT_SIDE else "hardware.laptop"
    return ".".join(parts[:2])


def _dynamic_import_calls() -> dict[str, set]:
    """Per project module, the string literals its importlib calls name ('?' for a computed name)."""
    out: dict[str, set] = {}
    for d in PROJECT:
        for p in sorted((ROOT / d).rglob("*.py")):
            mod = ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            for n in ast.walk(ast.parse(p.read_text())):
                if not isinstance(n, ast.Call):
                    continue
                name = n.func.attr if isinstance(n.func, ast.Attribute) else getattr(n.func, "id", "")
                if name in ("import_module", "__import__", "spec_from_file_location"):
                    arg = n.args[0] if n.args else None
                    lit = arg.value if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else "?"
                    out.setdefault(mod, set()).add(lit)
    return out


def _unit_edges(graph) -> dict[str, dict[str, list[str]]]:
    """unit -> unit -> the module edges behind it, import statements and DYNAMIC_IMPORTS."""
    pairs = [(m, d) for m in _ours(graph) for d in graph.find_modules_directly_imported_by(m)]
    pairs += [(m, d) for m, targets in DYNAMIC_IMPORTS.items() for d in targets]
    edges: dict[str, dict[str, list[str]]] = {}
    for m, d in pairs:
        u, v = _unit(m), _unit(d) if d.split(".")[0] in PROJECT else None
        if u is not None:
            edges.setdefault(u, {})
            if v is not None and v != u:
                edges[u].setdefault(v, []).append(f"{m} -> {d}")
    return edges


def test_every_unit_has_one_floor(graph):
    placed = [u for units in FLOORS.values() for u in units]
    assert len(placed) == len(set(placed)), "a unit on two floors"
    units = {_unit(m) for m in _ours(graph)} - {None}
    assert units == set(placed), (sorted(units - set(placed)), sorted(set(placed) - units))


def test_every_importlib_call_is_declared_and_loads_what_is_declared():
    from bcfrepl import bench, cli

    calls = _dynamic_import_calls()
    assert set(calls) == set(DYNAMIC_IMPORTS), sorted(set(calls) ^ set(DYNAMIC_IMPORTS))
    for mod, literals in calls.items():
        assert literals - {"?"} <= set(DYNAMIC_IMPORTS[mod]), (mod, literals)
    assert set(DYNAMIC_IMPORTS["bcfrepl.cli"]) == set(cli.PLUGINS)
    assert set(DYNAMIC_IMPORTS["bcfrepl.bench"]) == set(bench.PLUGINS)
    rig_cli = (ROOT / "bcfrepl" / "rig" / "cli.py").read_text()
    assert {f"hardware.{n}" for n in re.findall(r'_hardware\("(\w+)"\)', rig_cli)} == set(
        DYNAMIC_IMPORTS["bcfrepl.rig.cli"]
    )
    for targets in DYNAMIC_IMPORTS.values():
        for t in targets:
            assert (ROOT / Path(*t.split("."))).with_suffix(".py").is_file(), t


def test_the_packages_keep_their_floors(graph):
    floor = {u: f for f, units in FLOORS.items() for u in units}
    edges = _unit_edges(graph)
    upward = {
        (u, v): chains for u, vs in edges.items() for v, chains in vs.items() if floor.get(v, 0) > floor.get(u, 0)
    }
    new = {k: v for k, v in upward.items() if k not in KNOWN_UPWARD}
    gone = sorted(set(KNOWN_UPWARD) - set(upward))
    assert not new, "imports that point up a floor:\n" + "\n".join(f"{k}: {v}" for k, v in new.items())
    assert not gone, f"no longer breaches, remove from KNOWN_UPWARD: {gone}"


def test_the_package_circles_are_the_known_ones(graph):
    edges = {u: set(vs) for u, vs in _unit_edges(graph).items()}
    for vs in list(edges.values()):
        for v in vs:
            edges.setdefault(v, set())
    circles = {tuple(c) for c in _cycles(edges)}
    known = {tuple(sorted(c)) for c in KNOWN_CIRCLES}
    assert circles - known == set(), f"new package circles: {sorted(circles - known)}"
    assert known - circles == set(), f"circles that are gone, remove from KNOWN_CIRCLES: {sorted(known - circles)}"

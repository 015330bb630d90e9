"""The shape of the house: no import circles, torch only in the RL package, a robot side free of
simulation, one CLI module per package.

The import graph is grimp's (the library behind import-linter): every ``import`` statement of
every module, function-local ones included (``importlib.import_module`` is not an import
statement: bcfrepl.cli's plugin loading is not counted, and needs no exception).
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

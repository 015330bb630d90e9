"""bcfrepl.paper holds the paper's numbers once: each entry is documented, and no module, notebook or
script of the suite types a copy of them (an AST scan of numeric literals)."""

import ast
import re
from pathlib import Path

import pytest

from bcfrepl import paper, paths

#: files outside the replication's area that still type a copy, each with its owner's plan; the test
#: below fails once a file here no longer does (then drop it from the list)
KNOWN_COPIES: dict = {}


def _signatures() -> list[tuple]:
    """Groups of the paper's numbers whose appearance, in order, in a file's literals is a copy."""
    g = [tuple(d.values()) for d in (paper.FORCE_TARGETS_N, paper.SIM_TRACK_WAVELENGTH_CM)]
    g += [tuple(d.values()) for d in (paper.HW_TRACK_WAVELENGTH_CM, paper.HW_MEAN_COMBINED_FORCE_N)]
    g += [tuple(paper.TURN_MAX_DEG_S.values())]
    g += list(paper.SPEED_RANGE_CM_S.values())
    g += [tuple(v) for v in paper.TABLE1_COT_PRINTED.values()] + [tuple(v) for v in paper.TABLE1_COTU_PRINTED.values()]
    g += [paper.cot_J_per_m(x) for x in paper.GAITS] + [paper.cotu_J_per_rad(x) for x in paper.GAITS]
    return g


#: single numbers distinctive enough that a literal equal to one is a copy
_SINGLES = (
    paper.SIM_TRACK_WAVELENGTH_CM["anguilliform"],
    paper.SIM_TRACK_WAVELENGTH_CM["sub-carangiform"],
    paper.SPEED_RANGE_CM_S["sub-carangiform"][0],
    paper.HW_RATIO_ANG_SUB,
)


def _literals(path: Path) -> list[tuple[float, int]]:
    out = []

    class V(ast.NodeVisitor):
        def visit_Constant(self, n):
            if isinstance(n.value, (int, float)) and not isinstance(n.value, bool):
                out.append((float(n.value), n.lineno))

    V().visit(ast.parse(path.read_text()))
    return out


def _num(v: float) -> str:
    """A number as text may write it: 12.0 as 12 or 12.0, 4.2 as 4.2."""
    t = f"{v:g}".replace(".", r"\.")
    return rf"{t}(?:\.0)?" if float(v) == int(v) else t


_SEP = r"\s*(?:/|-|,|to|and)\s*"


def _text_copies(path: Path) -> list[str]:
    """Where the text of ``path`` (its strings, docstrings and comments: a notebook's markdown
    cells are comments) writes a group of the paper's numbers ("1.7 / 2.9 / 4.1 N", "30 - 45"),
    a distinctive single one, or a number it calls the paper's ("paper 0.5")."""
    edge, end = r"(?<![\w.-])", r"(?![\w-]|\.\d)"  # not part of a name, a version or a date
    pats = [re.compile(edge + _SEP.join(_num(v) for v in grp) + end) for grp in _signatures()]
    pats += [re.compile(edge + _num(v) + end) for v in _SINGLES]
    found = []
    for i, text in _prose(path):
        found += [f"line {i}: {m.group()!r}" for p in pats for m in p.finditer(text)]
    return found + _paper_says(path)


def _prose(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every comment and string literal of ``path`` (f-strings' text included)."""
    import io
    import tokenize

    out = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type in (tokenize.COMMENT, tokenize.STRING):
            out += [(tok.start[0] + k, ln) for k, ln in enumerate(tok.string.splitlines())]
    return out


#: "paper 0.5", "paper's 57 deg/s", "paper: 24.5": a number the text itself calls the paper's; "~0.4 N",
#: "~8 cm/s": an approximate number with a unit of the paper's quantities
_PAPER_SAYS = re.compile(
    r"paper(?:'s)?\W{1,3}(?:~\s*)?(\d+(?:\.\d+)?)|~\s*(\d+(?:\.\d+)?)\s*(?:N|cm/s|deg/s|cm|J/m|J/rad)(?![\w/])"
)


def _reported_values() -> set[float]:
    out: set[float] = set()

    def walk(v):
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, (tuple, list)):
            for x in v:
                walk(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.add(float(v))

    for n in paper.NUMBERS:
        if n.measured != "setting":
            walk(paper.value(n.name))
    return out


def _paper_says(path: Path) -> list[str]:
    """Numbers a string or comment of ``path`` calls the paper's and that are the paper's."""
    vals = _reported_values()
    found = []
    for i, line in _prose(path):
        for m in _PAPER_SAYS.finditer(line):
            v = m.group(1) or m.group(2)
            if float(v) in vals:
                found.append(f"line {i}: paper {v}")
    return found


def copies_in(path: Path) -> list[str]:
    """Where ``path`` types the paper's numbers: a signature group within a window of its literals
    (in order, other literals allowed between, as in ``[(0.7, 12.0), (1.6, 17.0)]``), or a single
    distinctive number."""
    lits = _literals(path)
    vals = [v for v, _ in lits]
    found = []
    for grp in _signatures():
        window = 2 * len(grp) - 1  # one other literal allowed between two of the group
        for i, v in enumerate(vals):
            if abs(v - grp[0]) > 1e-9:
                continue
            k, j = 1, i + 1
            while k < len(grp) and j < min(len(vals), i + window):
                if abs(vals[j] - grp[k]) <= 1e-9:
                    k += 1
                j += 1
            if k == len(grp):
                found.append(f"line {lits[i][1]}: {grp}")
    found += [f"line {ln}: {v}" for v, ln in lits if any(abs(v - s) <= 1e-9 for s in _SINGLES)]
    return found + _text_copies(path)


def _scanned() -> list[Path]:
    root = paths.ROOT
    files = (
        sorted(root.glob("bcfrepl/**/*.py"))
        + sorted(root.glob("notebooks/*.py"))  # every notebook, the hardware ones (hw_*) included
        + sorted(root.glob("scripts/*.py"))
        + sorted(root.glob("hardware/**/*.py"))
    )
    return [f for f in files if f.name != "paper.py"]


def test_every_reported_number_is_documented_and_exists():
    names = [n.name for n in paper.NUMBERS]
    assert len(names) == len(set(names))
    for n in paper.NUMBERS:
        assert n.where and n.unit and n.measured in ("sim", "hw", "setting"), n
        assert paper.value(n.name) is not None
    with pytest.raises(KeyError):
        paper.value("NOT_A_NUMBER")
    t = paper.numbers_table()
    assert len(t) == len(paper.NUMBERS) and "Table 1" in set(t["where"])


def test_table1_reading_gives_a_robots_power_and_the_claims_follow_it(monkeypatch):
    from bcfrepl import claims

    # CoT x speed is the input power: at the two frequencies the paper gives the sub-carangiform's
    # speed for, the x100 reading implies watts a four-servo robot draws, the x1 reading a fraction of one
    g = "sub-carangiform"
    for f, v_cm_s in zip(paper.SPEED_RANGE_FREQS_HZ[g], paper.SPEED_RANGE_CM_S[g]):
        printed = paper.TABLE1_COT_PRINTED[g][paper.FREQS_HZ.index(f)]
        assert 5.0 < printed * paper.TABLE1_SCALE * v_cm_s / 100 < 100.0
        assert printed * 1.0 * v_cm_s / 100 < 1.0
    # every Table 1 claim reads the printed cell through the reading, never a retyped number
    cells = [c for c in claims.CLAIMS if c.paper_name in ("TABLE1_COT_PRINTED", "TABLE1_COTU_PRINTED")]
    assert len(cells) == 2 * len(paper.GAITS) * len(paper.FREQS_HZ)
    before = {c.id: c.paper_value() for c in cells}
    monkeypatch.setattr(paper, "TABLE1_SCALE", 1.0)
    for c in cells:
        g, i = c.paper_key
        assert c.paper_value() == pytest.approx(paper.value(c.paper_name)[g][i]) == pytest.approx(before[c.id] / 100)


def test_the_scanner_finds_a_typed_copy(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("X = {'a': 1.8, 'b': 3.0, 'c': 4.2}\nY = [(0.7, 12.0), (1.6, 17.0)]\nZ = 24.5\n")
    found = copies_in(f)
    assert len(found) == 3, found
    f.write_text("figsize = (1.8, 3.0)\nlw = (0.5, 0.6, 0.7)\nx = (4.2, 12.0)\n")
    assert copies_in(f) == []
    # in prose: a comment, a docstring, an f-string's text, and a number the text calls the paper's
    f.write_text(
        '"""Targets 1.8 / 3.0 / 4.2 N."""\n# speeds 30 - 45 cm/s\nx = f"{y:.2f} (paper 0.5)"\n'
        'title = "dotted: paper\'s mean F_c (~1.7 / 2.9 / 4.1 N)"\n'
    )
    assert len(copies_in(f)) == 4, copies_in(f)
    f.write_text('label = "paper Fig. 4: mean Fx ~0.4 N"\n# the paper reports ~8 cm/s backward\n')
    assert len(copies_in(f)) == 2, copies_in(f)
    # a date, a version, a frame size and a paper number the code reads are not copies
    f.write_text('d = "2026-12-17"\nv = "v12.17"\ns = "1280x720, 30 fps; 45 cm"\nt = f"paper {P[\'x\']:g}"\n')
    assert copies_in(f) == [], copies_in(f)


def _unlisted_and_fixed(found: dict, known: dict) -> tuple[dict, list]:
    """(files with a copy not in ``known``, files in ``known`` with no copy left)."""
    bad = {k: v for k, v in found.items() if v and k not in known}
    return bad, [k for k in known if not found.get(k)]


def test_no_paper_number_is_typed_outside_bcfrepl_paper():
    files = _scanned()
    names = {f.relative_to(paths.ROOT).as_posix() for f in files}
    # every notebook (the hardware ones too) and the robot's side are scanned
    assert {"notebooks/hw_01_thrust.py", "notebooks/07_conclusions.py", "hardware/robot/robotd.py"} <= names
    found = {f.relative_to(paths.ROOT).as_posix(): copies_in(f) for f in files}
    bad, fixed = _unlisted_and_fixed(found, KNOWN_COPIES)
    assert not bad, f"import these from bcfrepl.paper: {bad}"
    assert not fixed, f"no copy left in {fixed}: remove them from KNOWN_COPIES"
    assert all(isinstance(v, str) and v for v in KNOWN_COPIES.values())  # each with its owner's plan


def test_the_known_copies_list_cannot_go_stale():
    bad, fixed = _unlisted_and_fixed(
        {"a.py": ["line 1: 24.5"], "b.py": [], "c.py": ["line 2"]}, {"b.py": "", "c.py": ""}
    )
    assert bad == {"a.py": ["line 1: 24.5"]} and fixed == ["b.py"]


#: the paper's numbers as prose writes them ("1.8 / 3.0 / 4.2 N"): a copy in a comment or a page
_PROSE = tuple(
    " / ".join(f"{v:g}" if float(v) != int(v) else f"{v:.{d}f}" for v in grp)
    for grp, d in (
        (tuple(paper.FORCE_TARGETS_N.values()), 1),
        (tuple(paper.SIM_TRACK_WAVELENGTH_CM.values()), 0),
        (tuple(paper.HW_TRACK_WAVELENGTH_CM.values()), 0),
        (tuple(paper.HW_MEAN_COMBINED_FORCE_N.values()), 1),
    )
)
#: the replication's own prose (its modules, numbered notebooks and pages), generated blocks aside
_PROSE_FILES = (
    "bcfrepl/replication.py",
    "bcfrepl/claims.py",
    *sorted(f"bcfrepl/selection/{p.name}" for p in (paths.ROOT / "bcfrepl" / "selection").glob("*.py")),
    *sorted(f"bcfrepl/report/{p.name}" for p in (paths.ROOT / "bcfrepl" / "report").glob("*.py")),
    "bcfrepl/speed_limits/study.py",
    "docs/model_selection.md",
    "docs/replication.md",
    "docs/physics.md",
)


def test_no_paper_number_is_typed_in_the_replications_prose():
    import re

    assert _PROSE[0] == "1.8 / 3.0 / 4.2" and _PROSE[1] == "12.2 / 24.5 / 38"
    files = [paths.ROOT / f for f in _PROSE_FILES] + sorted(paths.ROOT.glob("notebooks/*.py"))
    found = []
    for f in files:
        text = re.sub(r"<!-- BEGIN ([\w-]+) -->.*?<!-- END \1 -->", "", f.read_text(), flags=re.S)
        found += [f"{f.relative_to(paths.ROOT)}: {p}" for p in _PROSE if p in text]
    assert not found, found

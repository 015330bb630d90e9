"""Every notebook of the suite runs under papermill in the smoke profile (tiny budgets), and
keeps its wall-clock timings out of its result tables (``make verify`` compares those byte for
byte)."""

import os
import re

import pytest

from bcfrepl import notebooks, paths

SOURCES = notebooks.sources()
#: the notebooks whose smoke run is a long end-to-end check (TRPO training, the calibration's fits,
#: the replication study, the twin's fit against the emulated rig in real time): run by make test-all
#: (and by make figures in full); make test runs every other notebook
SLOW = {
    "01_bcf_locomotion",
    "03_1_trpo",
    "03_4_training",
    "04_calibration",
    "05_1_simulation_results",
    "hw_05_fit_twin",
}


def test_there_are_notebooks():
    assert any(s.stem.startswith("03_2") for s in SOURCES)
    assert SLOW <= {s.stem for s in SOURCES}  # a renamed notebook does not silently leave the slow set


@pytest.mark.parametrize(
    "src", [pytest.param(s, marks=pytest.mark.slow) if s.stem in SLOW else s for s in SOURCES], ids=lambda p: p.stem
)
def test_notebook_runs_in_smoke_profile(src, tmp_path, monkeypatch):
    monkeypatch.setenv("BCFREPL_FIGURES", str(tmp_path / "figures"))
    monkeypatch.setenv("BCFREPL_BUILD", str(tmp_path / "build"))  # leave build/ (make figures' copies) alone
    monkeypatch.setattr(paths, "BUILD", tmp_path / "build")
    rc = notebooks.run("smoke", only=[src.stem])
    assert rc == 0
    executed = paths.BUILD / f"{src.stem}.ipynb"
    assert executed.exists()
    import nbformat

    nb = nbformat.read(executed, as_version=4)
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"
    ]
    assert not errors
    # results under figures/, wall-clock timings under figures/timings/ only
    timing = re.compile(r"wall|reached at \(s\)|elapsed|seconds", re.I)
    figs = tmp_path / "figures"
    for f in sorted(figs.glob("*.csv")) + sorted(figs.glob("*.md")):
        head = f.read_text().splitlines()[0] if f.read_text().strip() else ""
        cols = [c.strip() for c in re.split(r"[,|]", head) if c.strip()]
        assert not [c for c in cols if timing.search(c)], f"{f.name} has timing columns {cols}"
    if src.stem == "03_1_trpo":
        assert (figs / "timings" / "sec5_1_trpo_training.csv").exists()


def _notebook_code(src):
    import ast

    import jupytext

    return ast.parse("\n".join(c.source for c in jupytext.read(src).cells if c.cell_type == "code"))


def _imported_modules(tree) -> set:
    """Every module the code imports, at any depth (``from bcfrepl import x``: ``bcfrepl.x`` too)."""
    import ast

    out = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.Import):
            out |= {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
            out.add(n.module)
            out |= {f"{n.module}.{a.name}" for a in n.names}
    return out


def test_the_training_lane_shares_nothing_with_the_other_notebooks():
    """``run --jobs 2`` runs notebooks.TRAINING_LANE beside the rest: sound only while no other
    notebook loads bcfrepl.rl (whose cache entries the lane writes), directly or through what it
    imports, and the lane reads no file (figures/, build/: what other notebooks write)."""
    import ast
    import json
    import subprocess
    import sys

    lane = set(notebooks.TRAINING_LANE)
    assert lane <= {s.stem for s in SOURCES}
    others = set()
    for s in SOURCES:
        tree = _notebook_code(s)
        if s.stem in lane:
            # (torch.load of the checkpoint its own training wrote is no file of another notebook)
            readers = {"read_csv", "read_text", "read_bytes", "json.load", "read_log", "glob", "rglob", "open"}
            calls = set()
            for n in ast.walk(tree):
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute):
                    calls |= {n.func.attr, f"{getattr(n.func.value, 'id', '?')}.{n.func.attr}"}
                elif isinstance(n, ast.Call) and isinstance(n.func, ast.Name):
                    calls.add(n.func.id)
            assert not calls & readers, (s.name, sorted(calls & readers))
        else:
            others |= {m for m in _imported_modules(tree) if m.split(".")[0] == "bcfrepl"}
    modules = sorted(others)
    code = (  # an imported name that is no module (from bcfrepl.cache import cached) loads its module
        "import importlib, json, sys\n"
        f"for m in {modules!r}:\n"
        "    try: importlib.import_module(m)\n"
        "    except ModuleNotFoundError: importlib.import_module(m.rpartition('.')[0])\n"
        "print(json.dumps(sorted(k for k in sys.modules if k.startswith('bcfrepl.rl') or k == 'torch')))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=paths.ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(modules) > 10 and json.loads(r.stdout.splitlines()[-1]) == []
    files = SOURCES[:5]
    one, two = notebooks.lanes(files, 1), notebooks.lanes(files, 2)
    assert one == [files] and sorted(sum(two, [])) == sorted(files) and len(two) == 2
    assert [f for f in two[1]] == [f for f in files if f.stem not in lane]  # the rest keep their order


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.stem)
def test_papermill_reads_every_parameter(src):
    """papermill's own reader of the parameters cell (``papermill --help-notebook``) finds every
    name the cell assigns (a line it cannot parse, e.g. quotes in a comment, it skips with a warning)."""
    import ast

    import jupytext
    from papermill.translators import PythonTranslator

    cell = next(c for c in jupytext.read(src).cells if "parameters" in c.metadata.get("tags", []))
    assigned = [t.id for n in ast.parse(cell.source).body if isinstance(n, ast.Assign) for t in n.targets]
    assert [p.name for p in PythonTranslator.inspect(cell)] == assigned
    assert {"profile", "seed"} <= set(assigned)


def test_a_failing_notebook_names_its_cell_and_stops_the_other_lane(tmp_path, monkeypatch, capsys):
    """Two lanes: 02_bad fails in its second cell (cell 3 once papermill has injected the parameters);
    the runner says which notebook and cell, returns 1, and the lane beside it starts no further notebook."""
    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    head = '# %% tags=["parameters"]\nprofile = "quick"\nseed = 0\n\n'
    (nbdir / "01_slow.py").write_text(head + "# %%\nimport time\n\ntime.sleep(8)\n")
    (nbdir / "02_bad.py").write_text(head + '# %%\nraise ValueError("planted")\n')
    (nbdir / "03_next.py").write_text(head + "# %%\nx = 1\n")
    for name, where in (("ROOT", tmp_path), ("NOTEBOOKS", nbdir), ("BUILD", tmp_path / "build")):
        monkeypatch.setattr(paths, name, where)
    monkeypatch.setattr(paths, "FIGURES", tmp_path / "figures")
    monkeypatch.setattr(notebooks, "TRAINING_LANE", ("02_bad",))
    assert notebooks.run("smoke", jobs=2) == 1
    err = capsys.readouterr().err
    assert "FAILED: notebook notebooks/02_bad.py, cell 3 (index 2)" in err and "ValueError: planted" in err
    assert (tmp_path / "build" / "01_slow.ipynb").exists()  # the lane beside it ends its current notebook
    assert not (tmp_path / "build" / "03_next.ipynb").exists()  # ... and starts no other


def test_the_runner_records_each_notebooks_cpu_seconds(tmp_path, monkeypatch):
    """durations.json holds the machine-speed probe before and after the suite, each notebook's
    wall clock and the CPU seconds of its kernel's process tree (its own computing and its child
    processes'): a notebook that computes for about a second in the kernel and another second in a
    child process records about two, one that sleeps for two records far less than its wall clock."""
    import json

    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    head = '# %% tags=["parameters"]\nprofile = "quick"\nseed = 0\n\n'
    spin = "import time\n\nt = time.process_time()\nwhile time.process_time() - t < 1.0:\n    pass\n"
    one_line = repr(spin.replace("\n\n", "\n"))
    child = f'import subprocess, sys\n\nsubprocess.run([sys.executable, "-c", {one_line}])\n'
    (nbdir / "01_busy.py").write_text(head + "# %%\n" + spin + "\n# %%\n" + child)
    (nbdir / "02_idle.py").write_text(head + "# %%\nimport time\n\ntime.sleep(2.0)\n")
    for name, where in (("ROOT", tmp_path), ("NOTEBOOKS", nbdir), ("BUILD", tmp_path / "build")):
        monkeypatch.setattr(paths, name, where)
    monkeypatch.setattr(paths, "FIGURES", tmp_path / "figures")
    import bcfrepl.report

    monkeypatch.setattr(bcfrepl.report, "build", lambda: "(report not built in this test)")
    assert notebooks.run("smoke") == 0  # the whole (two-notebook) suite: the machine-speed probe too
    rec = json.loads((tmp_path / "build" / "durations.json").read_text())
    probe = rec["probe_us_per_step"]
    assert set(probe) == {"start", "end"} and all(1.0 < v < 1000.0 for v in probe.values())
    assert set(rec["cpu_s"]) == {"01_busy", "02_idle"}
    assert 1.9 <= rec["cpu_s"]["01_busy"] <= rec["durations"]["01_busy"] + 2.0
    assert rec["cpu_s"]["02_idle"] < rec["durations"]["02_idle"] - 1.0


def test_the_estimate_reads_the_record_and_scales_quick_for_a_full_run_never_recorded(tmp_path, monkeypatch):
    import json

    monkeypatch.setattr(paths, "BUILD", tmp_path / "build")
    monkeypatch.setattr(paths, "DATA", tmp_path / "data")
    monkeypatch.setattr(paths, "ROOT", tmp_path)
    files = [s for s in SOURCES if s.stem in ("03_1_trpo", "03_2_model_and_cpg", "hw_01_thrust")]
    assert notebooks.estimate("full", files, 2) is None  # nothing recorded: no estimate, not a guess
    (tmp_path / "data" / "profiles").mkdir(parents=True)
    quick = {"profile": "quick", "durations": {"03_1_trpo": 100.0, "03_2_model_and_cpg": 10.0, "hw_01_thrust": 8.0}}
    (tmp_path / "data" / "profiles" / "durations_quick.json").write_text(json.dumps(quick))
    e = notebooks.estimate("quick", files, 2)
    assert e["how"] == "recorded" and e["wall_s"] == 100.0  # the training lane beside the other two (18 s)
    assert notebooks.estimate("quick", files, 1)["wall_s"] == 118.0
    full = notebooks.estimate("full", files, 1)
    w = notebooks.FULL_WORK_VS_QUICK
    assert full["how"].startswith("quick's record")
    assert full["wall_s"] == 100.0 * w["03_1_trpo"] + 10.0 + 8.0 * w["hw_01_thrust"]
    # a recorded full run replaces the scaled guess; a notebook it never timed is named
    (tmp_path / "data" / "profiles" / "durations_full.json").write_text(
        json.dumps({"profile": "full", "durations": {"03_1_trpo": 500.0, "hw_01_thrust": 9.0}})
    )
    full = notebooks.estimate("full", files, 1)
    assert full["how"] == "recorded" and full["wall_s"] == 509.0 and full["unknown"] == ["03_2_model_and_cpg"]
    assert "03_2_model_and_cpg" not in full["per_notebook_s"]
    assert "never timed" in notebooks.estimate_line("full", files, 1)


def test_the_kernels_import_the_tree_that_runs_them(monkeypatch, tmp_path):
    """A second clone using an environment whose editable install points at another tree runs its
    own package in the kernels (the kernel's path has the notebooks' folder, not the tree)."""
    import subprocess
    import sys

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(["/elsewhere", str(paths.ROOT)]))
    pp = notebooks.kernel_pythonpath()
    assert pp.split(os.pathsep) == [str(paths.ROOT), "/elsewhere"]
    out = subprocess.run(
        [sys.executable, "-c", "import bcfrepl, pathlib; print(pathlib.Path(bcfrepl.__file__).parents[1])"],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": pp},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == str(paths.ROOT)

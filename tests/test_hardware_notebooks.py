"""The hardware notebooks (hw_01 ... hw_04) with backend = "hardware" against the emulators, smoke profile;
the same notebooks run the real robot with hardware_config set to its rig TOML. hw_05_fit_twin's own
default backend is the emulated rig, so tests/test_notebooks.py runs it there already (once is enough:
its trials run in real time)."""

import nbformat
import pytest

from bcfrepl import notebooks, paths

HW = [s for s in notebooks.sources() if s.stem.startswith("hw_")]


def test_all_five_hardware_notebooks_are_here():
    assert [s.stem[:5] for s in HW] == ["hw_01", "hw_02", "hw_03", "hw_04", "hw_05"]


# hw_04 (backward: one trial, the shortest) runs here in make test; hw_01 - hw_03 drive the thrust
# and free trials that tests/test_hardware_trials.py runs through the daemon (and tests/test_notebooks.py
# runs on the twin): their notebook runs against the emulators are end-to-end checks for make test-all
@pytest.mark.parametrize(
    "src",
    [
        pytest.param(s, marks=pytest.mark.slow) if s.stem[:5] in ("hw_01", "hw_02", "hw_03") else s
        for s in HW
        if not s.stem.startswith("hw_05")
    ],
    ids=lambda p: p.stem,
)
def test_hardware_notebook_runs_against_the_emulators(src, tmp_path, monkeypatch):
    monkeypatch.setenv("BCFREPL_FIGURES", str(tmp_path / "figures"))
    assert notebooks.run("smoke", only=[src.stem], extra={"backend": "hardware"}) == 0
    nb = nbformat.read(paths.BUILD / f"{src.stem}.ipynb", as_version=4)
    outs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outs if o.get("output_type") == "stream")
    assert "backend 'hardware' (hardware/laptop/EMULATED.toml)" in text
    assert any(f.suffix == ".png" for f in (tmp_path / "figures").iterdir())


def test_the_fit_notebook_defaults_to_the_emulated_rig():
    src = next(s for s in HW if s.stem.startswith("hw_05")).read_text()
    assert 'backend = "hardware"' in src and 'hardware_config = ""' in src

"""Every notebook of the suite runs under papermill in the smoke profile (tiny budgets)."""

import pytest

from bcfrepl import notebooks, paths

SOURCES = notebooks.sources()


def test_there_are_notebooks():
    assert any(s.stem.startswith("03_2") for s in SOURCES)


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.stem)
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

"""``make verify``'s comparison (scripts/verify.py): byte-identical tables, a differing number,
a timing table kept apart, a timing column left in a result table, a file written by one run
only; and the sentence the report shows."""

import importlib.util

import pandas as pd
import pytest

from bcfrepl import paths, report

_spec = importlib.util.spec_from_file_location("verify", paths.ROOT / "scripts" / "verify.py")
verify = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(verify)


def _write(d, name, df):
    d.mkdir(parents=True, exist_ok=True)
    df.to_csv(d / name, index=False)


def test_identical_runs(tmp_path):
    t = pd.DataFrame({"quantity": ["a", "b"], "paper": [1.0, 2.0], "ours": [1.1, float("nan")]})
    for run in ("a", "b"):
        _write(tmp_path / run, "table_replication.csv", t)
    r = verify.compare(tmp_path / "a", tmp_path / "b")
    assert r["identical"] and r["n_files"] == 1 and r["timings"] == {}
    assert r["n_numbers"] == 4 and r["n_numbers_differing"] == 0  # NaN equals NaN
    assert "byte-identical" in report.verify_sentence({**r, "date": "d", "commit": "c", "profile": "quick"})


def test_a_changed_number_a_timing_and_a_missing_file(tmp_path):
    t = pd.DataFrame({"quantity": ["a", "b"], "paper": [1.0, 2.0], "ours": [1.1, 2.2]})
    _write(tmp_path / "a", "table_replication.csv", t)
    _write(tmp_path / "b", "table_replication.csv", t.assign(ours=[1.1, 2.2000001]))
    g = pd.DataFrame({"F_d (N)": [1.8], "train wall (s)": [19.6]})
    _write(tmp_path / "a", "gaits.csv", g)  # a timing column left in a result table: it differs
    _write(tmp_path / "b", "gaits.csv", g.assign(**{"train wall (s)": [21.0]}))
    _write(tmp_path / "a", "only_a.csv", g)
    r = verify.compare(tmp_path / "a", tmp_path / "b")
    assert not r["identical"]
    assert r["n_numbers_differing"] == 1
    assert r["differing"]["table_replication.csv"].startswith("ours: 1 of 2 values, max relative 4.5e-08")
    assert r["differing"]["gaits.csv"].startswith("train wall (s): 1 of 1 values")
    assert r["only_in_first"] == ["only_a.csv"]
    sentence = report.verify_sentence({**r, "date": "d", "commit": "c", "profile": "quick"})
    assert "3 of the 3 result tables under figures/ differ" in sentence
    r2 = verify.compare(tmp_path / "a", tmp_path / "a")
    assert r2["identical"]


def test_timing_tables_are_described_but_not_results(tmp_path):
    t = pd.DataFrame({"quantity": ["a"], "paper": [1.0], "ours": [1.1]})
    g = pd.DataFrame({"F_d (N)": [1.8], "train wall (s)": [19.6]})
    for run, wall in (("a", 19.6), ("b", 21.0)):
        _write(tmp_path / run, "table_replication.csv", t)
        _write(tmp_path / run / "timings", "training.csv", g.assign(**{"train wall (s)": [wall]}))
    _write(tmp_path / "a" / "timings", "one_run.csv", g)
    r = verify.compare(tmp_path / "a", tmp_path / "b")
    assert r["identical"] and r["n_files"] == 1 and r["files"] == ["table_replication.csv"]
    assert r["timings"]["timings/training.csv"].startswith("train wall (s): 1 of 1 values, max relative 0.071")
    assert r["timings"]["timings/one_run.csv"] == "written by one run only"
    sentence = report.verify_sentence({**r, "date": "d", "commit": "c", "profile": "quick"})
    assert "byte-identical" in sentence and "2 wall-clock timing tables" in sentence and "(2 of 2 did)" in sentence


def test_a_column_added_is_named_and_the_common_columns_compared(tmp_path):
    t = pd.DataFrame({"F_d (N)": [1.8, 4.2], "F_a (N)": [1.81, 3.95]})
    _write(tmp_path / "a", "gaits.csv", t)
    _write(tmp_path / "b", "gaits.csv", t.assign(**{"F_a (N)": [1.81, 3.9], "training": ["converged", "out of reach"]}))
    why = verify.compare(tmp_path / "a", tmp_path / "b")["differing"]["gaits.csv"]
    assert why.startswith("column 'training' in one only; F_a (N): 1 of 2 values")
    _write(tmp_path / "c", "gaits.csv", t.iloc[:1])
    assert verify.compare(tmp_path / "a", tmp_path / "c")["differing"]["gaits.csv"].startswith("shape differs")


def test_against_a_name_that_is_no_commit_is_one_line():
    with pytest.raises(SystemExit, match="not a commit of this repository"):
        verify.worktree("no-such-revision-xyz")

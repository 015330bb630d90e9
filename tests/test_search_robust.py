"""A search that can say "cannot": the robot families, the spread across seeds, the stable verdict, the
time estimate, and the same archive on Ray as in processes for the same seeds."""

import importlib

import numpy as np
import pandas as pd
import pytest

from bcfrepl.params import RobotParams
from bcfrepl.selection.design import FAMILIES

se = importlib.import_module("bcfrepl.selection.search")  # the package re-exports a function of that name


def test_robot_families_free_the_declared_physics_beside_the_fluid_family():
    b = RobotParams.declared_bounds()
    for name, fam in se.ROBOT_FAMILIES.items():
        base = FAMILIES[name.split("+")[0]]
        assert fam.free[: len(base.free)] == base.free
        extra = fam.free[len(base.free) :]
        assert {f.key for f in extra} >= {"surface_depth_m", "foil_lift_coef", "servo_no_load_speed_rad_s"}
        for f in extra:
            assert (f.lower, f.upper) == b[f.key][:2] and b[f.key][2] in f.reason
        p = fam.apply(fam.upper)
        assert p.surface_term and p.foil_lift_coef == b["foil_lift_coef"][1]
    assert se._family("ebt+robot") is se.ROBOT_FAMILIES["ebt+robot"]
    with pytest.raises(ValueError, match="unknown family"):
        se._family("nope")
    with pytest.raises(ValueError, match="backend"):
        se.make_pool(1, "threads")


def _archive(best_per_seed):
    rows = []
    for seed, best in best_per_seed.items():
        for k, e in enumerate([best, best * 1.5, best * 3]):
            rows.append(
                {
                    "seed": seed,
                    "max_claim_error": e,
                    "force_residual": e / 2,
                    "speed_residual": e,
                    **{f"speed_{g}_cm_s": 10.0 + k for g in ("anguilliform", "sub-carangiform", "carangiform")},
                    **{f"force_{g}_N": 1.0 for g in ("anguilliform", "sub-carangiform", "carangiform")},
                }
            )
    return pd.DataFrame(rows)


def test_stable_verdict_says_not_only_when_the_seeds_agree():
    agree = se.stable_verdict(_archive({0: 0.80, 1: 0.82, 2: 0.85}))
    assert agree["verdict"] == "not within the bounds" and agree["per_seed"] == {0: "not", 1: "not", 2: "not"}
    assert agree["best_max_claim_error"]["rel_spread"] == pytest.approx(0.05 / 0.80)
    assert se.stable_verdict(_archive({0: 0.5, 1: 0.9, 2: 0.85}))["verdict"] == "undecided"  # not converged
    assert se.stable_verdict(_archive({0: 0.8, 1: 0.8}))["verdict"] == "undecided"  # too few seeds
    assert se.stable_verdict(_archive({0: 0.15, 1: 0.9, 2: 0.9}))["verdict"] == "holds"  # one found set suffices
    sp = se.seed_spread(_archive({0: 0.8, 1: 1.0}), "force_residual")
    assert sp["per_seed"] == {0: 0.4, 1: 0.5} and sp["spread"] == pytest.approx(0.1)


def test_time_estimate_from_measured_evaluations():
    s = se.seconds_per_evaluation("inertia", n=1)
    assert 0 < s < 60
    assert se.estimate_s(100, s, 2) == pytest.approx(50 * s)


@pytest.mark.slow  # starts a local Ray instance and runs 2 x 2 x 4 evaluations twice
def test_search_on_ray_gives_the_process_archive():
    kw = dict(seeds=(0, 1), pop_size=4, generations=2, workers=2, progress=False)
    a = se.search("inertia", **kw, backend="process")
    b = se.search("inertia", **kw, backend="ray")
    cols = [c for c in a.columns if c != "error"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert np.isfinite(a["force_residual"]).all()


def test_multi_seed_command_line_refuses_bad_input(capsys):
    from bcfrepl.selection.cli import main

    for argv, msg in (
        (["--multi-seed", "--seeds", "0,1"], "at least 3 distinct seeds"),
        (["--address", "x:1", "--backend", "process"], "only on the ray backend"),
        (["--multi-seed", "--families", "nope", "--seeds", "0,1,2"], "unknown nope"),
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2, argv
        assert msg in capsys.readouterr().err


@pytest.mark.slow  # 3 seeds x 4 evaluations in this process
def test_multi_seed_command_line_writes_its_study(tmp_path, monkeypatch, capsys):
    from bcfrepl.selection.cli import main

    monkeypatch.setattr(se, "multi_seed_paths", lambda: (tmp_path / "ms.json", tmp_path / "ms.csv.gz"))
    argv = ["--multi-seed", "--families", "inertia", "--seeds", "0,1,2", "--pop", "4", "--generations", "1"]
    assert main(argv + ["--backend", "process", "--workers", "1", "--no-progress"]) == 0
    import json

    r = json.loads((tmp_path / "ms.json").read_text())
    assert r["size"]["n_evaluations"] == 12 and r["families"]["inertia"]["verdict"]["verdict"] in (
        "holds",
        "partly",
        "undecided",
        "not within the bounds",
    )
    assert len(pd.read_csv(tmp_path / "ms.csv.gz")) == 12
    assert "inertia:" in capsys.readouterr().out

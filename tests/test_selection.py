"""Model selection (bcfrepl.selection): the search recovers known parameters, the selection rule, the
held-out split, the power fit, the physical checks, and the stored study."""

import json

import numpy as np
import pandas as pd
import pytest

from bcfrepl import blocks, claims
from bcfrepl import selection as S
from bcfrepl.gaits import EvalConfig
from bcfrepl.params import PRESETS, load_params
from bcfrepl.replication import profile_config, rows_for, study
from bcfrepl.selection import checks as selection_checks
from bcfrepl.selection import cli as selection_cli
from bcfrepl.selection import design, power, search
from bcfrepl.selection import docs as selection_docs
from bcfrepl.selection import study as selection_study
from bcfrepl.selection.fluid_fit import FreeParameter


# --- the search ---------------------------------------------------------------------------------
@pytest.mark.slow  # the whole NSGA-II + CMA-ES search on a synthetic target (minutes)
def test_search_recovers_known_parameters_on_a_synthetic_target():
    # two free parameters of the quasi-steady family (fin blunt drag, Kutta lift), the targets made by a
    # known set inside the bounds: the search must find that set again (within 5 % of each range) and fit
    # its targets within 1 %
    fam = design.Family(
        "synthetic",
        "synthetic",
        "quasisteady",
        (FreeParameter("fin_fluidcoef[0]", 0.25, 2.0, "test"), FreeParameter("all_fluidcoef[3]", 0.25, 3.0, "test")),
    )
    truth = np.array([0.9, 2.0])
    made = search.fit_point(fam.apply(truth))
    targets = {
        "forces_N": {g: made[f"force_{g}_N"] for g in design.FORCE_TARGETS_N},
        "speed_cm_s": made["speed_sub_cm_s"],
    }
    df = search.search(fam, seeds=(0,), pop_size=12, generations=5, workers=2, progress=False, targets=targets)
    x0 = search.fit_optimum(df, "forces+speed")
    pol = search.polish(fam, [x0[f.key] for f in fam.free], "forces+speed", max_evals=40, targets=targets)
    best = search.fit_optimum(pd.concat([df, pol], ignore_index=True), "forces+speed")
    assert best["all_residual"] < 0.01
    span = fam.upper - fam.lower
    np.testing.assert_array_less(np.abs(np.array([best[f.key] for f in fam.free]) - truth), 0.05 * span)
    # the archive keeps every evaluated point, with its seed and generation
    assert len(df) == 12 * 5 and set(df["seed"]) == {0} and df["generation"].max() == 4
    assert len(pol) == 40 and (pol["generation"] < 0).all()


#: a shorter evaluation than the study's (FIT_CONFIG): the same objectives, ~0.2 s a point
QUICK_FIT = EvalConfig(mount_cycles=2, swim_cycles=4, swim_window_cycles=2, nthread=1)


def test_a_small_search_recovers_the_parameters_that_made_its_targets(monkeypatch):
    """The search and its polish, as the study runs them but small (8 x 3 NSGA-II, 48 CMA-ES, in one
    process, on a shorter trial): targets made by a known set of the quasi-steady family (fin blunt
    drag, Kutta lift), found again within 5 % of each range and fitted within 2 % (the slow test
    below, with the study's trial and a larger budget, within 1 %)."""
    import sys

    search_module = sys.modules["bcfrepl.selection.search"]
    real_fit_point = search_module.fit_point
    monkeypatch.setattr(
        search_module, "fit_point", lambda p, config=None, targets=None: real_fit_point(p, QUICK_FIT, targets)
    )
    fam = design.Family(
        "synthetic",
        "synthetic",
        "quasisteady",
        (FreeParameter("fin_fluidcoef[0]", 0.25, 2.0, "test"), FreeParameter("all_fluidcoef[3]", 0.25, 3.0, "test")),
    )
    truth = np.array([0.9, 2.0])
    made = real_fit_point(fam.apply(truth), QUICK_FIT)
    targets = {
        "forces_N": {g: made[f"force_{g}_N"] for g in design.FORCE_TARGETS_N},
        "speed_cm_s": made["speed_sub_cm_s"],
    }
    df = search.search(fam, seeds=(0,), pop_size=8, generations=3, workers=1, progress=False, targets=targets)
    x0 = search.fit_optimum(df, "forces+speed")
    start = np.array([x0[f.key] for f in fam.free])
    pol = search.polish(fam, start, "forces+speed", max_evals=48, workers=1, targets=targets)
    best = search.fit_optimum(pd.concat([df, pol], ignore_index=True), "forces+speed")
    found = np.array([best[f.key] for f in fam.free])
    span = fam.upper - fam.lower
    assert best["all_residual"] < 0.02, best["all_residual"]
    np.testing.assert_array_less(np.abs(found - truth), 0.05 * span)
    assert np.abs(start - truth).max() > np.abs(found - truth).max()  # the polish moved it closer
    assert len(df) == 8 * 3 and len(pol) == 48


def test_search_is_deterministic_for_a_seed():
    fam = design.Family(
        "synthetic", "synthetic", "inertia", (FreeParameter("fluid_density_kg_m3", 1000.0, 5000.0, "test"),)
    )
    a = search.search(fam, seeds=(3,), pop_size=4, generations=2, workers=1, progress=False)
    b = search.search(fam, seeds=(3,), pop_size=4, generations=2, workers=2, progress=False)
    pd.testing.assert_frame_equal(a, b)


def test_pareto_front_and_fit_optima_on_a_known_archive():
    df = pd.DataFrame({"force_residual": [0.0, 0.1, 0.2, 0.05, 0.3], "speed_residual": [0.9, 0.4, 0.1, 0.95, 0.5]})
    df["all_residual"] = np.sqrt((3 * df.force_residual**2 + df.speed_residual**2) / 4)
    front = search.pareto_front(df)
    assert front.index.tolist() == [0, 1, 2]  # row 3 is dominated by row 0, row 4 by row 2
    assert search.fit_optimum(df, "forces").name == 0 and search.fit_optimum(df, "forces+speed").name == 2


def test_leave_one_out_uses_the_other_claims():
    df = pd.DataFrame(
        {
            "force_anguilliform_N": [1.8, 1.8],
            "force_sub-carangiform_N": [3.0, 3.3],
            "force_carangiform_N": [5.0, 4.2],
            "speed_sub_cm_s": [24.5, 24.5],
        }
    )
    loo = {r["left_out"]: r for r in search.leave_one_out(df, "forces")}
    # leaving out the carangiform force, row 0 fits the rest exactly: its carangiform error is 0.8 / 4.2
    assert loo["carangiform"]["left_out_rel_error"] == pytest.approx(0.8 / 4.2)
    assert loo["carangiform"]["others_rms"] == pytest.approx(0.0)
    assert len(search.leave_one_out(df, "forces+speed")) == 4


# --- the held-out split, declared once (the registry's own tests: tests/test_claims.py) ---------------
@pytest.fixture(scope="module")
def smoke_study():
    return study(load_params("calibrated"), profile_config("smoke"))


def test_rows_are_the_registry_and_each_models_set_follows_its_fit(smoke_study):
    rows = pd.DataFrame(rows_for(smoke_study, "forces+speed"))
    assert rows["id"].tolist() == [c.id for c in claims.CLAIMS]
    declared = rows["id"].map(claims.claim_set)
    # a model's set differs from the declared one only where its fit used a held-out claim up
    moved = rows[rows["set"] != declared]
    assert len(moved) and set(moved["set"]) == {"fitted"} and set(declared[moved.index]) == {"validation"}
    assert "sim-track-sub-carangiform" in set(moved["id"])
    held = claims.relations_held(smoke_study)
    assert set(moved["id"]) == set(claims.used_up("forces+speed", held)) - {
        c.id for c in claims.CLAIMS if c.set == "fitted"
    }


def test_replication_table_quantities_never_span_two_sets(smoke_study):
    from bcfrepl.replication import replication_table

    t = replication_table({"calibrated-ebt-speed": smoke_study, "calibrated-ebt": smoke_study})
    for m in ("calibrated-ebt-speed", "calibrated-ebt"):
        held = t[t[f"set ({m})"].isin(["validation", "test"])]
        spans = held.groupby(f"quantity ({m})")[f"set ({m})"].nunique()
        assert (spans == 1).all(), spans[spans > 1]
        assert (held[f"quantity ({m})"] != "").all()
        assert (t.loc[~t[f"set ({m})"].isin(["validation", "test"]), f"quantity ({m})"] == "").all()
    # the rig's fin-track ratios (Sec. 5.2) are shown beside the simulated ratios, not counted again
    ratios = t[t["id"].str.startswith("sim-ratio-")]
    assert len(ratios) == 2 and set(ratios["set"]) == {"validation"}
    assert all(a.startswith("rig (Sec. 5.2)") for a in ratios["also compared with"])
    # the speed fit's model has fewer validation claims than the forces fit's on the same study
    n = {m: (t[f"set ({m})"] == "validation").sum() for m in ("calibrated-ebt-speed", "calibrated-ebt")}
    assert n["calibrated-ebt-speed"] < n["calibrated-ebt"]


def test_score_is_the_registry_headline():
    ids = ["sim-track-anguilliform", "sim-track-sub-carangiform", "turn-max-anguilliform", "posture-force-carangiform"]
    rows = pd.DataFrame({"id": ids, "paper": [10.0, 20.0, 30.0, 4.0], "value": [11.0, -20.0, 100.0, 4.0]})
    a = selection_study.score(rows, "value", "forces")
    v = a["validation"]
    assert (v["n"], v["reproduced"], v["partly"], v["not"]) == (2, 1, 0, 1)
    assert v["median_rel_error"] == pytest.approx(1.05)
    # the two tracks read two swims joined by nothing here: two quantities, one reproduced
    assert {k: v["quantities"][k] for k in ("n", "reproduced", "partly", "not")} == {
        "n": 2,
        "reproduced": 1,
        "partly": 0,
        "not": 1,
    }
    assert a["test"]["reproduced"] == 0 and a["test"]["n"] == 1 and a["test"]["quantities"]["not"] == 1
    b = selection_study.score(rows, "value", "forces+speed")  # the sub-carangiform track is (b)'s fitted speed
    assert b["validation"]["n"] == 1 and b["validation"]["reproduced"] == 1
    assert b["validation"]["quantities"]["reproduced"] == 1


# --- the rule ----------------------------------------------------------------------------------------
def _cand(name, checks, reproduced, med=0.3, n=11, q=None):
    keys = ("forward", "order", "continuous", "strouhal")
    v = {"reproduced": reproduced, "median_rel_error": med, "n": n}
    if q is not None:
        v["quantities"] = {"reproduced": q[0], "n": q[1], "partly": 0, "not": q[1] - q[0]}
    return {"name": name, "checks": dict(zip(keys, checks)), "validation": v}


def test_choose_default_prefers_passing_candidates_then_validation_score():
    c = [
        _cand("a", (1, 1, 1, 1), 3),
        _cand("b", (1, 1, 1, 0), 9),
        _cand("c", (1, 1, 1, 1), 5, 0.4),
        _cand("d", (1, 1, 1, 1), 5, 0.2),
    ]
    d = S.choose_default(c)
    assert d["name"] == "d" and d["all_checks_passed"]  # b scores best but fails a check
    assert "5 of 11" in d["reason"]


def test_choose_default_compares_fractions_of_quantities_then_of_claims():
    ok = (1, 1, 1, 1)
    # fit sets leave different numbers of claims held out: 4 of 10 beats 4 of 11 ...
    assert S.choose_default([_cand("a", ok, 4, n=11), _cand("b", ok, 4, n=10)])["name"] == "b"
    # ... and 4 of 10 claims loses to 4 of 11 when that one reproduces a larger share of its quantities
    c = [_cand("a", ok, 4, n=11, q=(2, 7)), _cand("b", ok, 4, n=10, q=(1, 6))]
    d = S.choose_default(c)
    assert d["name"] == "a" and "2 of 7 validation quantities" in d["reason"]


def test_choose_default_when_none_passes_says_so():
    d = S.choose_default([_cand("a", (1, 0, 0, 0), 9), _cand("b", (1, 1, 0, 0), 1), _cand("c", (1, 1, 0, 0), 2)])
    assert d["name"] == "c" and not d["all_checks_passed"]
    assert "no candidate passes every physical check" in d["reason"] and "continuous, strouhal" in d["reason"]
    with pytest.raises(ValueError):
        S.choose_default([])


# --- the power model ---------------------------------------------------------------------------------
def test_constant_power_change_equals_resimulating_and_fit_hits_its_cell(smoke_study):
    p = load_params("calibrated")
    cfg = profile_config("smoke")
    s5 = study(p.replace(servo_idle_current_A=0.3), cfg)
    adj = power.with_constant_power(
        smoke_study, power._constant_power_W(p.replace(servo_idle_current_A=0.3)) - power._constant_power_W(p)
    )
    for g in ("anguilliform", "carangiform"):
        for a, b in zip(
            adj["by_gait"][g]["straight"] + adj["by_gait"][g]["turning"],
            s5["by_gait"][g]["straight"] + s5["by_gait"][g]["turning"],
        ):
            for k in ("power_W", "cot_J_per_m", "cotu_J_per_rad"):
                assert a[k] == pytest.approx(b[k], rel=1e-9)
    assert adj["constant_power_W"] == pytest.approx(s5["constant_power_W"], rel=1e-12)  # the causes' share
    pw = power.fit_power(smoke_study, p)
    assert pw["bounds"][0] <= pw["fitted"] <= pw["bounds"][1]
    assert pw["at_bound"] == (pw["fitted"] != pytest.approx(pw["needed"]))
    need = p.replace(servo_idle_current_A=pw["needed"])
    fitted = power.with_constant_power(smoke_study, power._constant_power_W(need) - power._constant_power_W(p))
    r = fitted["by_gait"]["sub-carangiform"]["straight"][1]  # 1.0 Hz
    assert r["cot_J_per_m"] == pytest.approx(pw["target_J_per_m"], rel=1e-9)


# --- physical checks ---------------------------------------------------------------------------------
def test_pushed_starts_change_the_initial_speed_but_not_a_stable_branch():
    p = load_params("inertia-dmc-swimmer")
    cfg = profile_config("smoke")
    lags = np.array([0.5, 1.0])
    rest = selection_checks.speed_map(p, lags, config=cfg)
    fwd = selection_checks.speed_map(p, lags, push_m_s=0.2, config=cfg)
    assert np.all(np.isfinite(fwd)) and np.all(rest > 0)
    np.testing.assert_allclose(fwd, rest, atol=1.0)  # the inertia model's gaits have one branch here


# --- the stored study --------------------------------------------------------------------------------
def test_stored_selection_is_complete_and_its_presets_load():
    sel = selection_study.load_selection()
    assert sel is not None, "data/params/model_selection.json missing: run make calibrate"
    names = {c["name"] for c in sel["candidates"]}
    assert names == {claims.preset_name(f, fs) for f in sel["config"]["families"] for fs in claims.FIT_SETS}
    for n in names:
        assert n in PRESETS and load_params(n).fluid_model == design.FAMILIES[n.split("-")[1]].fluid_model
    assert sel["default"]["name"] in names
    assert load_params("default").digest() == load_params(sel["default"]["name"]).replace(name="default").digest()
    # the default follows the declared rule from the stored candidates
    assert (
        S.choose_default([{k: c[k] for k in ("name", "checks", "validation")} for c in sel["candidates"]])["name"]
        == sel["default"]["name"]
    )
    archive = selection_study.load_archive()
    assert set(archive["family"]) == set(sel["config"]["families"]) and len(archive) == sum(
        f["n_evaluated"] for f in sel["families"].values()
    )
    json.dumps(sel)  # plain JSON


def test_the_stored_study_ran_the_declared_protocol():
    sel = selection_study.load_selection()
    assert sel.get("protocol_sha256") == design.protocol_sha256(), (
        "the protocol (bcfrepl.selection.design.protocol) differs from the one the stored study ran: add a "
        "PROTOCOL_CHANGES entry saying which result it follows, then rerun make calibrate"
    )
    assert sel["protocol"] == json.loads(json.dumps(design.protocol()))
    # the changelog ends with the current protocol, so no change goes unlisted
    assert design.PROTOCOL_CHANGES[-1]["protocol_sha256"] == design.protocol_sha256()
    assert all(c["change"] and c["followed"] for c in design.PROTOCOL_CHANGES)
    # any change of a bound, a fit set, the split or the rule changes the hash
    p = design.protocol()
    p["free_parameters"]["ebt"][0]["upper"] += 0.01
    assert design.protocol_sha256(p) != design.protocol_sha256()
    p = design.protocol()
    p["split"]["speed-min-carangiform"] = "test"
    assert design.protocol_sha256(p) != design.protocol_sha256()
    # and so does anything else the rule reads: a claim's observables, a relation, the trials, a scale
    for path, value in (
        (("registry", "claims", 0, "reads"), ["mount: anguilliform 1 Hz F_a"]),
        (("registry", "relation_tolerance"), 0.05),
        (("assessment", "trials"), "EvalConfig()"),
        (("assessment", "table1_scale"), 1.0),
        (("assessment", "backward_target_N"), -2.0),
        (("rule", "code", "verdict"), "changed"),
    ):
        p = design.protocol()
        d = p
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
        assert design.protocol_sha256(p) != design.protocol_sha256(), path


def test_study_time_counts_each_step_once():
    t = selection_study.load_selection()["timings_s"]
    steps = sum(v for k, v in t.items() if k != "total_s")
    # the total is the steps plus the small overhead between them, never the assessment twice
    assess = sum(v for k, v in t.items() if k.startswith("assess_"))
    assert steps <= t["total_s"] < steps + 0.5 * assess


def test_selection_cli_rejects_bad_arguments(capsys):
    with pytest.raises(SystemExit) as e:
        selection_cli.main(["--families", "inertia,water"])
    assert e.value.code == 2 and "water" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        selection_cli.main(["--seeds", "a"])


def test_docs_page_blocks_are_the_stored_study():
    page = (selection_docs.DOCS_PATH).read_text()
    made = selection_docs.markdown_blocks(selection_study.load_selection())
    assert len(set(blocks.names(page)) & set(made)) >= 6 and blocks.fill(page, made, missing="skip") == page, (
        "run: python -c 'from bcfrepl.selection.docs import write_docs; write_docs()'"
    )


def test_the_study_writes_no_docs_page_and_the_cli_does(tmp_path, monkeypatch):
    """run() stores the study only; the command line fills the page from the stored result."""
    import bcfrepl.selection.cli as cli
    import bcfrepl.selection.docs as docs

    page = tmp_path / "model_selection.md"
    page.write_text("<!-- BEGIN model-selection-verdict -->\nold\n<!-- END model-selection-verdict -->\n")
    monkeypatch.setattr(cli, "DOCS_PATH", page)
    monkeypatch.setattr(docs, "DOCS_PATH", page)
    monkeypatch.setattr(cli, "write_docs", lambda sel: docs.write_docs(sel, page))
    monkeypatch.setattr(cli, "run", lambda *a, **k: selection_study.load_selection())
    assert "write_docs" not in S.run.__code__.co_names and "DOCS_PATH" not in S.run.__code__.co_names
    assert cli.main(["--assess-only", "--no-progress"]) == 0
    assert (
        blocks.read_file(page, "model-selection-verdict")
        == selection_docs.markdown_blocks(selection_study.load_selection())["model-selection-verdict"]
    )


def test_the_claims_module_names_the_studys_families():
    assert tuple(design.FAMILIES) == claims.FAMILY_NAMES


def test_why_column_is_computed_from_the_study_and_says_each_cause_once(smoke_study):
    import bcfrepl.replication as R

    assert not hasattr(R, "CAUSES")  # no hand-written causes with typed numbers
    t = R.replication_table({"m": smoke_study})
    assert set(t["set"]) <= {"fitted", "derived", "by construction", "validation", "test"}
    back = t[t["id"] == "backward-speed"].iloc[0]
    lag = f"{smoke_study['backward']['psi_rad'][0]:.2f} rad"
    assert (lag in back["why (where known)"]) == (back["verdict (m)"] != "reproduced")
    for _, row in t.iterrows():
        if row["verdict (m)"] == "reproduced" and row["set"] != "by construction":
            assert row["why (where known)"] == ""
    # a cause is said in full once; every later row it explains points to the first
    whys = [w for w in t["why (where known)"] if w.startswith("m: [cause ")]
    tags = [w.split("]")[0] for w in whys]
    full = [w for w in whys if " (as " not in w]
    assert len(full) == len(set(tags)) and len(whys) > len(full)
    first = {w.split("]")[0]: i for i, w in zip(t["id"], t["why (where known)"]) if w in full}
    for w in whys:
        if " (as " in w:
            assert w.split(" (as ")[1].rstrip(")") == first[w.split("]")[0]]
    v1 = smoke_study["one_hz"]["carangiform"]["speed_cm_s"]
    speed_full = [w for w in full if w.startswith("m: [cause speed]")]
    assert all(f"{v1:.1f}" in w for w in speed_full)


def test_a_speed_fit_counts_what_it_uses_up_as_fitted_in_the_replication_summary(smoke_study):
    from bcfrepl.replication import replication_table
    from bcfrepl.report import summary_markdown, verdict_counts

    t = replication_table({"calibrated-ebt-speed": smoke_study, "calibrated-ebt": smoke_study})
    held = claims.relations_held(smoke_study)
    c = verdict_counts(t).set_index(["model", "set"])["n"]
    extra = len(claims.used_up("forces+speed", held)) - len(claims.used_up("forces", held))
    assert extra >= 1
    assert c[("calibrated-ebt-speed", "validation")] == c[("calibrated-ebt", "validation")] - extra
    assert c[("calibrated-ebt-speed", "fitted")] == c[("calibrated-ebt", "fitted")] + extra
    md = summary_markdown(t)
    for m in ("calibrated-ebt-speed", "calibrated-ebt"):
        assert f"of {c[(m, 'validation')]} claims" in md


# --- the third fit set: the paper's simulation (Sec. 5.1 in full) -------------------------------------
def test_paper_sim_verdict_reads_the_largest_claim_error_of_the_best_set():
    g = ("anguilliform", "sub-carangiform", "carangiform")
    df = pd.DataFrame(
        {
            "max_claim_error": [0.5, 0.3, 0.9],
            "force_residual": [0.1, 0.2, 0.05],
            "speed_residual": [0.4, 0.25, 0.8],
            **{f"speed_{x}_cm_s": [10.0, 11.0, 12.0] for x in g},
            **{f"force_{x}_N": [1.0, 2.0, 3.0] for x in g},
        }
    )
    v = search.paper_sim_verdict(df)
    assert v["verdict"] == "partly" and v["best_max_claim_error"] == 0.3 and v["its_forces_N"][g[0]] == 2.0
    assert search.paper_sim_verdict(df.assign(max_claim_error=[0.5, 0.15, 0.9]))["verdict"] == "holds"
    assert search.paper_sim_verdict(df.assign(max_claim_error=[0.5, 0.45, 0.9]))["verdict"] == "not"


def test_paper_sim_objectives_cover_all_three_speeds():
    p = load_params("calibrated")
    cfg = profile_config("smoke")
    r = search.fit_point(p, cfg, design.PAPER_SIM_TARGETS)
    speeds = [r[f"speed_{g}_cm_s"] for g in design.FORCE_TARGETS_N]
    rel = [
        (v - design.PAPER_SIM_TARGETS["speeds_cm_s"][g]) / design.PAPER_SIM_TARGETS["speeds_cm_s"][g]
        for v, g in zip(speeds, design.FORCE_TARGETS_N)
    ]
    assert r["speed_residual"] == pytest.approx(float(np.sqrt(np.mean(np.square(rel)))))
    assert r["max_claim_error"] >= max(abs(x) for x in rel)
    # the paper-sim fit uses up every simulated fin track and both ratios: only the robot's claims stay held out
    held = {k: True for k in claims.RELATIONS}
    assert {f"sim-track-{g}" for g in design.FORCE_TARGETS_N} | {"sim-ratio-ang-sub", "sim-ratio-sub-car"} <= set(
        claims.used_up("paper-sim", held)
    )


def test_stored_paper_sim_stage_is_complete():
    sel = selection_study.load_selection()
    sim = sel.get("paper_sim")
    assert sim is not None, "run: python -m bcfrepl.selection --paper-sim"
    assert set(sim["families"]) == set(sel["config"]["families"])
    for fam, r in sim["families"].items():
        assert r["verdict"]["verdict"] in ("holds", "partly", "not")
        assert r["name"] in PRESETS and load_params(r["name"]).fluid_model == design.FAMILIES[fam].fluid_model
        # scored on what its fit leaves: the registry's headline under its own relations
        rows = pd.DataFrame(
            [{"id": c.id, "paper": c.paper_value(), "value": 1.0} for c in claims.CLAIMS]
        )  # values do not matter for the counts of claims and quantities
        h = selection_study.score(rows, "value", "paper-sim", r["relations"])
        for st in ("validation", "test"):
            assert r[st]["n"] == h[st]["n"] and r[st]["quantities"]["n"] == h[st]["quantities"]["n"], (fam, st)
        assert not any(i.startswith("sim-") for i in claims.quantities("paper-sim", r["relations"]))
        fr = pd.DataFrame(r["front"])
        assert r["verdict"]["best_max_claim_error"] <= fr["max_claim_error"].min() + 1e-12
    # never a candidate for the default
    assert not any(c["name"].endswith("-sim") for c in sel["candidates"])

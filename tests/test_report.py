"""The replication report: its summary counts, its sections, its numbers, and a report built
from executed notebooks (parsed as a browser would; tests/test_report_browser.py opens it in
Chromium)."""

import html
import re
from html.parser import HTMLParser

import pandas as pd
import pytest
import report_fixture

from bcfrepl import notebooks, paths, report


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags, self.text, self.imgs, self.links, self.ids = [], [], [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if a.get("id"):
            self.ids.append(a["id"])
        if tag == "img":
            self.imgs.append((a.get("alt", ""), a.get("src", "")))
        if tag == "a":
            self.links.append(a.get("href", ""))

    def handle_data(self, data):
        self.text.append(data)


def _parse(index):
    p = _Collect()
    p.feed(index.read_text())
    p.joined = " ".join("".join(p.text).split())
    return p


@pytest.mark.parametrize("with_set", [True, False])
def test_verdict_counts_per_model_and_set(with_set):
    t = report_fixture.replication_table(with_set)
    c = report.verdict_counts(t).set_index(["model", "set"])
    sets = ["validation", "test"] if with_set else ["held out"]
    assert report.held_out_sets(t) == sets
    for m in report_fixture.MODELS:
        for s in sets:
            held = t[(t["set"] if with_set else t["kind"]) == s]
            assert c.loc[(m, s), "n"] == len(held)
            for v in report.VERDICTS:
                assert c.loc[(m, s), v] == (held[f"verdict ({m})"] == v).sum()
        assert c.loc[(m, "fitted"), "n"] == 2  # counted apart, never in a held-out set
    if with_set:  # by construction and derived claims are in no count
        assert c.xs("quasi-steady", level="model")["n"].sum() == 2 + (t["set"].isin(["validation", "test"])).sum()
    else:
        assert c.loc[("quasi-steady", "held out"), "n"] == (t["kind"] == "held out").sum()


def test_best_model_is_the_one_with_the_largest_share_of_validation_quantities_reproduced():
    t = report_fixture.replication_table(True)
    c = report.verdict_counts(t).query("set == 'validation'").set_index("model")
    share = {m: c.loc[m, "q_reproduced"] / c.loc[m, "q_n"] for m in report_fixture.MODELS}
    assert share["quasi-steady"] != share["inertia"]
    assert report.best_model(t) == max(share, key=share.get)


def test_quantities_count_claims_sharing_a_measurement_once():
    t = report_fixture.replication_table(True)
    t["quantity group"] = t["quantity"]
    t.loc[t["quantity"].str.startswith(("CoT", "CoTu")), "quantity group"] = "power"
    c = report.verdict_counts(t).set_index(["model", "set"])
    n_test = int((t["set"] == "test").sum())
    assert c.loc[("inertia", "test"), "n"] == n_test and c.loc[("inertia", "test"), "q_n"] == n_test - 1
    # a quantity is reproduced only when every claim of it is, not when none is even partly
    assert report.quantity_verdict(["reproduced", "reproduced"]) == "reproduced"
    assert report.quantity_verdict(["reproduced", "not"]) == "partly"
    assert report.quantity_verdict(["not", "not"]) == "not"
    md = report.summary_markdown(t)
    assert "validation: independent quantities (claims)" in md and "claims) |" in md


@pytest.mark.parametrize(
    "v, s",
    [
        (138.593, "139"),
        (-11.305, "-11.3"),
        (0.937123, "0.937"),
        (1420.123, "1420"),
        (0.00034, "0.000340"),
        (9.996, "10.0"),
        (0, "0"),
        (4.2, "4.20"),
        ("n/a", "n/a"),
        (float("nan"), ""),
    ],
)
def test_numbers_are_rounded_to_three_significant_figures(v, s):
    assert report.sig(v) == s


def test_every_claim_and_figure_lands_in_one_section():
    t = report_fixture.replication_table(True)
    ids = [report.section_of_claim(q).id for q in t["quantity"]]
    assert ids[:2] == ["sec4", "sec4"] and ids[-1] == "other"
    assert report.section_of_claim("CoTu (J/rad) at 1.0 Hz").id == "sec6_2"
    assert report.section_of_claim("CoT (J/m) at 1.0 Hz").id == "sec6_1"
    assert report.section_of_file("table1_cotu.md").id == "sec6_2"
    assert report.section_of_file("table1_cot.md").id == "sec6_1"
    # the simulated fin-track ratios are Sec. 5.1's (the rig's numbers are shown beside them, not filed apart)
    assert report.section_of_claim("track wavelength ratio ang/sub").id == "sec5_1"
    assert report.section_of_claim("combined force F_c on the rig (N)").id == "sec5_2"
    assert report.section_of_file("table_speed_limits_mechanisms.md").id == "sec6_4"
    assert report.section_of_file("fig_model_selection_paper_sim.png").id == "sec4"
    secs = {report.section_of_file(f).id for f in report_fixture.FIGURES}
    assert secs == {s.id for s in report.SECTIONS} - {"sec3"} | {"sec3", "other"} - set()


@pytest.mark.parametrize("with_set", [True, False])
def test_report_from_fixture_summary_first_then_sections_then_table(tmp_path, with_set):
    figs, built = report_fixture.write(tmp_path, with_set)
    index = report.build(out_dir=tmp_path / "report", figures_dir=figs, build_dir=built)
    p = _parse(index)
    html_text = index.read_text()
    t = report_fixture.replication_table(with_set)
    best = report.best_model(t)
    n_held = t[(t["set"] if with_set else t["kind"]).isin(["validation", "test", "held out"])].shape[0]
    assert f"The paper's {n_held} held-out quantitative claims" in p.joined
    n_q = report.verdict_counts(t).query("model == @best and set != 'fitted'")["q_n"].sum()
    assert (
        f"form {n_q} independent quantities" in p.joined and n_q < n_held
    )  # the fixture's two fin tracks are one quantity
    assert (
        f"model that reproduces the largest share of{' validation' if with_set else ''} quantities, {best}, "
        "reproduces" in p.joined
    )
    assert "What inertia reproduces, what it does not, and why" in p.joined
    # grouped by quantity: the why once per quantity
    # the summary's definition of a quantity, the family table and the section's list
    assert p.joined.count("power model") == 3
    order = [
        html_text.index(f"id='{i}'") for i in ("summary", "sec1", "sec4", "sec6_3", "replication-table", "provenance")
    ]
    assert order == sorted(order)
    # the report opens with its figure (ours over the paper's per claim), then the summary
    assert html_text.index("id='at-a-glance'") < html_text.index("id='summary'")
    assert sum(a == "ours over the paper per claim" for a, _ in p.imgs) == 1
    # every figure once, as an image
    assert sorted(a for a, _ in p.imgs if a != "ours over the paper per claim") == sorted(report_fixture.FIGURES)
    assert all(src.startswith("data:image/png;base64,") for _, src in p.imgs)
    # three significant figures, never the raw float
    assert "0.937" in p.joined and "0.9371234" not in p.joined and "14.2345" not in p.joined
    assert "1420 " in p.joined and "1420.123" not in p.joined
    assert "1230" in p.joined and "1234.56789" not in p.joined  # markdown tables' cells too
    # badges carry the verdict as their class
    assert len(re.findall(r"class='badge (reproduced|partly|not)'", html_text)) >= 2 * len(t)
    # provenance: durations as rows, the verify sentence
    assert "01_bcf_locomotion12.3" in p.joined and "total15.3" in p.joined
    assert "{&quot;" not in html_text and '{"' not in html_text  # no raw JSON
    assert "byte-identical" in p.joined
    # the timing tables (figures/timings/) in the provenance, not among the results
    assert html_text.index("sec5_1_trpo_training.csv") > html_text.index("id='provenance'")
    assert "123" in p.joined and "123.456789" not in p.joined
    if with_set:
        assert "(4 validation, 6 test)" in p.joined
        assert "validation (4)" in p.joined and "test (6)" in p.joined and "fitted (apart)" in p.joined
        assert "1 by construction" in p.joined and "1 derived" in p.joined


def test_report_from_executed_notebooks(tmp_path, monkeypatch):
    figs = tmp_path / "figures"
    built = tmp_path / "build"
    monkeypatch.setenv("BCFREPL_FIGURES", str(figs))
    monkeypatch.setenv("BCFREPL_BUILD", str(built))  # the kernels' paths
    monkeypatch.setattr(paths, "BUILD", built)  # this process's: the executed copies and durations.json
    monkeypatch.setattr(paths, "FIGURES", figs)
    assert notebooks.run("smoke", only=["03_2", "07"]) == 0
    index = report.build(out_dir=tmp_path / "report", figures_dir=figs, build_dir=built)
    p = _parse(index)
    for word in (
        "Summary",
        "held-out",
        "Provenance",
        "commit",
        "environment.lock sha256",
        "The full replication table",
        "quasi-steady",
        "F_a at the paper's posture lag",
    ):
        assert word in p.joined, word
    assert {"summary", "sec4", "replication-table", "provenance"} <= set(p.ids)
    assert len(p.imgs) >= 2 and all(src.startswith("data:image/png;base64,") and len(src) > 1000 for _, src in p.imgs)
    for link in p.links:
        assert link.startswith("#") or (index.parent / link).exists(), link
    assert "07_conclusions.html" in p.links
    assert (built / "03_2_model_and_cpg.ipynb").exists() and (built / "durations.json").exists()


@pytest.mark.parametrize(
    "cell, out",
    [
        ("0.003", "0.003"),
        ("-0.533", "-0.533"),
        ("2.368", "2.37"),
        ("1234.56789", "1230"),
        ("138.593", "139"),
        ("65536", "65536"),
        ("abc", "abc"),
        ("0.0650", "0.0650"),
    ],
)
def test_markdown_cells_keep_what_they_carry(cell, out):
    assert report.table._cell_number(cell) == out


def test_why_is_split_per_model_and_the_summary_keeps_the_best_models_own():
    ms = ["calibrated-ebt", "calibrated-ebt-speed", "uncalibrated"]
    w = (
        "uncalibrated: power model draws 7.6 - 8.4 W; speeds at 1 Hz -7.9 cm/s; "
        "calibrated-ebt-speed: trained lags 0.96 rad; calibrated-ebt: lags 0.9 rad"
    )
    assert report.why_by_model(w, ms) == {
        "uncalibrated": "power model draws 7.6 - 8.4 W; speeds at 1 Hz -7.9 cm/s",
        "calibrated-ebt-speed": "trained lags 0.96 rad",
        "calibrated-ebt": "lags 0.9 rad",
    }
    assert report.why_by_model("by construction: each gait meets F_d", ms) == {
        "": "by construction: each gait meets F_d"
    }
    assert report.why_by_model("", ms) == {}
    t = pd.DataFrame(
        {
            "quantity": ["speed (cm/s) at 1.0 Hz", "speed (cm/s) at 1.3 Hz"],
            "gait": ["anguilliform"] * 2,
            "paper": [20.0, 25.0],
            "uncalibrated": [-7.9, -9.0],
            "calibrated-ebt-speed": [17.5, 30.0],
            "verdict (uncalibrated)": ["not", "not"],
            "verdict (calibrated-ebt-speed)": ["reproduced", "partly"],
            "why (where known)": [
                "uncalibrated: swims backward",
                "uncalibrated: swims backward; calibrated-ebt-speed: fast",
            ],
        }
    )
    html_text = report.page._families_html(t, "calibrated-ebt-speed", t)
    assert ">fast<" in html_text and "swims backward" not in html_text


def test_summary_counts_the_best_models_own_held_out_split():
    t = report_fixture.replication_table()
    best = report.best_model(t)
    own = t["set"].copy()
    own[own.eq("validation").idxmax()] = "fitted"  # its fit used up one validation claim
    t[f"set ({best})"] = own
    html_text = report.page._summary_html(t)
    n_val, n_test = int(own.eq("validation").sum()), int(own.eq("test").sum())
    assert f"The paper's <b>{n_val + n_test}</b> held-out quantitative claims ({n_val} validation, {n_test} test)" in (
        html_text
    )


def test_section_causes_gather_every_gait_row_per_model():
    t = pd.DataFrame(
        {
            "quantity": ["shared lag (rad)"] * 2,
            "why (where known)": ["a: lags 0.7 / 0.2", "a: lags 0.7 / 0.2; b: lags 0.9 / 0.6"],
        }
    )
    html_text = report.page._section_causes_html(t, ["a", "b"], "why (where known)")
    assert html_text.count("lags 0.7 / 0.2") == 1 and "<li>b: lags 0.9 / 0.6</li>" in html_text


def test_summary_says_whether_the_papers_simulation_can_hold_per_family(tmp_path, monkeypatch):
    from bcfrepl import params

    f = tmp_path / "model_selection.json"
    monkeypatch.setattr(params, "SELECTION_FILE", f)
    assert report.paper_sim_sentence() == ""  # no stored study
    fams = {
        "a": {"label": "fam-a", "verdict": {"verdict": "partly", "best_max_claim_error": 0.35}},
        "b": {"label": "fam-b", "verdict": {"verdict": "not", "best_max_claim_error": 0.81}},
    }
    f.write_text(__import__("json").dumps({"paper_sim": {"families": fams}}))
    s = report.paper_sim_sentence()
    assert "In none of them within 20 %" in s and "fam-a partly" in s and "81% off" in s
    fams["a"]["verdict"] = {"verdict": "holds", "best_max_claim_error": 0.1}
    f.write_text(__import__("json").dumps({"paper_sim": {"families": fams}}))
    assert "Yes in fam-a" in report.paper_sim_sentence()
    assert "Yes in fam-a" in report.page._summary_html(report_fixture.replication_table())


def test_opening_figure_draws_one_dot_per_claim_and_model_and_floors_a_sign_change(monkeypatch):
    import matplotlib.axes

    t = report_fixture.replication_table(True)
    ms = report.models_of(t)
    t.loc[t.index[-1], ms[0]] = -abs(t.loc[t.index[-1], "paper"])  # ours of the other sign
    drawn = []
    orig = matplotlib.axes.Axes.scatter

    def spy(self, x, y, *a, **k):
        if k.get("marker") and not (hasattr(x, "__len__") and len(x) == 0):
            drawn.append((float(y), k["marker"]))
        return orig(self, x, y, *a, **k)

    monkeypatch.setattr(matplotlib.axes.Axes, "scatter", spy)
    png = report.replication_figure(t, ms[0], floor=0.05)
    assert png is not None and report.png_size(png) is not None
    shown = {"validation", "test", "held out", "fitted"}
    n_rows = sum(report.claim_set(t, ms[0]).isin(shown))
    assert len(drawn) == n_rows * len(ms)
    assert (0.05, "v") in drawn  # the sign change sits on the floor, marked
    assert report.replication_figure(t[[c for c in t.columns if not c.startswith("verdict")]]) is None


def test_a_claim_lands_in_its_registry_section_whatever_its_label(tmp_path):
    figs, built = report_fixture.write(tmp_path, True)
    t = report_fixture.replication_table(True)
    t["section"] = "sec6_3"  # every claim declared in Sec. 6.3, whatever its label says
    t.to_csv(figs / "table_replication.csv", index=False)
    html_text = report.build(out_dir=tmp_path / "report", figures_dir=figs, build_dir=built).read_text()
    sec = html_text[html_text.index("id='sec6_3'") : html_text.index("id='replication-table'")]
    first = html_text[html_text.index("id='sec4'") : html_text.index("id='sec6_3'")]
    label = html.escape(t["quantity"].iloc[0])
    assert label in sec and f"<td>{label}</td>" not in first

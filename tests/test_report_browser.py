"""The report in a real browser: headless Chromium (Debian's package; ``make test`` installs it
when missing) opens a report built from the fixture inputs at 1280 px and reports, from its
DOM after layout, that the summary comes first, every section and every figure render (no
broken image), and nothing is wider than the viewport. A screenshot of the top of the page
goes to build/report/screenshot_fixture_1280.png.
"""

import browser_check
import pytest
import report_fixture

from bcfrepl import paths, report


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    if browser_check.find_chromium() is None:
        pytest.skip("no chromium on this machine (make test installs Debian's when apt-get can run as root)")
    tmp = tmp_path_factory.mktemp("browser")
    figs, built = report_fixture.write(tmp, with_set=True)
    index = report.build(out_dir=tmp / "report", figures_dir=figs, build_dir=built)
    shot = paths.BUILD / "report" / "screenshot_fixture_1280.png"
    shot.parent.mkdir(parents=True, exist_ok=True)
    shot.unlink(missing_ok=True)
    return browser_check.check(index, screenshot=shot), shot


def test_report_fits_1280_px_without_horizontal_scroll(rendered):
    r, _ = rendered
    assert r["innerWidth"] == 1280
    assert r["scrollWidth"] <= r["innerWidth"], r["overflowing"]
    assert r["n_overflowing"] == 0, r["overflowing"]
    assert r["inner_scroll"] == [], r["inner_scroll"]  # even the 22-column table wraps


def test_every_figure_renders(rendered):
    r, _ = rendered
    alts = sorted(i["alt"] for i in r["images"] if i["alt"] != "ours over the paper per claim")
    assert alts == sorted(report_fixture.FIGURES)
    assert len(r["images"]) == len(alts) + 1  # and the opening figure
    for i in r["images"]:
        assert i["complete"] and i["naturalWidth"] > 0, i
        assert 0 < i["width"] <= 1280, i  # the 3000 px figure is scaled into the page
    assert max(i["naturalWidth"] for i in r["images"]) == 3000


def test_summary_first_then_every_section(rendered):
    r, _ = rendered
    secs = {s["id"]: s for s in r["sections"]}
    assert "The paper's 10 held-out quantitative claims (4 validation, 6 test)" in r["summary_text"]
    expected = {s.id for s in report.SECTIONS} | {"other", "summary", "replication-table", "provenance"}
    assert expected <= set(secs)
    for s in secs.values():
        assert s["height"] > 40 and s["title"], s
    tops = [secs[i]["top"] for i in ("summary", "sec1", "sec4", "sec6_3", "other", "replication-table", "provenance")]
    assert tops == sorted(tops)
    colors = dict(c.split("=") for c in r["badge_colors"])
    assert len({colors["badge reproduced"], colors["badge partly"], colors["badge not"]}) == 3


def test_screenshot_written(rendered):
    r, shot = rendered
    assert r["screenshot"] == str(shot.resolve()) and shot.stat().st_size > 10_000
    print(f"\nchromium {r['chromium']}: two page loads in {r['seconds']} s; screenshot {shot}")


def test_report_of_make_figures_fits_1280_px(tmp_path):
    """The same checks on a report built from what `make figures` wrote (figures/, build/)."""
    if browser_check.find_chromium() is None:
        pytest.skip("no chromium on this machine (make test installs Debian's when apt-get can run as root)")
    if not (paths.FIGURES / "table_replication.csv").exists():
        pytest.skip("figures/ holds no replication table: `make figures` has not run in this clone")
    # the real build's provenance (build/durations.json, verify.json); the pages go to tmp_path
    index = report.build(out_dir=tmp_path / "report", figures_dir=paths.FIGURES, build_dir=paths.BUILD)
    r = browser_check.check(index, screenshot=paths.BUILD / "report" / "screenshot_1280.png")
    assert r["scrollWidth"] <= r["innerWidth"] == 1280 and r["n_overflowing"] == 0, r["overflowing"]
    assert r["inner_scroll"] == [], r["inner_scroll"]
    figures = sorted(f.name for f in paths.FIGURES.glob("*.png"))
    assert sorted(i["alt"] for i in r["images"]) == figures
    assert all(i["complete"] and i["naturalWidth"] > 0 for i in r["images"])
    assert r["sections"][0]["id"] == "summary" and "held-out quantitative claims" in r["summary_text"]

"""README.md and docs/*.md: their generated blocks are what the code computes now.

Every block (`<!-- BEGIN name -->`) must have a generator in scripts/update_readme.py. The
blocks computed from the replication study (recomputed here through the cache, quick
profile) must equal the generator's output; the blocks copied from figures/*.csv must equal
what the current figures/ gives (skipped, visibly, before any `make figures`); the README
stays short.
"""

import importlib.util

import pytest

from bcfrepl import paths
from bcfrepl.blocks import bodies
from bcfrepl.params import load_params
from bcfrepl.replication import cached_study, held_out_table, model_names, replication_table

_spec = importlib.util.spec_from_file_location("update_readme", paths.ROOT / "scripts" / "update_readme.py")
update_readme = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(update_readme)


def _all_blocks() -> dict[str, list[tuple[str, str]]]:
    """name -> [(page, body)] over README.md and docs/*.md."""
    out = {}
    for page in update_readme.pages():
        for name, body in bodies(page.read_text()).items():
            out.setdefault(name, []).append((page.relative_to(paths.ROOT).as_posix(), body))
    return out


@pytest.fixture(scope="module")
def table():
    studies = {
        n: cached_study(load_params(n), "quick") for n in model_names(include_uncalibrated=True)
    }  # as notebook 07
    return replication_table(studies)


def test_every_block_has_a_generator_and_the_readme_is_short():
    blocks = _all_blocks()
    assert set(blocks) <= set(update_readme.BLOCKS), set(blocks) - set(update_readme.BLOCKS)
    assert {"replication-summary", "replication", "calibration-summary", "bench", "verify", "timings"} <= set(blocks)
    assert [p for p, _ in blocks["replication-summary"]] == ["README.md", "docs/replication.md"]
    assert len((paths.ROOT / "README.md").read_text().splitlines()) <= 150


def test_replication_blocks_match_the_computation(table):
    blocks = _all_blocks()
    for page, body in blocks["replication-summary"]:
        assert body == update_readme.replication_summary(table), page
    for page, body in blocks["replication"]:
        assert body == update_readme.replication_block(table), page


def test_calibration_block_matches_the_computation(tmp_path, monkeypatch):
    studies = {n: cached_study(load_params(n), "quick") for n in ("uncalibrated", "calibrated")}  # as notebook 04
    (tmp_path / "figures").mkdir()
    held_out_table(studies).to_csv(tmp_path / "figures" / "table_calibration_held_out.csv", index=False)
    monkeypatch.setattr(update_readme, "FIG", tmp_path / "figures")
    expected = update_readme.calibration_summary()
    for page, body in _all_blocks()["calibration-summary"]:
        assert body == expected, page


@pytest.mark.parametrize("name", sorted(update_readme.FIGURE_SOURCES))
def test_blocks_from_figures_match_their_committed_data(name, monkeypatch):
    """Every clone checks these blocks against their data: the committed copy of the figures/ file
    (tests/fixtures/figures/, refreshed by `make readme`), and where figures/ has the file, the
    copy must be it."""
    source = update_readme.FIGURE_SOURCES[name]
    snap = update_readme.SNAPSHOT / source
    assert snap.exists(), f"{snap} missing: run `make figures` then `make readme`"
    fig = paths.FIGURES / source
    if fig.exists():
        assert fig.read_bytes() == snap.read_bytes(), f"{snap.name} is older than figures/: run `make readme`"
    monkeypatch.setattr(update_readme, "FIG", update_readme.SNAPSHOT)
    made = update_readme.BLOCKS[name]()
    assert made is not None and "|" in made
    for page, body in _all_blocks()[name]:
        assert body == made, f"{page}: run `make readme`"


def test_make_readme_refreshes_the_committed_copies(tmp_path, monkeypatch):
    figs, snap = tmp_path / "figures", tmp_path / "snapshot"
    figs.mkdir()
    (figs / "sec5_1_trpo_gaits.csv").write_text("F_d (N),F_a ours (N)\n1.8,1.75\n")
    monkeypatch.setattr(update_readme, "FIG", figs)
    monkeypatch.setattr(update_readme, "SNAPSHOT", snap)
    assert update_readme.snapshot_sources() == ["sec5_1_trpo_gaits.csv"]
    assert (snap / "sec5_1_trpo_gaits.csv").read_text() == (figs / "sec5_1_trpo_gaits.csv").read_text()
    monkeypatch.setattr(update_readme, "FIG", snap)
    assert update_readme.BLOCKS["trpo-gaits"]().splitlines()[-1].split() == ["|", "1.8", "|", "1.75", "|"]


def test_multi_seed_block_matches_the_stored_study():
    stored = paths.DATA / "physics" / "multi_seed_paper_sim.json"
    if not stored.exists():
        pytest.skip("data/physics/multi_seed_paper_sim.json is written by bcfrepl.selection.search.multi_seed_study")
    expected = update_readme.BLOCKS["multi-seed-paper-sim"]()
    for page, body in _all_blocks()["multi-seed-paper-sim"]:
        assert body == expected, f"{page}: run `make readme`"


def test_summary_counts_the_held_out_claims_only(table):
    from bcfrepl.report import claim_set

    body = update_readme.replication_summary(table)
    ms = [c[len("verdict (") : -1] for c in table if c.startswith("verdict (")]
    held = [s for s in ("validation", "test", "held out") if any((claim_set(table, m) == s).any() for m in ms)]
    header = next(line for line in body.splitlines() if line.startswith("| model |"))
    for s in held:
        assert f"| {s}: independent quantities (claims) |" in header
    for m in ms:
        sets = claim_set(table, m)  # a model's own sets: a fit may have used a held-out claim up
        row = next(line for line in body.splitlines() if line.startswith(f"| {m} |"))
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        for s, cell in zip(held, cells):
            quantities, claims = cell.split(" (")
            counts, _, n = claims.removesuffix(" claims)").partition(" of ")
            assert [int(x) for x in counts.split("/")] == [
                ((sets == s) & (table[f"verdict ({m})"] == v)).sum() for v in ("reproduced", "partly", "not")
            ], (m, s)
            assert int(n) == (sets == s).sum()
            q_counts, _, q_n = quantities.partition(" of ")
            n_groups = table.loc[sets == s, f"quantity ({m})"].nunique()
            assert int(q_n) == n_groups and sum(int(x) for x in q_counts.split("/")) == n_groups


def test_the_paper_numbers_block_is_bcfrepl_paper():
    for page, body in _all_blocks()["paper-numbers"]:
        assert body == update_readme.paper_numbers(), f"{page}: run `make readme`"


def test_blocks_read_a_table_with_validation_and_test_sets():
    """The contract with the model-selection tables: a `set` column (fitted, derived, by
    construction, validation, test) splits the counts; without it `kind` decides."""
    import sys

    sys.path.insert(0, str(paths.ROOT / "tests"))
    import report_fixture

    t = report_fixture.replication_table(with_set=True)
    body = update_readme.replication_summary(t)
    assert (
        "| model | validation: independent quantities (claims) | test: independent quantities (claims) "
        "| fitted: claims |" in body
    )
    assert "| inertia | 2 / 1 / 0 of 3 (3 / 0 / 1 of 4 claims) |" in body  # the two fin tracks: one quantity
    full = update_readme.replication_block(t)
    assert "| set " in full.splitlines()[2] or " set " in full.splitlines()[2]
    assert "by construction" in full
    body = update_readme.replication_summary(report_fixture.replication_table(with_set=False))
    assert "| model | held out: independent quantities (claims) | fitted: claims |" in body


def test_timings_block_shows_the_wall_clock_lanes_and_cache(tmp_path, monkeypatch):
    import json

    monkeypatch.setattr(update_readme, "BUILD", tmp_path)
    rec = {"profile": "quick", "seed": 0, "durations": {"03_1_trpo": 245.6, "07_conclusions": 3.3}}
    (tmp_path / "durations.json").write_text(json.dumps(rec))
    old = update_readme.timings_block()
    assert "whether results came from the cache is not recorded" in old and "wall clock" not in old
    assert "| **all 2** | **249** |" in old
    rec.update(jobs=2, wall_s=230.4, cache_entries_at_start=0)
    (tmp_path / "durations.json").write_text(json.dumps(rec))
    new = update_readme.timings_block()
    assert "from an empty cache" in new and "| **wall clock, 2 lanes** | **230** |" in new
    rec["cpu_s"] = {"03_1_trpo": 410.2, "07_conclusions": 2.1}
    (tmp_path / "durations.json").write_text(json.dumps(rec))
    cpu = update_readme.timings_block()
    assert "| notebook | seconds | CPU seconds |" in cpu and "| `03_1_trpo` | 246 | 410 |" in cpu
    assert "| **all 2** | **249** | **412** |" in cpu and "| **wall clock, 2 lanes** | **230** | |" in cpu
    assert "speed" not in cpu
    rec["probe_us_per_step"] = {"start": 14.21, "end": 23.6}
    (tmp_path / "durations.json").write_text(json.dumps(rec))
    assert "was 14.2 µs before the suite and 23.6 µs after" in update_readme.timings_block()

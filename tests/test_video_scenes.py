"""The video analysis on scenes without blue water, drawn by the independent generator (docs/video.md).

``fishgen.SceneSet(SCENES_TEST_SEED)`` is the held-out set (the analysis was developed on
``SCENES_TUNE_SEED``): grey, white-tiled, green, turbid, back-lit and dark floors, exposure
drift, walls, hands, a second swimmer, grayscale files and swimmers holding station in a flow.
``bcfrepl video scenes`` analyses all of it and saves the rows and the docs' block; here the
block is held to the saved rows, and a declared subset (one clip per floor kind, station holding
among them) is analysed afresh on every run and held to the targets. The whole set is re-run
under ``make test-all`` and must reproduce the saved verdict of every clip.
"""

from __future__ import annotations

import json
import warnings

import pytest

from bcfrepl import blocks, paths
from bcfrepl.params import load_params
from bcfrepl.video import accuracy
from bcfrepl.video.fishgen import SCENE_RECIPES, SCENES_TEST_SEED, SCENES_TUNE_SEED


def _first_of_each_kind() -> tuple:
    """The declared subset: the first recipe of every floor kind, and the first holding station."""
    out, seen = [], set()
    for i, r in enumerate(SCENE_RECIPES):
        if r["floor"] not in seen:
            seen.add(r["floor"])
            out.append(i)
    out.append(next(i for i, r in enumerate(SCENE_RECIPES) if r.get("scene", {}).get("station_holding")))
    return tuple(sorted(set(out)))


SUBSET = _first_of_each_kind()


def _saved() -> dict:
    return json.loads((paths.DATA / "video" / accuracy.SCENES_JSON).read_text())


def test_sets_are_apart_and_the_subset_covers_every_kind_of_floor():
    assert SCENES_TEST_SEED != SCENES_TUNE_SEED
    assert {SCENE_RECIPES[i]["floor"] for i in SUBSET} == {r["floor"] for r in SCENE_RECIPES}
    assert any(SCENE_RECIPES[i].get("scene", {}).get("station_holding") for i in SUBSET)


def test_docs_block_is_the_generated_one():
    doc = _saved()
    text = blocks.read_file(paths.ROOT / "docs" / "video.md", accuracy.SCENES_BLOCK)
    assert text == accuracy.scenes_markdown(doc), "docs/video.md: run `bcfrepl video scenes` (the block is stale)"
    assert len(doc["results"]["scenes"]["rows"]) == len(SCENE_RECIPES)


@pytest.fixture(scope="module")
def subset_rows(tmp_path_factory):
    return accuracy.rows_scenes(
        SCENES_TEST_SEED, SUBSET, workdir=tmp_path_factory.mktemp("scenes"), params=load_params("default")
    )


#: the clips of the held-out set that missed targets in the saved run, and the quantities they
#: missed ('error': the analysis stopped); a clip of the subset missing anything else fails, one
#: that now meets a target it missed is reported (a warning: update this list and the saved run)
ALL_FIVE = {"tail_beat_hz", "speed_cm_s", "track_wavelength_cm", "body_wavelength_cm", "amplitude_cm"}
EXPECTED_MISSES = {
    2: ALL_FIVE,
    5: ALL_FIVE,
    7: {"error"},
    10: {"amplitude_cm"},
    13: {"body_wavelength_cm", "amplitude_cm"},
    18: ALL_FIVE,
}


def test_the_expected_misses_are_the_saved_runs():
    """The fixed list above is the saved run's (regenerating the run means reviewing the list)."""
    rows = _saved()["results"]["scenes"]["rows"]
    saved = {i: accuracy.missed_quantities(r) for i, r in enumerate(rows) if accuracy.missed_quantities(r)}
    assert saved == EXPECTED_MISSES


@pytest.mark.parametrize("i", SUBSET)
def test_the_subset_meets_the_targets_but_the_known_misses(i, subset_rows):
    """A clip meets every target but those listed in EXPECTED_MISSES; a new miss fails, a known
    miss that is now met is reported."""
    row = subset_rows[SUBSET.index(i)]
    missed = accuracy.missed_quantities(row)
    expected = EXPECTED_MISSES.get(i, set())
    new = missed - expected
    assert not new, "new misses: " + "; ".join(b for b in accuracy.failures([row], []) if any(q in b for q in new))
    fixed = expected - missed
    if fixed:
        warnings.warn(
            f"{row['clip']}: now meets {sorted(fixed)} (missed in the saved run): update EXPECTED_MISSES", stacklevel=1
        )


def test_both_polarities_and_both_methods_are_found_from_the_data(subset_rows):
    methods = {(r.get("segmentation"), r.get("polarity")) for r in subset_rows}
    assert ("luma", "dark") in methods and ("luma", "light") in methods
    assert any(m == "chroma" for m, _ in methods)  # coloured water


@pytest.mark.slow
def test_the_whole_set_reproduces_the_saved_verdicts(tmp_path):
    rows = accuracy.rows_scenes(SCENES_TEST_SEED, None, workdir=tmp_path, params=load_params("default"))
    saved = _saved()["results"]["scenes"]["rows"]
    for r, s in zip(rows, saved):
        assert bool(accuracy.failures([r], [])) == bool(accuracy.failures([s], [])), r["clip"]

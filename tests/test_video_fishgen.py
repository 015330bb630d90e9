"""Video analysis on footage it was not built from (paper Sec. 5.2, Fig. 6).

The independent generator (``bcfrepl.video.fishgen``: OpenCV-drawn swimmers, truth from its
equations) is checked first: that it shares no code with the analysis or the MuJoCo
renderer, that its truth follows from its equations, that it is seeded; that its default
scene draws the frames it drew before its other scenes existed, that those scenes (floors
without blue, occluders, a second swimmer, grayscale, station holding, exposure drift, haze,
a translucent fin, a shadow) draw what their fields declare, and that its ``SceneSet``s cover
them. Then the held-out
set of 40 of its clips (``ClipSet(TEST_SEED, 40)``; the analysis was tuned on seed 1; seed 2
and 3 were spent on earlier held-out runs, see fishgen.TEST_SEED) is
analysed with the defaults and held to the accuracy targets: tail-beat frequency and speed
within 3 %, fin-track wavelength within 5 %, body wavelength and amplitude within 10 %,
fin-track ratios between clips within 5 %, no nulls. Low resolution (800x450) and 3 - 4.7
tail beats per clip keep it to about a minute and a half; ``bcfrepl video accuracy`` runs the same at
1280x720 with our MuJoCo renders for the docs' table, which the last test checks is the
one the saved rows produce. Then the options: markers, body modes, nulls with reasons.
"""

from __future__ import annotations

import ast
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bcfrepl import blocks, paths
from bcfrepl.cli import main
from bcfrepl.params import load_params
from bcfrepl.video import accuracy
from bcfrepl.video.fishgen import (
    FLOOR_BODY_BGR,
    FLOOR_HAZE,
    FLOORS,
    OCCLUDERS,
    SCENE_RECIPES,
    SCENES_TEST_SEED,
    SCENES_TUNE_SEED,
    TEST_SEED,
    TUNE_SEED,
    ClipSet,
    Scene,
    SceneSet,
    Swimmer,
    render,
    scene_truth,
)

FISHGEN = Path(accuracy.__file__).with_name("fishgen.py")
FOOTAGE = Path(accuracy.__file__).with_name("footage")


def _imports(path: Path) -> tuple[set, set]:
    """(top-level modules imported, relative modules imported) of a file."""
    mods, rel = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            (rel if node.level else mods).add((node.level, node.module) if node.level else node.module.split(".")[0])
    return mods, rel


def test_generator_shares_no_code_with_the_analysis():
    """The generators (bcfrepl/video/footage/) import only the standard library, numpy and
    OpenCV, and one another; fishgen.py only re-exports them."""
    allowed = {"__future__", "json", "math", "dataclasses", "pathlib", "types", "numpy", "cv2"}
    for f in sorted(FOOTAGE.glob("*.py")):
        mods, rel = _imports(f)
        assert mods <= allowed, (f.name, mods)
        assert all(level == 1 and (FOOTAGE / f"{m}.py").is_file() for level, m in rel), (f.name, rel)
    mods, rel = _imports(FISHGEN)
    assert mods <= {"__future__"} and all(level == 1 and m.startswith("footage.") for level, m in rel), rel
    assert TEST_SEED != TUNE_SEED


def test_generator_truth_follows_from_its_equations():
    sw = Swimmer(body_length_cm=40, wavelength_cm=25, speed_cm_s=18, freq_hz=1.2, tail_amp_cm=3.0)
    T = np.arange(0, 2.5, 1 / 240)
    P = np.array([sw.centreline_cm(t, 400)[1] for t in T])  # (T, n, 2), body frame
    lengths = np.linalg.norm(np.diff(P, axis=1), axis=2).sum(axis=1)
    np.testing.assert_allclose(lengths, 40.0, rtol=2e-4)  # inextensible: s is the arclength
    np.testing.assert_allclose(P[:, 0, 0], 18 * T, atol=1e-9)  # the nose advances at U
    # the fin tip's lateral excursion is A_tail, its phase falls 2 pi per lambda of arclength
    w = 2 * np.pi * 1.2
    X = np.stack([np.cos(w * T), np.sin(w * T), np.ones_like(T)], 1)
    coef = np.linalg.lstsq(X, P[:, :, 1], rcond=None)[0]
    amp, ph = np.hypot(coef[0], coef[1]), np.unwrap(np.arctan2(coef[1], coef[0]))
    assert amp[-1] == pytest.approx(3.0, rel=1e-6)
    s = np.linspace(0, 40, 400)
    assert np.polyfit(s, ph, 1)[0] == pytest.approx(2 * np.pi / 25, rel=1e-6)
    # the fin tip advances U / f per tail beat
    per = int(240 / 1.2)
    assert P[per, -1, 0] - P[0, -1, 0] == pytest.approx(15.0, rel=1e-3)
    assert sw.truth()["track_wavelength_cm"] == pytest.approx(15.0)
    with pytest.raises(ValueError, match="too steep"):
        Swimmer(wavelength_cm=15, tail_amp_cm=6).centreline_cm(0.0)


def test_generator_is_seeded(tmp_path):
    sw, sc = ClipSet(TUNE_SEED, 1, width_px=160, height_px=90).clip(0)
    sc = Scene(**{**sc.__dict__, "duration_s": 0.2, "codec": "MJPG"})
    frames = []
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        f = tmp_path / f"{name}.avi"
        render(sw, Scene(**{**sc.__dict__, "seed": seed}), f)
        import cv2

        cap = cv2.VideoCapture(str(f))
        frames.append([cap.read()[1] for _ in range(6)])
    assert all(np.array_equal(x, y) for x, y in zip(frames[0], frames[1]))
    assert not all(np.array_equal(x, y) for x, y in zip(frames[0], frames[2]))
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["cm_per_px"] > 0 and doc["truth"]["body_wavelength_cm"] == sw.wavelength_cm


def test_clip_set_covers_the_issues_ranges():
    cs = ClipSet(TEST_SEED, 40)
    sws = [cs.clip(i)[0] for i in range(40)]
    L = [s.body_length_cm for s in sws]
    lam = [s.wavelength_cm for s in sws]
    U = [s.speed_cm_s for s in sws]
    f = [s.freq_hz for s in sws]
    hd = [s.heading_deg for s in sws]
    assert 30 <= min(L) and max(L) <= 60 and 15 <= min(lam) and max(lam) <= 60
    assert 5 <= min(U) and max(U) <= 45 and 0.7 <= min(f) and max(f) <= 1.6 and 0 <= min(hd) and max(hd) <= 360
    assert max(L) - min(L) > 20 and max(lam) - min(lam) > 30 and max(U) - min(U) > 30 and max(hd) - min(hd) > 270
    kinds = {s.kind for s in sws}
    assert kinds == {"continuous", "chain"}
    with_markers = [s for s in sws if s.head_marker or s.tail_marker]
    assert 10 <= len(with_markers) <= 30
    assert len({s.head_marker for s in with_markers} | {s.tail_marker for s in with_markers}) >= 4


# --- the generator's scenes ----------------------------------------------------------------
#: sha256 of the uint8 frames the generator hands to the writer, computed from fishgen as it was
#: before the scenes without blue were added (the default scene must still draw them exactly)
DEFAULT_FRAME_SHA256 = {
    (TUNE_SEED, 2, 160, 90): "93c212331ef42ee88b6161404fe994bddd62c5a447498ca6aded214075a61a81",
    (TEST_SEED, 3, 320, 180): "6b0026c9f742422347131c631791bb35ecac558dfcd0463fa5b723281318f60c",
}


class _FrameRecorder:
    """Stands in for cv2.VideoWriter: keeps the frames (no codec between them and the test)."""

    last = None

    def __init__(self, path, fourcc, fps, size, isColor=True):  # noqa: N803 (OpenCV's name)
        self.frames, self.is_color, self.size = [], isColor, size
        _FrameRecorder.last = self

    def isOpened(self):  # noqa: N802
        return True

    def write(self, frame):
        self.frames.append(np.array(frame))

    def release(self):
        pass


def _frames(monkeypatch, tmp_path, sw, sc, name="clip"):
    import cv2

    monkeypatch.setattr(cv2, "VideoWriter", _FrameRecorder)
    doc = render(sw, sc, tmp_path / f"{name}.mp4")
    monkeypatch.undo()
    return _FrameRecorder.last, doc


def _sha(frames) -> str:
    import hashlib

    h = hashlib.sha256()
    for f in frames:
        h.update(np.ascontiguousarray(f).tobytes())
    return h.hexdigest()


def _quiet(sc: Scene, **kw) -> Scene:
    """No noise, glints, ripples or caustics: what the test measures is what was drawn."""
    return replace(sc, noise_sigma=0.0, glints=0, ripple_px=0.0, caustics=0.0, **kw)


def test_default_scene_draws_the_frames_it_always_drew(monkeypatch, tmp_path):
    for (seed, i, w, h), want in DEFAULT_FRAME_SHA256.items():
        sw, sc = ClipSet(seed, max(i + 1, 3), w, h).clip(i)
        rec, doc = _frames(monkeypatch, tmp_path, sw, replace(sc, duration_s=0.5))
        assert len(rec.frames) == 15 and rec.is_color
        assert _sha(rec.frames) == want, f"ClipSet({seed}) clip {i} at {w}x{h}: the default scene's frames changed"
        assert doc["truth"] == sw.truth() and "nuisances" not in doc and "second_swimmer" not in doc


def _blueness(frame) -> float:
    f = frame.reshape(-1, 3).astype(float)
    return float(np.median((f[:, 0] - np.maximum(f[:, 1], f[:, 2])) / (f.sum(1) + 1e-9)))


@pytest.mark.parametrize("floor", FLOORS)
def test_every_floor_renders_deterministically_and_only_blue_tiles_are_blue(floor, monkeypatch, tmp_path):
    sw = Swimmer(body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0, heading_deg=30)
    tone = next(iter(FLOOR_BODY_BGR[floor].values()))[0]
    sc = Scene(width_px=320, height_px=180, duration_s=0.3, floor=floor, seed=7)
    sw = replace(sw, body_bgr=tone)
    a, doc = _frames(monkeypatch, tmp_path, sw, sc, "a")
    b, _ = _frames(monkeypatch, tmp_path, sw, sc, "b")
    c, _ = _frames(monkeypatch, tmp_path, sw, replace(sc, seed=8), "c")
    assert _sha(a.frames) == _sha(b.frames) and _sha(a.frames) != _sha(c.frames)
    blue = [_blueness(f) for f in a.frames]
    if floor == "blue_tiles":
        assert min(blue) > 0.1
    else:
        assert max(blue) <= 0.01, (floor, max(blue))
        assert doc["nuisances"]["floor"] == floor
    grey = np.array([f.astype(float).mean(2) for f in a.frames])
    med = float(np.median(grey))
    if floor == "backlit":  # a dark silhouette on near-white
        assert med > 200 and np.percentile(grey, 1) < 0.5 * med
    if floor == "dark":  # a light body is the bright object
        assert med < 60 and np.percentile(grey, 99) > 3 * med


def test_haze_takes_the_declared_share_of_the_swimmers_contrast(monkeypatch, tmp_path):
    sw = Swimmer(
        body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0, body_bgr=(40, 45, 50)
    )
    sc = _quiet(Scene(width_px=320, height_px=180, duration_s=0.2, floor="turbid", seed=3))
    assert sc.effective_haze() == FLOOR_HAZE["turbid"] > 0
    f = {
        h: _frames(monkeypatch, tmp_path, sw, replace(sc, haze=h), f"h{h}")[0].frames[3].astype(float)
        for h in (0, 0.2, 0.6)
    }
    d2, d6 = f[0] - f[0.2], f[0] - f[0.6]
    on = np.abs(d6) > 20  # on the body: (clear - hazy) = haze (clear - water)
    assert on.sum() > 200 and abs(np.median(d6[on] / d2[on]) - 3.0) < 0.15
    assert np.abs(d6[~on]).max() <= 20 and np.median(np.abs(d6[~on])) == 0  # the water is not changed


def test_translucent_fin_and_shadow(monkeypatch, tmp_path):
    """A fin of opacity o keeps o of the body's contrast there and nothing changes elsewhere; a
    shadow only darkens, by at most its declared darkness, and leaves the swimmer as drawn."""
    sw = Swimmer(
        body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0, body_bgr=(60, 60, 62)
    )
    sc = _quiet(Scene(width_px=320, height_px=180, duration_s=0.2, floor="backlit", seed=3, blur_subframes=1))
    f = {
        o: _frames(monkeypatch, tmp_path, sw, replace(sc, fin_opacity=o), f"o{o}")[0].frames[3].astype(float)
        for o in (1.0, 0.5)
    }
    water = _frames(monkeypatch, tmp_path, replace(sw, body_bgr=(0, 0, 0)), replace(sc, fin_opacity=1e-9), "w")[0]
    d = np.abs(f[1.0] - f[0.5]).max(-1)
    fin = d > 20
    assert fin.sum() > 20 and (d > 0).sum() < 2.5 * fin.sum()  # only the fin (and its edge) changes
    # at the fin: translucent = water + o (opaque - water), so (translucent - water) / (opaque - water) = o
    w = water.frames[3].astype(float)
    ratio = (f[0.5] - w)[fin] / (f[1.0] - w)[fin]
    assert abs(np.median(ratio) - 0.5) < 0.05
    plain, _ = _frames(monkeypatch, tmp_path, sw, replace(sc, floor="grey"), "p")
    shaded, doc = _frames(monkeypatch, tmp_path, sw, replace(sc, floor="grey", shadow_cm=12.0), "s")
    a, b = plain.frames[3].astype(float), shaded.frames[3].astype(float)
    assert np.all(b <= a + 1) and np.all(b >= a * (1 - doc["nuisances"]["shadow"]["darkness"]) - 1)
    assert ((a - b).max(-1) > 15).sum() > 100  # a visible shadow
    import cv2

    other = _frames(monkeypatch, tmp_path, replace(sw, body_bgr=(200, 200, 200)), replace(sc, floor="grey"), "q")[0]
    body = (np.abs(a - other.frames[3]).max(-1) > 30).astype(np.uint8)
    inner = cv2.erode(body, np.ones((3, 3), np.uint8)).astype(bool)
    assert inner.sum() > 100 and np.abs(a - b)[inner].max() <= 1  # the swimmer lies over its shadow


def test_grayscale_clip_is_a_monochrome_stream(tmp_path):
    import cv2

    sw = Swimmer(
        body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0, body_bgr=(45, 110, 200)
    )
    f = tmp_path / "g.mp4"
    doc = render(sw, Scene(width_px=320, height_px=180, duration_s=0.3, floor="green", grayscale=True, seed=2), f)
    cap = cv2.VideoCapture(str(f))
    n = 0
    while True:
        ok, fr = cap.read()
        if not ok:
            break
        n += 1
        assert np.array_equal(fr[..., 0], fr[..., 1]) and np.array_equal(fr[..., 0], fr[..., 2])
    assert n == doc["n_frames"] == 9 and "isColor=False" in doc["nuisances"]["grayscale_stream"]


def _centroid_path(frames, level=128):
    c = []
    for fr in frames:
        ys, xs = np.nonzero(fr.astype(float).mean(2) < level)
        c.append((xs.mean(), ys.mean()))
    return np.array(c)


def test_station_holding_keeps_the_nose_in_place_and_records_the_flow(monkeypatch, tmp_path):
    sw = Swimmer(
        body_length_cm=40,
        wavelength_cm=30,
        speed_cm_s=25,
        freq_hz=1.25,
        tail_amp_cm=3.0,
        heading_deg=200,
        body_bgr=(60, 60, 62),
    )
    sc = _quiet(Scene(width_px=320, height_px=180, duration_s=2.4, floor="backlit", seed=4, blur_subframes=1))
    held, doc = _frames(monkeypatch, tmp_path, sw, replace(sc, station_holding=True, surge_cm=1.5), "held")
    free, doc_free = _frames(monkeypatch, tmp_path, sw, sc, "free")
    t = doc["truth"]
    assert t["station_holding"] and t["flow_speed_cm_s"] == t["speed_through_water_cm_s"] == t["speed_cm_s"] == 25
    assert t["track_wavelength_cm"] == pytest.approx(25 / 1.25) and t["track_wavelength_over_ground_cm"] is None
    assert abs(t["ground_speed_cm_s"]) <= 2 * np.pi * 1.5 / 3.0  # the surge's fastest (period >= 3 s)
    assert "station_holding" not in doc_free["truth"]
    # the silhouette's centroid: in place (within the surge and the body's sway) while held,
    # carried U t = 60 cm across the view while free
    for rec, d, lo_cm, hi_cm in ((held, doc, 0, 6), (free, doc_free, 50, 70)):
        c = _centroid_path(rec.frames)
        moved_cm = np.hypot(*(c[-1] - c[0])) * d["cm_per_px"]
        assert lo_cm <= moved_cm <= hi_cm, moved_cm


def test_second_swimmer_is_smaller_apart_and_has_its_own_truth(monkeypatch, tmp_path):
    sw, sc = SceneSet(SCENES_TUNE_SEED).clip(5)
    assert sc.second_swimmer
    rec, doc = _frames(monkeypatch, tmp_path, sw, replace(sc, width_px=400, height_px=225, duration_s=0.6))
    s2 = doc["second_swimmer"]
    assert doc["truth"] == sw.truth()  # the main swimmer's
    assert 0.45 <= s2["body_length_ratio"] <= 0.7 and s2["truth"]["body_length_cm"] < sw.body_length_cm
    assert s2["truth"]["tail_beat_hz"] == s2["swimmer"]["freq_hz"] and s2["min_gap_to_main_cm"] > 2.0
    assert doc["nuisances"]["second_swimmer_side"] in ("left", "right", "top", "bottom")


@pytest.mark.parametrize("occluder", ["wall", "hand"])
def test_occluders_stay_clear_of_the_swimmer(occluder, monkeypatch, tmp_path):
    import cv2

    sw = Swimmer(body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0, heading_deg=75)
    sc = _quiet(Scene(width_px=320, height_px=180, duration_s=2.0, floor="grey", occluder=occluder, seed=5))
    rec, doc = _frames(monkeypatch, tmp_path, replace(sw, body_bgr=(60, 60, 62)), sc, "a")
    alt, _ = _frames(monkeypatch, tmp_path, replace(sw, body_bgr=(200, 200, 200)), sc, "b")
    occ = doc["nuisances"]["occluder"]
    # the separation along the side's axis, every frame: a lower bound of the distance
    gap_cm = 4.0 if occluder == "hand" else 2.0
    assert occ["min_gap_to_swimmer_cm"] >= gap_cm - 1e-6
    # and in the pixels: the swimmer is where the two body colours differ; the occluder, for the
    # hand, what changes from the first frame and is not the swimmer, for the wall its band
    body = [np.any(a != b, axis=-1) for a, b in zip(rec.frames, alt.frames)]
    edge = {"left": np.s_[:, :3], "right": np.s_[:, -3:], "top": np.s_[:3, :], "bottom": np.s_[-3:, :]}[occ["side"]]
    nearest_px = []
    for k, (fr, sm) in enumerate(zip(rec.frames, body)):
        if occluder == "hand":
            mask = np.any(fr != rec.frames[0], axis=-1) & ~sm & ~body[0]
        else:
            mask = np.zeros(sm.shape, bool)
            n = int(occ["in_view_cm"] / doc["cm_per_px"])
            mask[
                {"left": np.s_[:, :n], "right": np.s_[:, -n:], "top": np.s_[:n, :], "bottom": np.s_[-n:, :]}[
                    occ["side"]
                ]
            ] = True
        if mask.sum() > 20 and sm.any():
            dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
            nearest_px.append(float(dist[sm].min()))
        if k == len(rec.frames) // 2 and occluder == "hand":
            assert mask[edge].sum() > 5  # in view, across the frame's edge on its side
    assert len(nearest_px) > 10 and min(nearest_px) * doc["cm_per_px"] >= 0.8 * gap_cm
    if occluder == "hand":
        assert occ["deepest_in_view_cm"] > 10 and 0 < occ["in_view_s"][0] < occ["in_view_s"][1] < 2.0 + 0.6
    else:
        assert occ["kind"] in ("wall", "lane_rope") and occ["band_cm"] >= 10


def test_exposure_drift_scales_the_whole_frame(monkeypatch, tmp_path):
    sw = Swimmer(body_length_cm=40, wavelength_cm=30, speed_cm_s=15, freq_hz=1.2, tail_amp_cm=3.0)
    sc = _quiet(Scene(width_px=320, height_px=180, duration_s=2.0, floor="grey", seed=6))
    base, _ = _frames(monkeypatch, tmp_path, sw, sc, "base")
    rec, doc = _frames(monkeypatch, tmp_path, sw, replace(sc, exposure_drift=0.2), "drift")
    g = np.array(doc["nuisances"]["exposure_gain_bgr"])
    assert g.shape == (len(rec.frames), 3) and np.abs(g - 1).max() <= 0.2 * 1.25 + 1e-6 and np.ptp(g[:, 1]) > 0.1
    for i in (0, len(rec.frames) // 2, len(rec.frames) - 1):
        ratio = np.median(rec.frames[i].reshape(-1, 3).astype(float), 0) / np.median(base.frames[i].reshape(-1, 3), 0)
        np.testing.assert_allclose(ratio, g[i], rtol=0.02)


def test_scene_sets_are_declared_seeded_and_cover_every_kind():
    assert len({TUNE_SEED, TEST_SEED, 2, 3, SCENES_TUNE_SEED, SCENES_TEST_SEED}) == 6
    test, tune = SceneSet(SCENES_TEST_SEED), SceneSet(SCENES_TUNE_SEED)
    clips = test.clips()
    assert len(clips) == len(SCENE_RECIPES) == test.n and clips == SceneSet(SCENES_TEST_SEED).clips()
    assert [c[0] for c in clips] != [c[0] for c in tune.clips()]
    scenes = [sc for _, sc in clips]
    assert {sc.floor for sc in scenes} == set(FLOORS)
    assert {sc.occluder for sc in scenes} == set(OCCLUDERS)
    for flag in ("second_swimmer", "grayscale", "station_holding"):
        assert any(getattr(sc, flag) for sc in scenes), flag
    assert any(sc.exposure_drift > 0 for sc in scenes) and any(sc.vignette > 0 for sc in scenes)
    assert any(sc.fin_opacity < 1 for sc in scenes) and any(sc.shadow_cm > 0 for sc in scenes)
    assert any(sc.floor == "dark" and sw.kind == "chain" and min(sw.body_bgr) > 150 for sw, sc in clips)
    assert any(sc.floor == "backlit" and sw.kind == "continuous" and max(sw.body_bgr) < 100 for sw, sc in clips)
    for sw, sc in clips:
        assert 640 <= sc.width_px <= 800 and sc.width_px * 9 == sc.height_px * 16
        assert 3.0 - 1e-9 <= sc.duration_s * sw.freq_hz <= 4.0
        assert sw.body_bgr in [c for tones in FLOOR_BODY_BGR[sc.floor].values() for c in tones]

    # the docs name the seeds' roles with their values
    doc = (paths.ROOT / "docs" / "video.md").read_text()
    assert f"`SceneSet(SCENES_TUNE_SEED)` ({SCENES_TUNE_SEED})" in doc
    assert f"`SceneSet(SCENES_TEST_SEED)` ({SCENES_TEST_SEED}) is held out" in doc


@pytest.mark.parametrize("i", range(len(SCENE_RECIPES)))
def test_every_recipe_renders(i, monkeypatch, tmp_path):
    """Each recipe of the sets, drawn small and short (the nuisances' geometry included)."""
    sw, sc = SceneSet(SCENES_TUNE_SEED).clip(i)
    sc = replace(sc, width_px=320, height_px=180, duration_s=0.4)
    rec, doc = _frames(monkeypatch, tmp_path, sw, sc)
    assert len(rec.frames) == doc["n_frames"] == 12 and rec.is_color == (not sc.grayscale)
    assert all(f.shape == ((180, 320) if sc.grayscale else (180, 320, 3)) for f in rec.frames)
    assert doc["truth"] == scene_truth(sw, sc) and json.dumps(doc, allow_nan=False)


def test_scene_set_renders_its_clips_with_their_truth(tmp_path):
    ss = SceneSet(SCENES_TUNE_SEED, 2, 320, 180, scene={"duration_s": 0.2})
    out = ss.render(tmp_path)
    assert [p.name for p, _ in out] == [f"scenes_s{SCENES_TUNE_SEED}_{i:02d}.mp4" for i in range(2)]
    for (p, doc), (sw, sc) in zip(out, ss.clips()):
        assert p.exists() and json.loads(p.with_suffix(".json").read_text()) == json.loads(json.dumps(doc))
        assert doc["truth"] == scene_truth(sw, sc) and doc["scene"]["floor"] == sc.floor


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    d = tmp_path_factory.mktemp("fishgen")
    rows = accuracy.rows_fishgen(TEST_SEED, 40, 800, 450, workdir=d, params=load_params("default"))
    return rows, accuracy.ratio_rows(rows, "fishgen")


@pytest.mark.slow  # 40 rendered and analysed clips; tests/test_video_scenes.py checks a held-out subset in make test
def test_held_out_clips_meet_the_targets(held_out):
    rows, ratios = held_out
    assert len(rows) == 40
    bad = accuracy.failures(rows, ratios)
    assert not bad, "\n".join(bad)
    assert all(r["body_mode"] == "continuous" for r in rows)  # none of them is our robot


def test_docs_table_is_the_generated_one():
    """The docs' accuracy block is what ``render_block`` makes of the saved rows (no hand edits),
    and it names both generators, every quantity and the worst clip."""
    doc = json.loads((paths.DATA / "video" / "accuracy.json").read_text())
    text = accuracy.render_block(doc)
    for p in (Path(accuracy.__file__).with_name("README.md"), paths.ROOT / "docs" / "video.md"):
        assert blocks.read_file(p, accuracy.BLOCK) == text, f"{p}: run `bcfrepl video accuracy` (the block is stale)"
    assert set(doc["results"]) == {"fishgen", "mujoco"}
    assert len(doc["results"]["fishgen"]["rows"]) >= 40
    for label in accuracy.LABELS.values():
        assert text.count(f"| {label} |") == 2


# --- options ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def marked_clip(tmp_path_factory):
    """A continuous swimmer with white head and yellow tail markers, heading 160 deg, slow."""
    d = tmp_path_factory.mktemp("marked")
    sw = Swimmer(
        body_length_cm=45,
        wavelength_cm=30,
        speed_cm_s=12,
        freq_hz=1.3,
        heading_deg=160,
        tail_amp_cm=3.2,
        max_width_cm=6,
        fin_length_cm=7,
        fin_span_cm=6,
        head_length_cm=11,
        body_bgr=(45, 110, 200),
        head_marker="white",
        tail_marker="yellow",
        phase0_rad=0.4,
    )
    f = d / "marked.mp4"
    render(sw, Scene(width_px=640, height_px=360, duration_s=2.6, seed=11), f)
    return f, sw


def _run(argv, capsys):
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_cli_reports_body_mode_markers_and_geometry(marked_clip, capsys):
    f, sw = marked_clip
    code, out, err = _run(["video", "analyze", str(f), "--markers", "head=white,tail=yellow", "--json"], capsys)
    assert code == 0, err
    r = json.loads(out)
    assert r["body_mode"] == "continuous" and "auto" in r["body_mode_reason"]
    assert r["markers"] == "head=white,tail=yellow"
    assert r["head_marker_frames"] >= 0.9 * r["frames_read"] and r["fin_marker_frames"] >= 0.9 * r["frames_read"]
    assert len(r["markers_per_frame"]) == r["frames_read"] and r["markers_per_frame"][0][:2] == [1, 1]
    assert r["body_length_source"].startswith("measured") and abs(r["body_length_cm"] - 45) < 0.05 * 45
    t = sw.truth()
    for k, tol in accuracy.TARGETS_PCT.items():
        assert abs(r[k] - t[k]) <= tol / 100 * abs(t[k]), k
    # the same clip, the markers not given: found nowhere (white and yellow are not the default scheme)
    code, out, err = _run(["video", "analyze", str(f), "--json"], capsys)
    r2 = json.loads(out)
    assert r2["head_marker_frames"] == 0 and r2["fin_marker_frames"] == 0
    # a given body length scales the arclengths and is reported as given
    code, out, err = _run(["video", "analyze", str(f), "--markers", "off", "--body-length-cm", "50", "--json"], capsys)
    r3 = json.loads(out)
    assert r3["body_length_cm"] == 50 and r3["body_length_source"] == "given"
    assert r3["body_wavelength_cm"] == pytest.approx(r2["body_wavelength_cm"] * 50 / r2["body_length_cm"], rel=0.03)


def test_blob_markers_find_the_white_head_disc(marked_clip):
    from bcfrepl.video.analyze import analyze_video

    f, sw = marked_clip
    r = analyze_video(f, params=load_params("default"), markers="blobs", progress=False)
    assert r["head_marker_frames"] >= 0.8 * r["frames_read"]
    assert abs(r["tail_beat_hz"] - sw.freq_hz) < 0.03 * sw.freq_hz


def test_bad_options_are_one_line_errors(marked_clip, capsys):
    f, _ = marked_clip
    for argv, msg in (
        (["--markers", "head=purple"], "unknown colour 'purple'"),
        (["--markers", "head=hsv:10-5/0-255/0-255"], "an HSV window is"),
        (["--markers", "nose=red"], "expected auto | off | blobs"),
        (["--body", "wiggly"], "--body: must be one of"),
        (["--body-length-cm", "-3"], "--body-length-cm: must be a length"),
    ):
        code, out, err = _run(["video", "analyze", str(f), *argv], capsys)
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        assert code == 2 and len(lines) == 1 and msg in lines[0], (argv, err)


def test_too_short_a_clip_gets_nulls_with_reasons(tmp_path):
    """Less than one tail beat in view: no frequency, no fin track, and the reason, not a number."""
    from bcfrepl.video.analyze import analyze_video

    sw = Swimmer(body_length_cm=40, wavelength_cm=35, speed_cm_s=20, freq_hz=0.7, tail_amp_cm=3.0)
    f = tmp_path / "short.mp4"
    render(sw, Scene(width_px=480, height_px=270, duration_s=0.9, seed=3), f)
    r = analyze_video(f, params=load_params("default"), progress=False)
    assert math.isnan(r["track_wavelength_cm"]) and "track_wavelength_cm" in r["null_reasons"]
    assert math.isnan(r["tail_beat_hz"]) and "confidence" in r["null_reasons"]["tail_beat_hz"]
    assert r["cycle_confidence"] < 0.5


def test_stations_mode_is_kept_for_our_robot():
    """The shipped robot clip: auto picks the robot's stations (its stepped outline)."""
    from bcfrepl.video.analyze import STEPPED_OUTLINE_RATIO, analyze_video

    default = load_params("default")
    r = analyze_video(paths.DATA / "video" / "sample_swim.mp4", params=default, progress=False, max_frames=45)
    assert r["body_mode"] == "stations" and r["outline_peak_ratio"] >= STEPPED_OUTLINE_RATIO
    from bcfrepl.model import midline_arclength_m

    np.testing.assert_allclose(r["midline"].arclength_m, midline_arclength_m(default), atol=1e-9)
    rc = analyze_video(
        paths.DATA / "video" / "sample_swim.mp4", params=default, body="continuous", progress=False, max_frames=45
    )
    assert rc["body_mode"] == "continuous" and rc["body_mode_reason"] == "--body continuous"
    assert len(rc["midline"].arclength_m) == 25


@pytest.mark.slow
def test_full_resolution_accuracy_on_both_generators():
    """What ``bcfrepl video accuracy`` measures for the docs, held to the targets (1280x720,
    40 held-out clips of the independent generator and our MuJoCo renders), afresh: the saved
    run met every target, so any miss fails (no expected failure)."""
    saved = json.loads((paths.DATA / "video" / "accuracy.json").read_text())
    assert not [b for res in saved["results"].values() for b in accuracy.failures(res["rows"], res["ratios"])]
    doc = accuracy.run(write=False, progress=False, params=load_params("default"))
    bad = [b for res in doc["results"].values() for b in accuracy.failures(res["rows"], res["ratios"])]
    assert not bad, "\n".join(bad)
    doc = accuracy.run(write=False, progress=False, params=load_params("default"))
    bad = [b for res in doc["results"].values() for b in accuracy.failures(res["rows"], res["ratios"])]
    assert not bad, "\n".join(bad)


def test_bench_loads_the_code_before_issue_14():
    """``make bench`` times the current analysis against the code it replaced, loaded from git."""
    import shutil
    import subprocess

    from bcfrepl.video.bench import REFERENCE_COMMIT, reference_analyze

    if (
        shutil.which("git") is None
        or subprocess.run(
            ["git", "-C", str(paths.ROOT), "cat-file", "-e", REFERENCE_COMMIT], capture_output=True
        ).returncode
        != 0
    ):
        pytest.skip("no git history with the reference commit")
    old = reference_analyze()
    r = old(paths.DATA / "video" / "sample_swim.mp4", progress=False, max_frames=40)
    assert "body_mode" not in r and r["frames_used"] > 0  # the old result, without the body-mode keys


def test_bench_block_is_the_saved_record():
    """bcfrepl/video/README.md's throughput block is what ``python -m bcfrepl.video.bench --write`` saved."""
    from bcfrepl.video import bench

    doc = json.loads((paths.DATA / "video" / bench.BENCH_JSON).read_text())
    assert blocks.read_file(Path(bench.__file__).with_name("README.md"), bench.BLOCK) == bench.render_block(doc)
    assert doc["record"]["target_x_realtime"] == 4.0 and doc["repeats"] >= 3
    # the saved run carries its A/A control (the new code timed against itself), rendered beside new / old
    for k in ("robot sample", "fishgen"):
        lo, hi = doc["record"][f"new/again {k} ratio quartiles"]
        assert lo <= doc["record"][f"new/again {k} median ratio"] <= hi
        assert f"{doc['record'][f'new/again {k} median ratio']:.2f} ({lo:.2f} - {hi:.2f})" in bench.render_block(doc)


def test_docs_bench_block_has_the_saved_record_line():
    """docs/benchmarks.md's bench block carries the video line of the same saved record (``make readme``)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("update_readme", paths.ROOT / "scripts" / "update_readme.py")
    update_readme = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(update_readme)
    line = update_readme.video_bench_line()
    assert line is not None and "new/old" in line
    body = blocks.read_file(paths.ROOT / "docs" / "benchmarks.md", "bench")
    assert line in body.splitlines(), "docs/benchmarks.md: run `make readme`"

"""Video analysis against synthetic footage with known truth (paper Sec. 5.1 - 5.2).

The accuracy targets of the issue, on 1280x720, 30 fps footage with every nuisance on:
fin-track wavelength and tail-beat frequency within 5 % of the truth, body wavelength
within 10 %, wavelength ratios between gaits within 5 %. Then calibration, bad input, the
mount, the CLI.
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from bcfrepl import paths  # noqa: E402
from bcfrepl.cli import main  # noqa: E402
from bcfrepl.gaits import Gait  # noqa: E402
from bcfrepl.params import load_params  # noqa: E402
from bcfrepl.video.analyze import analyze_video  # noqa: E402
from bcfrepl.video.pool_homography import Calibration  # noqa: E402
from bcfrepl.video.synth import SynthConfig, project_px, synthesize  # noqa: E402

DEFAULT = load_params("default")  # resolved once; every clip and analysis here uses its robot

SAMPLE = paths.DATA / "video" / "sample_swim.mp4"
LAGS = (1.0, 0.3)  # two gaits rendered here; the shipped sample (psi 0.6) is the third


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def hd_clips(tmp_path_factory):
    """Two 3 s, 1280x720, 30 fps clips with every nuisance, and their truth."""
    d = tmp_path_factory.mktemp("hd")
    out = []
    for psi in LAGS:
        f = d / f"psi{psi}.mp4"
        doc = synthesize(
            Gait.make(psi), DEFAULT, SynthConfig(duration_s=3.0, settle_s=3.0, seed=1), out=f, progress=False
        )
        out.append((f, doc["truth"]))
    return out


def test_sample_clip_ships_small_with_truth():
    assert SAMPLE.is_file() and SAMPLE.stat().st_size < 5e6
    doc = json.loads(SAMPLE.with_suffix(".json").read_text())
    assert doc["config"]["width_px"] == 1280 and doc["config"]["fps"] == 30
    assert doc["truth"]["track_wavelength_cm"] > 0


def test_accuracy_on_1280x720(hd_clips):
    for f, truth in hd_clips + [(SAMPLE, json.loads(SAMPLE.with_suffix(".json").read_text())["truth"])]:
        r = analyze_video(f, params=DEFAULT, progress=False)
        assert r["frames_used"] == r["frames_read"] >= 90
        assert r["tail_point"] == "fin-tip marker"
        assert rel(r["tail_beat_hz"], truth["tail_beat_hz"]) < 0.05, f
        assert rel(r["track_wavelength_cm"], truth["track_wavelength_cm"]) < 0.05, f
        assert rel(r["body_wavelength_cm"], truth["body_wavelength_cm"]) < 0.10, f
        assert rel(r["speed_cm_s"], truth["speed_cm_s"]) < 0.05, f
        assert rel(r["amplitude_cm"], truth["amplitude_cm"]) < 0.10, f
        assert abs(r["heading_deg"] - truth["heading_deg"]) < 3.0
        # the Midline is in the pool frame, metres, nose -> fin tip
        m = r["midline"]
        assert abs(m.arclength_m[-1] - truth["body_length_cm"] / 100) < 0.02


def test_ratios_between_gaits(hd_clips):
    clips = hd_clips + [(SAMPLE, json.loads(SAMPLE.with_suffix(".json").read_text())["truth"])]
    lam_v = [analyze_video(f, params=DEFAULT, progress=False)["track_wavelength_cm"] for f, _ in clips]
    lam_t = [t["track_wavelength_cm"] for _, t in clips]
    assert len(set(np.round(lam_t, 1))) == 3  # three different gaits
    for i in range(len(clips)):
        for j in range(i + 1, len(clips)):
            assert rel(lam_v[i] / lam_v[j], lam_t[i] / lam_t[j]) < 0.05


def test_silhouette_only(hd_clips):
    """Without markers: head from the wider end, fin tip extrapolated from the last link."""
    f, truth = hd_clips[0]
    r = analyze_video(f, markers="off", params=DEFAULT, progress=False)
    assert r["head_marker_frames"] == 0 and r["fin_marker_frames"] == 0
    assert "extrapolated" in r["tail_point"]
    assert rel(r["tail_beat_hz"], truth["tail_beat_hz"]) < 0.05
    assert rel(r["track_wavelength_cm"], truth["track_wavelength_cm"]) < 0.05
    assert rel(r["speed_cm_s"], truth["speed_cm_s"]) < 0.05
    assert rel(r["body_wavelength_cm"], truth["body_wavelength_cm"]) < 0.10
    assert abs((r["heading_deg"] - truth["heading_deg"] + 180) % 360 - 180) < 3  # deg


def test_silhouette_only_footage_without_markers_small_head(tmp_path):
    """Footage with no markers at all, the small head: body wavelength within 10 %."""
    f = tmp_path / "bare.mp4"
    doc = synthesize(
        Gait.make(0.45, head="small"),
        DEFAULT,
        SynthConfig(duration_s=2.0, settle_s=2.0, seed=3, markers=False),
        out=f,
        progress=False,
    )
    truth = doc["truth"]
    r = analyze_video(f, head_length_cm=8.0, params=DEFAULT, progress=False)
    assert r["head_marker_frames"] == 0 and r["fin_marker_frames"] == 0
    assert rel(r["tail_beat_hz"], truth["tail_beat_hz"]) < 0.05
    assert rel(r["track_wavelength_cm"], truth["track_wavelength_cm"]) < 0.05
    assert rel(r["body_wavelength_cm"], truth["body_wavelength_cm"]) < 0.10
    # the Midline holds the robot's stations: nose, the joints, the fin tip
    from bcfrepl.model import midline_arclength_m

    np.testing.assert_allclose(
        r["midline"].arclength_m, midline_arclength_m(load_params("default", head="small")), atol=1e-9
    )


def test_scale_only_is_worse_than_homography_but_close(hd_clips):
    """A bare scale ignores the camera's tilt: a few % off, ratios still fine."""
    f, truth = hd_clips[0]
    doc = json.loads(f.with_suffix(".json").read_text())
    r = analyze_video(f, Calibration.from_scale(1.0 / doc["px_per_cm_nominal"]), params=DEFAULT, progress=False)
    assert rel(r["track_wavelength_cm"], truth["track_wavelength_cm"]) < 0.08
    assert rel(r["tail_beat_hz"], truth["tail_beat_hz"]) < 0.05


# --- calibration ------------------------------------------------------------------------
def test_points_calibration_inverts_the_camera():
    cam = {"pos": [0.1, -0.14, 2.0], "xaxis": [0.9986, 0.0523, 0.0], "fovy_deg": 20.0}
    t = np.radians(5)
    x = np.array(cam["xaxis"]) / np.linalg.norm(cam["xaxis"])
    y0 = np.array([-x[1], x[0], 0.0])
    y = np.cos(t) * y0 + np.sin(t) * np.array([0, 0, 1.0])
    cam["xaxis"], cam["yaxis"], cam["zaxis"] = x.tolist(), y.tolist(), np.cross(x, y).tolist()
    world = np.array([[-0.3, -0.2], [0.4, -0.2], [0.4, 0.25], [-0.3, 0.25]])
    px = project_px(cam, np.c_[world, np.zeros(4)], 1280, 720)
    cal = Calibration.from_points(px, world * 100)
    test_w = np.array([[0.05, 0.02], [-0.21, 0.13], [0.33, -0.1]])
    back = cal.to_cm(project_px(cam, np.c_[test_w, np.zeros(3)], 1280, 720))
    np.testing.assert_allclose(back, test_w * 100, atol=1e-4)
    np.testing.assert_allclose(cal.to_px(back), project_px(cam, np.c_[test_w, np.zeros(3)], 1280, 720), atol=1e-4)


def test_scale_calibration_axes():
    cal = Calibration.from_scale(0.5)
    np.testing.assert_allclose(cal.to_cm([[10, 0], [0, 10]]), [[5, 0], [0, -5]])  # image down = pool -y
    with pytest.raises(Exception, match="--scale"):
        Calibration.from_scale(-1)


def test_checkerboard_calibration_recovers_the_mapping():
    import cv2

    sq_px, nx, ny = 30, 7, 5  # inner corners
    board = np.full(((ny + 3) * sq_px, (nx + 3) * sq_px), 255, np.uint8)
    for i in range(ny + 1):
        for j in range(nx + 1):
            if (i + j) % 2 == 0:
                board[(i + 1) * sq_px : (i + 2) * sq_px, (j + 1) * sq_px : (j + 2) * sq_px] = 0
    Hwarp = np.array([[1.1, 0.05, 200], [-0.04, 1.05, 120], [2e-5, 1e-5, 1]])
    img = cv2.warpPerspective(board, Hwarp, (640, 480), borderValue=255)
    frame = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    cal = Calibration.from_checkerboard([frame], (nx, ny), square_cm=2.5)
    # two inner corners a known distance apart on the board
    c00 = np.array([2 * sq_px, 2 * sq_px], float) - 0.5
    c60 = c00 + [6 * sq_px, 0]
    warp = lambda p: cv2.perspectiveTransform(p[None, None].astype(np.float64), Hwarp)[0, 0]  # noqa: E731
    a, b = cal.to_cm(np.array([warp(c00), warp(c60)]))
    assert abs(np.linalg.norm(b - a) - 6 * 2.5) < 0.05
    with pytest.raises(Exception, match="no 9x9 checkerboard"):
        Calibration.from_checkerboard([frame], (9, 9), 2.5)


# --- the mount, bad input, the CLI ---------------------------------------------------------
def test_thrust_mount_footage(tmp_path):
    f = tmp_path / "mount.mp4"
    doc = synthesize(
        Gait.make(1.0),
        DEFAULT,
        SynthConfig(width_px=640, height_px=360, duration_s=2.5, settle_s=2.0, mount="thrust"),
        out=f,
        progress=False,
    )
    t = doc["truth"]
    r = analyze_video(f, params=DEFAULT, progress=False)
    assert r["on_mount"] and t["on_mount"]
    assert np.isnan(r["track_wavelength_cm"])
    assert rel(r["body_wavelength_cm"], t["body_wavelength_cm"]) < 0.10
    assert rel(r["amplitude_cm"], t["amplitude_cm"]) < 0.10
    assert rel(r["tail_beat_hz"], t["tail_beat_hz"]) < 0.05


def _run(argv, capsys):
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    import cv2

    text = tmp_path / "notes.mp4"
    text.write_text("this is not a video\n" * 20)
    empty = tmp_path / "empty.avi"
    empty.write_bytes(b"")
    # OpenCV's own mp4 writer (like most cameras) puts the index (moov) at the end: cut, it has none
    whole = tmp_path / "opencv.mp4"
    w = cv2.VideoWriter(str(whole), cv2.VideoWriter_fourcc(*"mp4v"), 30, (160, 96))
    for i in range(30):
        w.write(np.full((96, 160, 3), (160, 110, 40 + i), np.uint8))
    w.release()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    water = tmp_path / "water.avi"
    w = cv2.VideoWriter(str(water), cv2.VideoWriter_fourcc(*"MJPG"), 30, (160, 96))
    for i in range(20):
        fr = np.zeros((96, 160, 3), np.uint8)
        fr[:] = (160, 110, 40)  # BGR blue water
        fr[:, (i * 3) % 160] = (200, 160, 120)  # a moving ripple line
        w.write(fr)
    w.release()
    cases = [
        ([str(text), "--scale", "0.1"], "not a video"),
        ([str(empty), "--scale", "0.1"], "empty file"),
        ([str(cut), "--scale", "0.1"], "truncated mp4/mov without its index"),
        ([str(water), "--scale", "0.1"], "no swimmer found"),
        ([str(tmp_path / "missing.mp4"), "--scale", "0.1"], "no such file"),
        ([str(SAMPLE), "--scale", "-2"], "--scale"),
        ([str(SAMPLE), "--calib", str(text)], "not valid JSON"),
    ]
    for argv, msg in cases:
        code, out, err = _run(["video", "analyze", *argv], capsys)
        assert code == 2, (argv, err)
        lines = [ln for ln in err.strip().splitlines() if ln.startswith("bcfrepl")]
        assert len(lines) == 1 and msg in lines[0], (argv, err)


def _remux(src, dst, movflags):
    """Copy a clip's packets into another container (no re-encoding)."""
    import av

    with av.open(str(src)) as i, av.open(str(dst), "w", options={"movflags": movflags} if movflags else {}) as o:
        s = o.add_stream_from_template(i.streams.video[0])
        for pk in i.demux(i.streams.video[0]):
            if pk.dts is None:
                continue
            pk.stream = s
            o.mux(pk)


def test_truncated_mp4_mov_are_analysed_up_to_the_cut(tmp_path, capsys):
    """Our writer's fragmented MP4 / MOV, and a faststart MP4 (index first), cut at 60 %."""
    from bcfrepl.video.containers import container_cut, iso_boxes

    f = tmp_path / "clip.mp4"
    doc = synthesize(
        Gait.make(0.6),
        DEFAULT,
        SynthConfig(width_px=480, height_px=270, duration_s=3.0, settle_s=2.0),
        out=f,
        progress=False,
    )
    kinds = [k for k, _, _ in iso_boxes(f)]
    assert kinds[:2] == ["ftyp", "moov"] and "moof" in kinds  # fragmented: index first, then fragments
    fast = tmp_path / "fast.mp4"
    _remux(f, fast, "+faststart")
    kinds = [k for k, _, _ in iso_boxes(fast)]
    assert kinds.index("moov") < kinds.index("mdat") and "moof" not in kinds
    mov = tmp_path / "clip.mov"
    _remux(f, mov, "frag_keyframe+empty_moov")
    truth = doc["truth"]
    for clip in (f, fast, mov):
        if clip.with_suffix(".json") != f.with_suffix(".json"):
            shutil.copy(f.with_suffix(".json"), clip.with_suffix(".json"))
        assert container_cut(clip) is None
        full = analyze_video(clip, params=DEFAULT, progress=False)
        assert not full["truncated"] and full["frames_read"] == 90
        data = clip.read_bytes()
        cut = tmp_path / f"cut_{clip.stem}{clip.suffix}"
        cut.write_bytes(data[: int(len(data) * 0.6)])
        shutil.copy(f.with_suffix(".json"), cut.with_suffix(".json"))
        capsys.readouterr()
        r = analyze_video(cut, params=DEFAULT, progress=False)
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "truncated" in err[0] and "analysed up to the cut" in err[0], err
        assert f"the file ends at byte {int(len(data) * 0.6)} inside its 'mdat' box" in err[0], err
        assert r["truncated"] and 30 <= r["frames_read"] < 90, (clip, r["frames_read"])
        assert rel(r["tail_beat_hz"], truth["tail_beat_hz"]) < 0.05, clip
        assert rel(r["track_wavelength_cm"], truth["track_wavelength_cm"]) < 0.05, clip
    # the CLI: exit 0, the one-line warning on stderr
    code, out, err = _run(["video", "analyze", str(tmp_path / "cut_clip.mp4"), "--json"], capsys)
    assert code == 0 and json.loads(out)["truncated"]
    assert len([ln for ln in err.splitlines() if ln.strip()]) == 1 and err.startswith("warning:"), err


def test_truncated_avi_is_analysed_up_to_the_cut(tmp_path, capsys):
    f = tmp_path / "clip.avi"
    synthesize(
        Gait.make(0.3),
        DEFAULT,
        SynthConfig(width_px=480, height_px=270, duration_s=3.0, settle_s=2.0),
        out=f,
        progress=False,
    )
    full = analyze_video(f, params=DEFAULT, progress=False)
    data = f.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    shutil.copy(f.with_suffix(".json"), cut.with_suffix(".json"))
    r = analyze_video(cut, params=DEFAULT, progress=False)
    err = capsys.readouterr().err
    assert r["truncated"] and "truncated" in err and "analysed up to the cut" in err
    assert r["frames_read"] < full["frames_read"] == 90
    assert rel(r["track_wavelength_cm"], full["track_wavelength_cm"]) < 0.05


def test_cli_analyze_json_overlay_and_compare(tmp_path, capsys):
    import cv2

    ov = tmp_path / "overlay.mp4"
    code, out, err = _run(["video", "analyze", str(SAMPLE), "--json", "--overlay", str(ov)], capsys)
    assert code == 0, err
    res = json.loads(out)
    for k in (
        "tail_beat_hz",
        "speed_cm_s",
        "heading_deg",
        "track_wavelength_cm",
        "body_wavelength_cm",
        "amplitude_cm",
        "frames_used",
        "track_wavelength_cm_std",
        "body_wavelength_cm_std",
    ):
        assert k in res
    cap = cv2.VideoCapture(str(ov))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == res["frames_read"]
    ok, frame = cap.read()
    assert ok and frame.shape == (720, 1280, 3)
    # compare: a JSON result stands in for a clip
    j = tmp_path / "a.json"
    j.write_text(out)
    half = dict(res, track_wavelength_cm=res["track_wavelength_cm"] / 2)
    (tmp_path / "b.json").write_text(json.dumps(half))
    code, out, err = _run(["video", "compare", str(tmp_path / "b.json"), str(j)], capsys)
    assert code == 0, err
    assert "lambda1/lambda2 = 0.500" in out and "0.54 hardware" in out
    code, out, err = _run(["video", "compare", str(j)], capsys)
    assert code == 2


def test_cli_synth_writes_clip_and_truth(tmp_path, capsys):
    f = tmp_path / "s.mp4"
    code, out, err = _run(
        ["video", "synth", "--gait", "0.8", "--out", str(f), "--size", "320x180", "--duration", "1", "--settle", "0.5"],
        capsys,
    )
    assert code == 0, err
    doc = json.loads(f.with_suffix(".json").read_text())
    assert doc["n_frames"] == 30 and doc["gait"]["psi_rad"] == [0.8, 0.8, 0.8]
    assert set(doc["calibration"]) >= {"image_px", "pool_cm"}
    for bad, msg in (
        (["--size", "big"], "--size"),
        (["--gait", "x"], "--gait"),
        (["--mount", "wall"], "--mount"),
        (["--size", "321x181"], "even width and height"),
    ):
        code, out, err = _run(["video", "synth", "--gait", "0.8", "--out", str(f), *bad], capsys)
        assert code == 2 and msg in err


def test_synth_is_seeded():
    cfg = SynthConfig(width_px=160, height_px=96, duration_s=0.2, settle_s=0.2)
    a = synthesize(Gait.make(1.0), DEFAULT, cfg, progress=False)["frames"]
    b = synthesize(Gait.make(1.0), DEFAULT, cfg, progress=False)["frames"]
    c = synthesize(Gait.make(1.0), DEFAULT, SynthConfig(**{**cfg.__dict__, "seed": 7}), progress=False)["frames"]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_background_fast_paths_give_numpy_and_opencv_numbers():
    """The background's faster routines return exactly what they stand in for: the high
    percentile (numpy's, with ties, NaN and inf) and the components' labels, areas, boxes and
    centroids (OpenCV's labelling with statistics)."""
    import cv2

    from bcfrepl.video.background import _percentile_top, component_box, component_centroids, components

    rng = np.random.default_rng(7)
    for i in range(60):
        x = rng.normal(size=(int(rng.integers(1, 6)), int(rng.integers(20, 120)), int(rng.integers(20, 200))))
        x = np.round(x * 3) if i % 3 == 1 else x  # ties
        x = x.astype(np.float32) if i % 2 else x
        if i % 10 == 4:
            x.flat[int(rng.integers(0, x.size))] = np.nan
        if i % 10 == 7:
            x.flat[int(rng.integers(0, x.size))] = np.inf
        q = (99.8, 99.0, 95.0)[i % 3]
        want, got = float(np.percentile(x, q)), _percentile_top(x, q)
        assert want == got or (np.isnan(want) and np.isnan(got)), (i, want, got)
    for i in range(44):  # (the last few larger than 16-bit labels are kept for)
        size = (int(rng.integers(1, 90)), int(rng.integers(1, 90))) if i < 40 else (int(rng.integers(500, 600)), 520)
        m = (rng.random(size) < rng.uniform(0.05, 0.8)).astype(np.uint8)
        m *= 255
        n0, lab0, st, cen = cv2.connectedComponentsWithStats(m, connectivity=8)
        n, lab, areas = components(m)
        assert n == n0 and np.array_equal(lab, lab0) and np.array_equal(areas, st[:, cv2.CC_STAT_AREA])
        if n > 1:
            assert np.array_equal(component_centroids(lab, n, areas)[1:], cen[1:])
            k = 1 + int(np.argmax(areas[1:]))
            assert tuple(component_box(lab, k)) == tuple(int(v) for v in st[k, :4])


def test_background_chroma_and_norm_planes_give_numpy_numbers():
    """The chromaticity planes and their length, by OpenCV's arithmetic, are numpy's float32 numbers of
    their formulas, for uint8 and float32 images."""
    from bcfrepl.video.background import _chroma_planes, _norm_planes

    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    for x in (img, img.astype(np.float32) + rng.uniform(0, 1, img.shape).astype(np.float32)):
        f = x.astype(np.float32)
        want = (f + 1.0) / ((f[..., 0] + f[..., 1] + f[..., 2])[..., None] + 3.0)
        planes = _chroma_planes(x)
        for k in range(3):
            np.testing.assert_array_equal(planes[k], want[..., k])
        d = [p - np.float32(1.0 / 3.0) for p in planes]
        np.testing.assert_array_equal(_norm_planes(d), np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))


def test_background_median_gives_numpy_numbers():
    """The background's medians (sampled bounds on large arrays) and its robust sigma with the
    median shared are numpy's numbers, dtype included, with ties, sorted input, NaN and inf."""
    from bcfrepl.video.background import _median, _robust_sigma

    rng = np.random.default_rng(11)
    for i in range(80):
        n = int(rng.choice([1, 2, 3, 101, 3600, 19999, 20000, 20001, 57600, 144001]))
        x = rng.normal(size=n) ** 3
        x = np.round(x * 2) if i % 4 == 1 else x  # ties
        x = np.sort(x) if i % 4 == 2 else x
        x = np.where(x > 0.5, 0.0, np.where(x < -0.5, -0.0, x)) if i % 8 == 3 else x  # signed zeros
        x = x.astype(np.float32) if i % 2 else x
        if i % 10 == 3:
            x[int(rng.integers(0, n))] = np.nan if i % 20 == 3 else np.inf
        want, got = np.median(x), _median(x)
        assert type(want) is type(got) and np.array_equal(want, got, equal_nan=True), (i, n, want, got)
        assert np.signbit(want) == np.signbit(got), (i, n, want, got)
        y = x[np.isfinite(x)]
        if y.size:
            med, sig = _robust_sigma(x, with_median=True)
            assert sig == float(1.4826 * np.median(np.abs(y - np.median(y)))), (i, n)
            assert np.array_equal(med, np.median(x), equal_nan=True), (i, n)


def test_background_median_images_network_selects_the_median():
    """The per-pixel median of a few images (a pruned sorting network) leaves the median's order
    statistics in place for every 0-1 input (hence every input, the 0-1 principle) up to 12
    images, and gives np.median's numbers on uint8 images."""
    import itertools

    from bcfrepl.video.background import _median_images, _median_network

    for n in range(1, 13):
        for bits in itertools.product((0, 1), repeat=n):
            a = list(bits)
            for i, j in _median_network(n):
                a[i], a[j] = min(a[i], a[j]), max(a[i], a[j])
            s = sorted(bits)
            assert a[n // 2] == s[n // 2] and (n % 2 or a[n // 2 - 1] == s[n // 2 - 1]), (n, bits)
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 7, 10, 11):
        imgs = [rng.integers(0, 256, (9, 13, 3), dtype=np.uint8) for _ in range(n)]
        got, want = _median_images(imgs), np.median(np.stack(imgs), axis=0).astype(np.float32)
        assert got.dtype == np.float32 and np.array_equal(got, want), n


def test_background_learning_frames_downscaled_once():
    """A learning frame's drift grid and coarse-search image come from the learning resolution
    already computed: the same pixels as resizing the frame again; any other frame is resized."""
    import cv2

    from bcfrepl.video.background import Background

    rng = np.random.default_rng(3)
    frames = []
    for k in range(6):
        f = np.empty((360, 640, 3), np.uint8)
        f[:] = (200, 120, 40)
        f += rng.integers(0, 6, f.shape, dtype=np.uint8)
        f[150:180, 100 + 60 * k : 220 + 60 * k] = (30, 30, 30)
        frames.append(f)
    bg = Background(frames)
    assert bg.q_learn == 2
    other = frames[2].copy()
    for f in frames + [other]:
        want = cv2.resize(f, bg.size_learn, interpolation=cv2.INTER_AREA)
        assert np.array_equal(bg.downscaled(f, bg.size_learn), want)
        assert np.array_equal(bg._grid_pixels(f), want[bg._grid])
    assert bg._learned_small(frames[1]) is not None and bg._learned_small(other) is None


def test_tracker_near_body_is_the_dilated_component():
    """A marker's test for lying on the body (the component's 5 x 5 neighbourhood around one
    pixel) is the component dilated by 5 x 5 (``cv2.dilate``) read at that pixel, at every pixel
    of its box and just outside it."""
    import cv2

    from bcfrepl.video.track import _Silhouette

    rng = np.random.default_rng(2)
    for _ in range(30):
        h, w = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        sub = rng.random((h, w)) < rng.uniform(0.01, 0.3)
        sil = _Silhouette(None, (0, 0), 1.0, None, 0, (0, 0, w, h), (0, 0), sub)
        near = cv2.dilate(sub.astype(np.uint8), np.ones((5, 5), np.uint8))
        for i in range(-3, h + 3):
            for j in range(-3, w + 3):
                want = 0 <= i < h and 0 <= j < w and near[i, j] > 0
                assert sil.near_body(i, j) == want, (h, w, i, j)


def test_background_row_medians_and_largest_blob_give_numpy_numbers():
    """The medians of several rows at once are numpy's per row (dtype, ties, signed zeros, NaN);
    the largest blob's mask by ``cv2.compare`` is numpy's comparison of float32 with a Python
    float (values next to the threshold included)."""
    import cv2

    from bcfrepl.video.background import _largest_blob, _row_medians, components

    rng = np.random.default_rng(13)
    for i in range(40):
        d = rng.normal(size=(int(rng.integers(1, 5)), int(rng.choice([1, 2, 3, 7, 3600, 3601]))))
        d = np.round(d * 2) if i % 4 == 1 else d
        d = np.where(d > 0.5, 0.0, np.where(d < -0.5, -0.0, d)) if i % 8 == 3 else d
        d = d.astype(np.float32) if i % 2 else d
        if i % 10 == 6:
            d.flat[int(rng.integers(0, d.size))] = np.nan
        want = [np.median(row) for row in d]
        got = _row_medians(d.copy())
        for w, g in zip(want, got):
            assert type(w) is type(g) and np.array_equal(w, g, equal_nan=True) and np.signbit(w) == np.signbit(g), i
    t = np.float32(0.12)
    near = np.array([np.nextafter(t, np.float32(-1)), t, np.nextafter(t, np.float32(1)), 0.12], np.float32)
    for _ in range(10):
        x = rng.normal(0, 0.1, (40, 60)).astype(np.float32)
        x.flat[rng.integers(0, x.size, 200)] = rng.choice(np.concatenate([near, -near]), 200)
        for thr, above in ((0.12, True), (-0.12, False)):
            m = ((x > thr) if above else (x < thr)).view(np.uint8) * 255
            n, _, areas = components(cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)))
            assert _largest_blob(x, thr, above) == (int(areas[1:].max()) if n > 1 else 0)
            assert np.array_equal(cv2.compare(x, thr, cv2.CMP_GT if above else cv2.CMP_LT), m)


def test_background_area_downscale_is_opencvs():
    """The learning frames' downscale by exact halvings in 16 bits gives ``cv2.resize``'s
    INTER_AREA pixels, by 4, 8 and 16, on noise, on ties (block means ending in .5) and on sizes
    that do not divide (resized directly)."""
    import cv2

    from bcfrepl.video.background import _resize_area

    rng = np.random.default_rng(17)
    for i in range(24):
        q = (4, 8, 16)[i % 3]
        h, w = int(rng.integers(1, 12)), int(rng.integers(1, 12))
        H, W = (q * h, q * w) if i % 4 else (q * h + 3, q * w + 1)
        img = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        if i % 5 == 1:  # ties: blocks half 255 and half 0, or a mean of k + 1/2
            img = (rng.integers(0, 2, (H, W, 3)) * 255).astype(np.uint8)
        if i % 5 == 2:
            img = rng.choice(np.array([0, 1, 254, 255], np.uint8), (H, W, 3))
        want = cv2.resize(img, (W // q, H // q), interpolation=cv2.INTER_AREA)
        assert np.array_equal(_resize_area(img, (W // q, H // q)), want), (i, q, H, W)


def test_find_nonzero_lists_pixels_in_numpy_order():
    """The silhouette's pixels by ``cv2.findNonZero`` (of a bool mask's uint8 view, whole or a
    box cut from it) are np.nonzero's, in its row order, and their box is the mask's."""
    import cv2

    rng = np.random.default_rng(19)
    for _ in range(30):
        body = rng.random((int(rng.integers(2, 60)), int(rng.integers(2, 60)))) < rng.uniform(0.02, 0.6)
        body[int(rng.integers(0, body.shape[0])), int(rng.integers(0, body.shape[1]))] = True
        y0, x0 = int(rng.integers(0, body.shape[0])), int(rng.integers(0, body.shape[1]))
        for m in (body, body[y0:, x0:]):
            if not m.any():
                continue
            pts = cv2.findNonZero(m.view(np.uint8)).reshape(-1, 2)
            ys, xs = np.nonzero(m)
            assert np.array_equal(pts, np.stack([xs, ys], 1))
            assert cv2.boundingRect(pts) == cv2.boundingRect(m.view(np.uint8))

"""Accuracy of the video analysis on two generators of footage with known truth (Sec. 5.2, Fig. 6).

Two sources of clips, analysed the way a user would (``analyze_video`` with its defaults,
plus what a user knows: the calibration, the markers' colours, the small head's length):

``fishgen``  the independent generator (:mod:`bcfrepl.video.fishgen`: OpenCV-drawn
             swimmers, continuous bodies and rigid-link chains, truth from its equations),
             a declared seeded set (``ClipSet(seed, n)``);
``mujoco``   our own renderer (:mod:`bcfrepl.video.synth`: the robot of the parameter set,
             truth from the simulation), the three lags of the README with markers, the
             same footage silhouette-only (``--markers off``), and footage without markers
             (3 lags x 2 heads).

:func:`rows_fishgen` / :func:`rows_mujoco` return one row per clip (truth, measured,
relative errors, nulls); :func:`ratio_rows` the ratios of fin-track wavelengths between
gaits; :func:`summary_markdown` the table per generator and quantity, worst clip named.
``bcfrepl video accuracy`` runs them, saves the rows (``data/video/accuracy.json``) and
fills the generated block ``video-accuracy`` of ``bcfrepl/video/README.md`` and
``docs/video.md`` (:func:`write_blocks`, through :mod:`bcfrepl.blocks`); :func:`render_block`
makes the same table from the saved rows (``tests/test_video_fishgen.py`` checks the docs
hold it). ``bcfrepl video scenes`` does the same for the scene sets (:func:`run_scenes`,
:func:`write_scenes_block`, block ``scene-accuracy``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..params import RobotParams

#: the accuracy targets, |relative error| in % (ratios between gaits: 5 %)
TARGETS_PCT = {
    "tail_beat_hz": 3.0,
    "speed_cm_s": 3.0,
    "track_wavelength_cm": 5.0,
    "body_wavelength_cm": 10.0,
    "amplitude_cm": 10.0,
}
RATIO_TARGET_PCT = 5.0
LABELS = {
    "tail_beat_hz": "tail-beat frequency",
    "speed_cm_s": "speed",
    "track_wavelength_cm": "fin-track wavelength",
    "body_wavelength_cm": "body wavelength",
    "amplitude_cm": "amplitude",
}
BLOCK = "video-accuracy"


def marker_spec(swimmer) -> str:
    """The ``--markers`` a user filming this swimmer would give (its markers' colours)."""
    if swimmer.head_marker is None and swimmer.tail_marker is None:
        return "off"
    return f"head={swimmer.head_marker or 'none'},tail={swimmer.tail_marker or 'none'}"


def _row(name: str, truth: dict, res: dict | None, error: str | None = None, **extra) -> dict:
    row = {
        "clip": name,
        "truth": {k: truth[k] for k in TARGETS_PCT},
        "measured": {},
        "error_pct": {},
        "null_reasons": {},
        "error": error,
        **extra,
    }
    if res is None:
        return row
    for k in TARGETS_PCT:
        v = res.get(k)
        v = None if v is None or not math.isfinite(v) else float(v)
        row["measured"][k] = v
        t = truth[k]
        row["error_pct"][k] = None if v is None else 100.0 * (v - t) / abs(t)
    row["null_reasons"] = dict(res.get("null_reasons") or {})
    row["body_mode"] = res.get("body_mode")
    return row


def rows_fishgen(
    seed: int,
    n: int,
    width_px: int = 640,
    height_px: int = 360,
    workdir=None,
    progress: bool = False,
    keep_clips: bool = False,
    *,
    params: RobotParams,
) -> list[dict]:
    """Render clip i = 0..n-1 of ``ClipSet(seed, n)`` and analyse it (defaults, the robot's
    stations those of ``params``; the markers' colours as a user would give them; the scale
    from the sidecar)."""
    import tempfile

    from tqdm.auto import tqdm

    from ..errors import UsageError
    from .analyze import analyze_video
    from .fishgen import ClipSet, render

    d = Path(workdir or tempfile.mkdtemp(prefix="fishgen_"))
    d.mkdir(parents=True, exist_ok=True)
    cs = ClipSet(seed, n, width_px=width_px, height_px=height_px)
    rows = []
    for i in tqdm(range(n), desc=f"fishgen seed {seed}", unit="clip", disable=not progress):
        sw, sc = cs.clip(i)
        f = d / f"fish_s{seed}_{i:02d}.mp4"
        render(sw, sc, f)
        desc = dict(
            kind=sw.kind,
            body_length_cm=round(sw.body_length_cm, 1),
            wavelength_cm=round(sw.wavelength_cm, 1),
            speed_cm_s=round(sw.speed_cm_s, 1),
            freq_hz=round(sw.freq_hz, 2),
            heading_deg=round(sw.heading_deg),
            markers=marker_spec(sw),
        )
        try:
            res = analyze_video(f, params=params, markers=marker_spec(sw), progress=False)
            rows.append(_row(f"fishgen s{seed} #{i}", sw.truth(), res, swimmer=desc))
        except UsageError as e:
            rows.append(_row(f"fishgen s{seed} #{i}", sw.truth(), None, error=str(e), swimmer=desc))
        if not keep_clips:
            f.unlink(missing_ok=True)
            f.with_suffix(".json").unlink(missing_ok=True)
    return rows


def rows_scenes(
    seed: int,
    indices=None,
    width_px: int = 800,
    height_px: int = 450,
    workdir=None,
    progress: bool = False,
    keep_clips: bool = False,
    *,
    params: RobotParams,
) -> list[dict]:
    """Render clips of ``fishgen.SceneSet(seed)`` (the scenes without blue water: grey, white,
    green, turbid, back-lit and dark floors, exposure drift, walls, hands, a second swimmer,
    grayscale, station holding) and analyse each with the defaults (the robot's stations those
    of ``params``), the markers' colours as a
    user would give them and, for a swimmer holding station, the flow speed as a flow tank's
    user knows it. For those, the truth through the water over the clip is the flow plus the
    nose's mean ground speed across the clip (the generator's ``ground_speed_cm_s``, its surge)."""
    import tempfile

    from tqdm.auto import tqdm

    from ..errors import UsageError
    from .analyze import analyze_video
    from .fishgen import SceneSet, render

    d = Path(workdir or tempfile.mkdtemp(prefix="scenes_"))
    d.mkdir(parents=True, exist_ok=True)
    ss = SceneSet(seed, width_px=width_px, height_px=height_px)
    rows = []
    for i in tqdm(
        list(indices if indices is not None else range(ss.n)),
        desc=f"scenes seed {seed}",
        unit="clip",
        disable=not progress,
    ):
        sw, sc = ss.clip(i)
        f = d / f"scenes_s{seed}_{i:02d}.mp4"
        doc = render(sw, sc, f)
        truth = dict(doc["truth"])
        kw = {}
        if truth.get("station_holding"):
            kw["flow_speed_cm_s"] = truth["flow_speed_cm_s"]
            truth["speed_cm_s"] = truth["flow_speed_cm_s"] + truth["ground_speed_cm_s"]
            truth["track_wavelength_cm"] = truth["speed_cm_s"] / truth["tail_beat_hz"]
        rec = ss.recipe(i)
        desc = dict(
            floor=rec["floor"],
            kind=sw.kind,
            tone=rec["tone"],
            nuisances=sorted(rec.get("scene", {})),
            markers=marker_spec(sw),
        )
        try:
            res = analyze_video(f, params=params, markers=marker_spec(sw), progress=False, **kw)
            row = _row(f"scenes s{seed} #{i} ({rec['floor']})", truth, res, swimmer=desc)
            row["segmentation"] = res["segmentation"]["method"]
            row["polarity"] = res["segmentation"]["polarity"]
            rows.append(row)
        except UsageError as e:
            rows.append(_row(f"scenes s{seed} #{i} ({rec['floor']})", truth, None, error=str(e), swimmer=desc))
        if not keep_clips:
            f.unlink(missing_ok=True)
            f.with_suffix(".json").unlink(missing_ok=True)
    return rows


def rows_mujoco(
    seconds: float = 3.0,
    seed: int = 1,
    lags=(1.0, 0.6, 0.3),
    bare_heads=("big", "small"),
    width_px: int = 1280,
    height_px: int = 720,
    workdir=None,
    progress: bool = False,
    *,
    params: RobotParams,
) -> list[dict]:
    """Our renderer, the robot of ``params``: the lags with markers (analysed with the markers
    and ``--markers off``), and footage without markers for each lag x head
    (``--head-length-cm`` given for the small head, as a user of that robot knows it)."""
    import tempfile

    from tqdm.auto import tqdm

    from ..errors import UsageError
    from ..gaits import Gait
    from .analyze import analyze_video
    from .synth import SynthConfig, synthesize

    d = Path(workdir or tempfile.mkdtemp(prefix="mujoco_"))
    cases = [(psi, "big", True) for psi in lags] + [(psi, h, False) for psi in lags for h in bare_heads]
    rows = []
    for psi, head, markers in tqdm(cases, desc="mujoco clips", unit="clip", disable=not progress):
        f = d / f"robot_{psi}_{head}_{'m' if markers else 'bare'}.mp4"
        doc = synthesize(
            Gait.make(psi, head=head),
            params,
            SynthConfig(
                width_px=width_px, height_px=height_px, duration_s=seconds, settle_s=3.0, seed=seed, markers=markers
            ),
            out=f,
            progress=False,
        )
        hl = 200 * params.replace(head=head).head_semi_axes_m[0] if head != "big" else None
        for mk in ("auto", "off") if markers else ("auto",):
            name = f"mujoco psi {psi} {head} head, " + (
                "markers" if markers and mk == "auto" else "silhouette" if markers else "no markers"
            )
            try:
                res = analyze_video(f, params=params, markers=mk, head_length_cm=hl, progress=False)
                rows.append(_row(name, doc["truth"], res, lag_rad=psi, head=head, markers=mk if markers else "none"))
            except UsageError as e:
                rows.append(_row(name, doc["truth"], None, error=str(e), lag_rad=psi, head=head))
        f.unlink(missing_ok=True)
    return rows


def ratio_rows(rows: list[dict], generator: str) -> list[dict]:
    """Fin-track wavelength ratios between gaits, video against truth: for ``mujoco``
    between the lags of each group (same head and markers mode), for ``fishgen`` between
    consecutive clips of the set (each a different random swimmer)."""
    out = []
    if generator == "mujoco":
        groups: dict = {}
        for r in rows:
            key = r["clip"].split(", ")[-1] + " " + r.get("head", "")
            groups.setdefault(key, []).append(r)
        pairs = [(a, b) for g in groups.values() for a, b in zip(g[:-1], g[1:])]
    else:
        pairs = list(zip(rows[:-1], rows[1:]))
    for a, b in pairs:
        va, vb = a["measured"].get("track_wavelength_cm"), b["measured"].get("track_wavelength_cm")
        ta, tb = a["truth"]["track_wavelength_cm"], b["truth"]["track_wavelength_cm"]
        rv = None if va is None or vb is None else va / vb
        rt = ta / tb
        out.append(
            {
                "pair": f"{a['clip']} / {b['clip']}",
                "video": rv,
                "truth": rt,
                "error_pct": None if rv is None else 100.0 * (rv - rt) / abs(rt),
            }
        )
    return out


def failures(rows: list[dict], ratios: list[dict]) -> list[str]:
    """Every target missed (a null or an error counts as a miss), one line each."""
    bad = []
    for r in rows:
        if r.get("error"):
            bad.append(f"{r['clip']}: {r['error']}")
            continue
        for k, tgt in TARGETS_PCT.items():
            e = r["error_pct"].get(k)
            if e is None:
                bad.append(f"{r['clip']}: {k} null ({r['null_reasons'].get(k, '?')})")
            elif abs(e) > tgt:
                bad.append(f"{r['clip']}: {k} {e:+.1f} % (target {tgt:g} %)")
    for q in ratios:
        if q["error_pct"] is None or abs(q["error_pct"]) > RATIO_TARGET_PCT:
            bad.append(f"ratio {q['pair']}: {q['error_pct']} % (target {RATIO_TARGET_PCT:g} %)")
    return bad


def summary_markdown(results: dict) -> str:
    """``results``: {generator: {"rows": [...], "ratios": [...], "setup": str}} -> the table
    (per generator and quantity: clips, median and worst |error|, the worst clip, within target)."""
    lines = [
        "| generator | quantity | clips | median abs. error | worst error | worst clip | within target |",
        "|---|---|---|---|---|---|---|",
    ]
    for gen, res in results.items():
        rows = res["rows"]
        for k, tgt in TARGETS_PCT.items():
            errs = [(r["error_pct"].get(k), r["clip"]) for r in rows]
            vals = [(abs(e), e, c) for e, c in errs if e is not None]
            n_null = sum(1 for e, _ in errs if e is None)
            if vals:
                worst = max(vals)
                med = float(np.median([v[0] for v in vals]))
                ok = sum(1 for v in vals if v[0] <= tgt)
                lines.append(
                    f"| {gen} | {LABELS[k]} | {len(rows)} | {med:.1f} % | {worst[1]:+.1f} % | {worst[2]} | "
                    f"{ok} of {len(rows)} (target {tgt:g} %){f', {n_null} null' if n_null else ''} |"
                )
            else:
                lines.append(f"| {gen} | {LABELS[k]} | {len(rows)} | n/a | n/a | n/a | 0 of {len(rows)} |")
        qs = [(abs(q["error_pct"]), q["error_pct"], q["pair"]) for q in res["ratios"] if q["error_pct"] is not None]
        if qs:
            worst = max(qs)
            ok = sum(1 for q in qs if q[0] <= RATIO_TARGET_PCT)
            lines.append(
                f"| {gen} | fin-track wavelength ratio between gaits | {len(res['ratios'])} pairs | "
                f"{float(np.median([q[0] for q in qs])):.1f} % | {worst[1]:+.1f} % | {worst[2]} | "
                f"{ok} of {len(res['ratios'])} (target {RATIO_TARGET_PCT:g} %) |"
            )
    setups = "\n".join(f"- **{gen}**: {res['setup']}" for gen, res in results.items())
    return "\n".join(lines) + "\n\n" + setups


def render_block(doc: dict) -> str:
    """The generated block (between the markers) from a saved accuracy document."""
    head = (
        f"(generated by `{doc['command']}` on {doc['date']}, {doc['elapsed_min']:.0f} min; rows in "
        f"`data/video/accuracy.json`)\n\n"
    )
    return head + summary_markdown(doc["results"])


def write_blocks(doc: dict) -> None:
    """Fill the block ``video-accuracy`` of ``bcfrepl/video/README.md`` and ``docs/video.md``
    from a saved accuracy document (through :mod:`bcfrepl.blocks`)."""
    from .. import blocks, paths

    text = render_block(doc)
    for p in (Path(__file__).with_name("README.md"), paths.ROOT / "docs" / "video.md"):
        blocks.fill_file(p, {BLOCK: text})


def run(
    n_fishgen: int = 40,
    seed: int = None,
    size=(1280, 720),
    mujoco: bool = True,
    write: bool = True,
    progress: bool = True,
    command: str = "bcfrepl video accuracy",
    *,
    params: RobotParams,
) -> dict:
    """Both generators at ``size``, the robot of ``params`` (our renderer's, the stations');
    saves ``data/video/accuracy.json`` and fills the docs' blocks when ``write``. Returns the
    document."""
    import datetime
    import time

    from .. import paths
    from .fishgen import TEST_SEED

    seed = TEST_SEED if seed is None else seed
    t0 = time.time()
    W, H = size
    results = {}
    fr = rows_fishgen(seed, n_fishgen, W, H, progress=progress, params=params)
    results["fishgen"] = {
        "rows": fr,
        "ratios": ratio_rows(fr, "fishgen"),
        "setup": f"`ClipSet(seed={seed}, n={n_fishgen})` of `bcfrepl.video.fishgen` (the held-out set; "
        f"tuning used seed 1), {W}x{H}, 30 fps, every nuisance on, 3 - 4.7 tail beats per "
        "clip, analysed with the defaults and the markers' colours",
    }
    if mujoco:
        mr = rows_mujoco(width_px=W, height_px=H, progress=progress, params=params)
        results["mujoco"] = {
            "rows": mr,
            "ratios": ratio_rows(mr, "mujoco"),
            "setup": f"`bcfrepl video synth` (MuJoCo, the `{params.name}` parameters), {W}x{H}, 30 fps, "
            "3 s after 3 s settling, seed 1; psi 1.0 / 0.6 / 0.3 with markers (analysed "
            "with them and `--markers off`) and without markers (big and small head)",
        }
    doc = {
        "command": command,
        "date": datetime.date.today().isoformat(),
        "elapsed_min": (time.time() - t0) / 60,
        "results": results,
    }
    if write:
        out = paths.DATA / "video" / "accuracy.json"
        out.write_text(json.dumps(doc, indent=1, allow_nan=False))
        write_blocks(doc)
    return doc


SCENES_BLOCK = "scene-accuracy"
SCENES_JSON = "scenes_accuracy.json"  #: in data/video/


def scenes_markdown(doc: dict) -> str:
    """The scene sets' block: the per-quantity table and one line per clip that misses a target."""
    head = (
        f"(generated by `{doc['command']}` on {doc['date']}, {doc['elapsed_min']:.0f} min; rows in "
        f"`data/video/{SCENES_JSON}`)\n\n"
    )
    rows = doc["results"]["scenes"]["rows"]
    ok = [r for r in rows if not failures([r], [])]
    misses = "\n".join(f"  - {b}" for b in failures(rows, []))
    return (
        head
        + summary_markdown(doc["results"])
        + f"\n- {len(ok)} of {len(rows)} clips meet every target"
        + (f"; the misses:\n{misses}" if misses else "")
    )


def run_scenes(
    seed: int | None = None, size=(800, 450), write: bool = True, progress: bool = True, *, params: RobotParams
) -> dict:
    """``bcfrepl video scenes``: the scene set ``seed`` (default the held-out
    ``fishgen.SCENES_TEST_SEED``) analysed with the robot's stations of ``params``, saved to
    ``data/video/scenes_accuracy.json`` and docs/video.md's block ``scene-accuracy`` with
    ``write``."""
    import datetime
    import time

    from .. import paths
    from .fishgen import SCENES_TEST_SEED

    seed = SCENES_TEST_SEED if seed is None else seed
    t0 = time.perf_counter()
    rows = rows_scenes(seed, None, size[0], size[1], progress=progress, params=params)
    doc = {
        "command": "bcfrepl video scenes" + (f" --seed {seed}" if seed != SCENES_TEST_SEED else ""),
        "date": datetime.date.today().isoformat(),
        "elapsed_min": (time.perf_counter() - t0) / 60.0,
        "results": {
            "scenes": {
                "rows": rows,
                "ratios": [],
                "setup": f"`SceneSet(seed={seed})` of `bcfrepl.video.fishgen` (the scenes without blue water; "
                f"{'the held-out set' if seed == SCENES_TEST_SEED else 'not the held-out set'}), "
                f"{size[0]}x{size[1]}, analysed with the defaults, the markers' colours and, holding station, "
                "the flow speed",
            }
        },
    }
    if write and seed == SCENES_TEST_SEED:
        (paths.DATA / "video" / SCENES_JSON).write_text(json.dumps(doc, indent=1, default=str) + "\n")
        write_scenes_block(doc)
    return doc


def write_scenes_block(doc: dict) -> None:
    """Fill docs/video.md's block ``scene-accuracy`` from a saved scene-set document."""
    from .. import blocks, paths

    blocks.fill_file(paths.ROOT / "docs" / "video.md", {SCENES_BLOCK: scenes_markdown(doc)})


def missed_quantities(row: dict) -> set[str]:
    """The quantities of one row that miss their target (a null counts); {'error'} when the
    analysis stopped with an error."""
    if row.get("error"):
        return {"error"}
    out = set()
    for k, tgt in TARGETS_PCT.items():
        e = row["error_pct"].get(k)
        if e is None or abs(e) > tgt:
            out.add(k)
    return out

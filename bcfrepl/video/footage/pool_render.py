"""The pool generator's drawing: a clip from a swimmer and a scene, frame by frame, and its JSON.

See :mod:`bcfrepl.video.fishgen` for the generator as a whole.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .pool_scene import (
    FLOOR_BODY_BGR,
    Scene,
    _draw_hand,
    _draw_wall,
    _exposure,
    _floor,
    _layout,
    _Pose,
    _rng,
    _shift,
    _swept,
    _vignette,
    scene_truth,
)
from .pool_swimmer import MARKER_BGR, Swimmer


def render(sw: Swimmer, scene: Scene, out, progress: bool = False) -> dict:
    """Draw the clip to ``out`` (.mp4 or .avi) and write ``out``.json (calibration + truth).
    Returns that document. The steps: :func:`_framing` (the view over the swept path),
    :func:`_floor_and_noise`, :func:`_optional_parts`, :func:`_writer`, :func:`_drawers` (the
    swimmer, its shadow), :func:`_draw_frame` per frame and :func:`_document`; one random
    stream (``scene.seed``) is drawn from in that order, as it always was."""
    R = SimpleNamespace(sw=sw, scene=scene)
    _framing(R)
    _floor_and_noise(R)
    _optional_parts(R)
    writer = _writer(R, out)
    drawers = _drawers(R)
    for i in range(R.n_frames):
        _draw_frame(R, i, writer, *drawers)
    writer.release()
    return _document(R, out)


def _framing(R) -> None:
    """The random stream, the frame, the pose, the optional parts' layout and the view's scale and origin."""
    sw, scene = R.sw, R.scene
    scene.check()
    rng = np.random.default_rng(scene.seed)
    W, H, fps = scene.width_px, scene.height_px, scene.fps
    n_frames = int(round(scene.duration_s * fps))
    pose = _Pose(sw, _shift(scene, sw))
    e = pose.e
    # the region swept by the body over the clip (sampled), framed with a margin
    pts = _swept(sw, pose, scene)
    lo = pts.min(0) - scene.margin_cm - sw.max_width_cm
    hi = pts.max(0) + scene.margin_cm + sw.max_width_cm
    palette = [c for tones in FLOOR_BODY_BGR[scene.floor].values() for c in tones]
    parts = {}
    if scene.second_swimmer or scene.occluder != "none":
        parts, lo, hi = _layout(sw, scene, lo, hi, W, H, palette)
    cm_per_px = float(max((hi[0] - lo[0]) / (W - 1), (hi[1] - lo[1]) / (H - 1)))
    centre = 0.5 * (lo + hi)
    # the hand comes in from the frame's edge: its strip touches that edge; the wall's band
    # takes a share (1 - toward_edge) of the room the frame has to spare on its side
    from_edge = [(parts[n]["side"], parts[n].get("toward_edge", 1.0)) for n in ("hand", "wall") if n in parts]
    for ax in (0, 1):
        on = [(sg, u) for (a, sg), u in from_edge if a == ax]
        if len(on) == 1:  # (both on this axis, at its two ends: the framing stays centred)
            spare = ((W - 1) if ax == 0 else (H - 1)) * cm_per_px - (hi[ax] - lo[ax])
            centre[ax] -= on[0][0] * 0.5 * spare * on[0][1]
    # pool (x, y) cm <-> pixel (u right, v down): pool = (u s, -v s) (the scale calibration's convention)
    origin = centre - np.array([(W - 1) / 2 * cm_per_px, -(H - 1) / 2 * cm_per_px])

    def to_px(xy):
        rel = (xy - origin) / cm_per_px
        return np.stack([rel[:, 0], -rel[:, 1]], 1)

    R.__dict__.update(
        rng=rng,
        W=W,
        H=H,
        fps=fps,
        n_frames=n_frames,
        pose=pose,
        e=e,
        parts=parts,
        cm_per_px=cm_per_px,
        origin=origin,
        to_px=to_px,
    )


def _floor_and_noise(R) -> None:
    """The floor (its light), the sensor noise bank, the ripples, the glints and the haze."""
    import cv2

    scene, rng, W, H, cm_per_px = R.scene, R.rng, R.W, R.H, R.cm_per_px
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    if scene.floor == "blue_tiles":
        # the pool floor: blue tiles with light grout lines, slow colour variation
        base = np.empty((H, W, 3), np.float32)
        tint = rng.uniform(-1, 1, 3) * np.array([12, 10, 6])
        base[:] = np.array([165.0, 112.0, 45.0]) + tint
        var = cv2.GaussianBlur(rng.normal(0, 1, (H // 16 + 1, W // 16 + 1)).astype(np.float32), (0, 0), 2)
        var = cv2.resize(var, (W, H)) * 6
        base += var[..., None]
        tile_px = 12.5 / cm_per_px
        if tile_px >= 6:
            ox, oy = rng.uniform(0, tile_px, 2)
            grout = (((xx + ox) % tile_px) < 1.0) | (((yy + oy) % tile_px) < 1.0)
            base[grout] = base[grout] * 0.55 + np.array([200.0, 190.0, 170.0]) * 0.45
    else:
        base = _floor(scene.floor, scene, H, W, cm_per_px, xx, yy)
    gain = 1 + scene.uneven_light * (0.5 * (xx / W - 0.5) + 0.5 * (yy / H - 0.5) * rng.choice([-1, 1]))
    base *= gain[..., None]  # uneven light (the swimmer is drawn in the light of its place, below)
    noise = [rng.standard_normal((H, W, 3), dtype=np.float32) * np.float32(scene.noise_sigma) for _ in range(5)]
    # ripples: three travelling plane waves
    waves = [
        (rng.uniform(0, 2 * np.pi), rng.uniform(40, 120), rng.uniform(0.3, 0.8), rng.uniform(0, 2 * np.pi))
        for _ in range(3)
    ]  # (direction, wavelength px, Hz, phase)
    glints = [None] * scene.glints
    haze = scene.effective_haze()
    R.__dict__.update(yy=yy, xx=xx, base=base, gain=gain, noise=noise, waves=waves, glints=glints, haze=haze)


def _optional_parts(R) -> None:
    """Station holding's flow, debris, vignette, exposure drift, the wall, the hand, the second swimmer."""
    sw, scene, W, H, e, cm_per_px, base, n_frames, xx, yy, parts, to_px, gain, origin = (
        R.sw,
        R.scene,
        R.W,
        R.H,
        R.e,
        R.cm_per_px,
        R.base,
        R.n_frames,
        R.xx,
        R.yy,
        R.parts,
        R.to_px,
        R.gain,
        R.origin,
    )
    # the optional parts, each from its own stream
    flow_px = None
    if scene.station_holding:  # the water (its ripples, its debris) moves back along the heading at U
        flow_px = np.array([-e[0], e[1]]) * sw.speed_cm_s / cm_per_px  # px/s, pixel v points down
    debris = None
    if scene.floor in ("backlit", "turbid"):  # particles carried in the water
        dr = _rng(scene.seed, "debris")
        nd = int(W * H / 12000)
        drift = flow_px if flow_px is not None else dr.normal(0, 8, 2)
        lvl = float(np.median(base[::8, ::8]))
        debris = (
            dr.uniform(0, W, nd),
            dr.uniform(0, H, nd),
            dr.uniform(0.8, 2.0, nd),
            lvl * dr.uniform(0.3, 0.7, nd),
            drift,
        )
    vmap = corner = None
    if scene.vignette > 0:
        vmap, corner = _vignette(scene, H, W, xx, yy)
    gains = _exposure(scene, n_frames) if scene.exposure_drift > 0 else None
    wall_layer = wall_mask = None
    if "wall" in parts:
        parts["wall"]["seed"] = scene.seed
        wall_layer, wall_mask = _draw_wall(parts["wall"], base, to_px, cm_per_px, H, W, xx, yy)
        wall_layer *= gain[..., None]
        wall_mask = wall_mask[..., None]

    def frame_edge_cm(ax, sg):  # the pool coordinate of the frame's edge on a side
        if ax == 0:
            return float(origin[0] + (W - 1) * cm_per_px if sg > 0 else origin[0])
        return float(origin[1] if sg > 0 else origin[1] - (H - 1) * cm_per_px)

    if "wall" in parts:
        parts["wall"]["in_view_cm"] = float(abs(frame_edge_cm(*parts["wall"]["side"]) - parts["wall"]["inner_cm"]))
    hand = parts.get("hand")
    if hand is not None:  # the hand comes in from the frame's edge on its side
        ax, sg = hand["side"]
        hand["edge_cm"] = frame_edge_cm(ax, sg) + sg * 2.0  # from just outside the view
        hand["reach_cm"] = float(abs(hand["edge_cm"] - hand["tip_line_cm"]))
    second = parts.get("second")
    gaps = {"hand": math.inf, "second": math.inf, "wall": math.inf}  # lower bounds, cm
    R.__dict__.update(
        flow_px=flow_px,
        debris=debris,
        vmap=vmap,
        corner=corner,
        gains=gains,
        wall_layer=wall_layer,
        wall_mask=wall_mask,
        hand=hand,
        second=second,
        gaps=gaps,
    )


def _writer(R, out):
    """OpenCV's writer for the clip (monochrome for a grayscale scene)."""
    import cv2

    scene, fps, W, H = R.scene, R.fps, R.W, R.H
    writer = (
        cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*scene.codec), fps, (W, H), isColor=False)
        if scene.grayscale
        else cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*scene.codec), fps, (W, H))
    )
    if not writer.isOpened():
        raise ValueError(f"{out}: OpenCV cannot write {scene.codec}")
    return writer


def _drawers(R):
    """The per-frame drawing helpers: the swimmer (blurred over the exposure), its shadow, and
    pixel -> pool cm. Returns (draw_swimmer, draw_shadow, pool_of)."""
    import cv2

    scene, fps, W, H, cm_per_px, to_px, gain, haze, origin = (
        R.scene,
        R.fps,
        R.W,
        R.H,
        R.cm_per_px,
        R.to_px,
        R.gain,
        R.haze,
        R.origin,
    )
    sub = max(1, scene.blur_subframes)
    # ripples are computed on a coarse grid (they are smooth) and interpolated up
    q = 4
    yq, xq = np.mgrid[0:H:q, 0:W:q].astype(np.float32)

    def draw_swimmer(img, sw, pose, t):
        """The swimmer (and its markers), drawn at several instants across the exposure and
        averaged (inside the box they sweep); returns its outlines' pixel points."""
        shapes, fins = [], []
        for k in range(sub):
            tk = t - (scene.shutter_frames / fps) * (k / (sub - 1) if sub > 1 else 0.0)
            poly, P = sw.outline_cm(tk)
            s_c, Pc = sw.centreline_cm(tk)
            shapes.append((to_px(pose.pool(poly, tk)), to_px(pose.pool(P, tk)), s_c, to_px(pose.pool(Pc, tk))))
            if scene.fin_opacity < 1:
                fins.append(to_px(pose.pool(sw.fin_outline_cm(tk), tk)))
        allp = np.vstack([sh[0] for sh in shapes])
        pad = int(scene.marker_radius_cm / cm_per_px) + 4
        u0, v0 = max(int(allp[:, 0].min()) - pad, 0), max(int(allp[:, 1].min()) - pad, 0)
        u1, v1 = min(int(allp[:, 0].max()) + pad + 1, W), min(int(allp[:, 1].max()) + pad + 1, H)
        crop = img[v0:v1, u0:u1]
        acc = np.zeros_like(crop)
        off = np.array([u0, v0], float)
        g_here = float(gain[min(max((v0 + v1) // 2, 0), H - 1), min(max((u0 + u1) // 2, 0), W - 1)])
        col = tuple(float(v) * g_here for v in sw.body_bgr)
        dark = tuple(0.75 * v for v in col)
        thick = max(1, int(round(0.25 * sw.max_width_cm / cm_per_px)))
        r_px = scene.marker_radius_cm / cm_per_px
        for j, (px, mid, s_c, cen) in enumerate(shapes):
            layer = crop.copy()
            cv2.fillPoly(layer, [np.round((px - off) * 16).astype(np.int32)], col, cv2.LINE_AA, shift=4)
            if fins:  # a translucent fin: part of the water behind it shows through
                fm = np.zeros(crop.shape[:2], np.float32)
                cv2.fillPoly(fm, [np.round((fins[j] - off) * 16).astype(np.int32)], 1.0, cv2.LINE_AA, shift=4)
                layer += (np.float32(1 - scene.fin_opacity) * fm)[..., None] * (crop - layer)
            cv2.polylines(
                layer,
                [np.round((mid[: int(0.8 * len(mid))] - off) * 16).astype(np.int32)],
                False,
                dark,
                thick,
                cv2.LINE_AA,
                shift=4,
            )  # a darker stripe along the back
            for which, name in (("head", sw.head_marker), ("tail", sw.tail_marker)):
                if name is None:
                    continue
                at = sw.head_length_cm / 2 if which == "head" else sw.body_length_cm
                c = np.array([np.interp(at, s_c, cen[:, 0]), np.interp(at, s_c, cen[:, 1])]) - off
                rr = r_px if which == "head" else 0.8 * r_px
                cv2.circle(
                    layer,
                    (int(round(c[0] * 16)), int(round(c[1] * 16))),
                    int(round(rr * 16)),
                    tuple(g_here * v for v in MARKER_BGR[name]),
                    -1,
                    cv2.LINE_AA,
                    shift=4,
                )
            acc += layer
        drawn = acc / sub
        if haze > 0:  # the water between the swimmer and the camera takes part of its contrast
            drawn = crop + np.float32(1 - haze) * (drawn - crop)
        img[v0:v1, u0:u1] = drawn
        return allp

    shadow = None
    if scene.shadow_cm > 0:  # a soft shadow on the floor, offset in one drawn direction
        ang = float(_rng(scene.seed, "shadow").uniform(0, 2 * np.pi))
        shadow = {
            "offset_px": np.array([math.cos(ang), -math.sin(ang)]) * scene.shadow_cm / cm_per_px,
            "direction_deg": math.degrees(ang),
            "darkness": 0.4,
            "blur_cm": 1.5,
        }

    def draw_shadow(img, sw, pose, t):
        poly, _ = sw.outline_cm(t)
        px = to_px(pose.pool(poly, t)) + shadow["offset_px"]
        sig = shadow["blur_cm"] / cm_per_px
        pad = int(3 * sig) + 2
        u0, v0 = max(int(px[:, 0].min()) - pad, 0), max(int(px[:, 1].min()) - pad, 0)
        u1, v1 = min(int(px[:, 0].max()) + pad + 1, W), min(int(px[:, 1].max()) + pad + 1, H)
        if u1 <= u0 or v1 <= v0:
            return
        m = np.zeros((v1 - v0, u1 - u0), np.float32)
        cv2.fillPoly(m, [np.round((px - [u0, v0]) * 16).astype(np.int32)], 1.0, cv2.LINE_AA, shift=4)
        m = cv2.GaussianBlur(m, (0, 0), sig)
        img[v0:v1, u0:u1] *= (1 - np.float32(shadow["darkness"]) * m)[..., None]

    def pool_of(pxp):  # pixel points -> pool cm
        return np.stack([origin[0] + pxp[:, 0] * cm_per_px, origin[1] - pxp[:, 1] * cm_per_px], 1)

    R.__dict__.update(sub=sub, q=q, yq=yq, xq=xq, shadow=shadow)
    return draw_swimmer, draw_shadow, pool_of


def _draw_frame(R, i: int, writer, draw_swimmer, draw_shadow, pool_of) -> None:
    """Frame i: ripples and caustics, debris, shadows, the swimmers, the wall, the hand, glints,
    vignette, exposure, noise; written."""
    import cv2

    (
        sw,
        scene,
        fps,
        W,
        H,
        xx,
        yy,
        xq,
        yq,
        base,
        flow_px,
        waves,
        debris,
        shadow,
        pose,
        second,
        gaps,
        parts,
        wall_layer,
        wall_mask,
        hand,
        to_px,
        cm_per_px,
        glints,
        rng,
        vmap,
        gains,
        noise,
    ) = (
        R.sw,
        R.scene,
        R.fps,
        R.W,
        R.H,
        R.xx,
        R.yy,
        R.xq,
        R.yq,
        R.base,
        R.flow_px,
        R.waves,
        R.debris,
        R.shadow,
        R.pose,
        R.second,
        R.gaps,
        R.parts,
        R.wall_layer,
        R.wall_mask,
        R.hand,
        R.to_px,
        R.cm_per_px,
        R.glints,
        R.rng,
        R.vmap,
        R.gains,
        R.noise,
    )
    t = i / fps
    ripple = np.zeros(yq.shape, np.float32)
    dx = np.zeros(yq.shape, np.float32)
    xr, yr = (xq, yq) if flow_px is None else (xq - np.float32(flow_px[0] * t), yq - np.float32(flow_px[1] * t))
    for ang, wl_px, f_r, ph in waves:
        arg = (2 * np.pi / wl_px) * (xr * math.cos(ang) + yr * math.sin(ang)) - 2 * np.pi * f_r * t + ph
        ripple += np.sin(arg)
        dx += np.cos(arg)
    ripple = cv2.resize(ripple, (W, H), interpolation=cv2.INTER_LINEAR)
    img = base * (1 + scene.caustics / 3 * ripple)[..., None]
    if scene.ripple_px > 0:
        d = cv2.resize(dx, (W, H), interpolation=cv2.INTER_LINEAR) * (scene.ripple_px / 3)
        img = cv2.remap(img, xx + d, yy + d * 0.6, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    if debris is not None:
        du, dv, drad, dval, dvel = debris
        for u, v, rad, val in zip((du + dvel[0] * t) % W, (dv + dvel[1] * t) % H, drad, dval):
            cv2.circle(img, (int(u * 16), int(v * 16)), int(rad * 16), (val, val, val), -1, cv2.LINE_AA, 4)
    if shadow is not None:
        draw_shadow(img, sw, pose, t)
        if second is not None:
            draw_shadow(img, second["swimmer"], second["pose"], t)
    swimmers_px = draw_swimmer(img, sw, pose, t)
    if second is not None:
        sec_px = draw_swimmer(img, second["swimmer"], second["pose"], t)
        ax, sg = second["side"]
        a, b = pool_of(swimmers_px)[:, ax], pool_of(sec_px)[:, ax]
        gaps["second"] = min(gaps["second"], float(b.min() - a.max()) if sg > 0 else float(a.min() - b.max()))
        swimmers_px = np.vstack([swimmers_px, sec_px])
    if wall_layer is not None:
        img += wall_mask * (wall_layer - img)
        ax, sg = parts["wall"]["side"]
        a, line = pool_of(swimmers_px)[:, ax], parts["wall"]["inner_cm"]
        gaps["wall"] = min(gaps["wall"], float(line - a.max()) if sg > 0 else float(a.min() - line))
    if hand is not None:
        tip = _draw_hand(img, hand, t, to_px, cm_per_px)
        if tip is not None:
            ax, sg = hand["side"]
            a = pool_of(swimmers_px)[:, ax]
            gaps["hand"] = min(gaps["hand"], float(tip - a.max()) if sg > 0 else float(a.min() - tip))
            hand["deepest_cm"] = max(hand.get("deepest_cm", 0.0), abs(hand["edge_cm"] - tip))
    # glints: short-lived bright specks
    for g in range(len(glints)):
        if glints[g] is None or glints[g][3] <= 0:
            glints[g] = [rng.uniform(0, W), rng.uniform(0, H), rng.uniform(1.0, 3.0), int(rng.integers(2, 8))]
        u, v, r, left = glints[g]
        cv2.circle(img, (int(u), int(v)), int(round(r)), (250.0, 250.0, 250.0), -1, cv2.LINE_AA)
        glints[g][3] = left - 1
    if vmap is not None:
        img *= vmap[..., None]
    if gains is not None:
        img *= gains[i]
    if scene.noise_sigma > 0:
        img += noise[int(rng.integers(len(noise)))]  # a bank of noise frames, drawn from at random
    frame = np.clip(img, 0, 255, out=img).astype(np.uint8)
    writer.write(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if scene.grayscale else frame)


def _document(R, out) -> dict:
    """The clip's JSON (calibration, truth, the swimmer, the scene, the nuisances), written beside it."""
    sw, scene, cm_per_px, n_frames, fps, W, H, origin, parts, gaps, gains, corner, haze, shadow, second = (
        R.sw,
        R.scene,
        R.cm_per_px,
        R.n_frames,
        R.fps,
        R.W,
        R.H,
        R.origin,
        R.parts,
        R.gaps,
        R.gains,
        R.corner,
        R.haze,
        R.shadow,
        R.second,
    )
    # the origin of the scale calibration is the top-left pixel: the pool frame here is shifted by ``origin``
    doc = {
        "generator": "bcfrepl.video.fishgen",
        "cm_per_px": cm_per_px,
        "n_frames": n_frames,
        "fps": fps,
        "size": [W, H],
        "truth": scene_truth(sw, scene),
        "swimmer": asdict(sw),
        "scene": asdict(scene),
        "pool_origin_cm": origin.tolist(),
    }
    extra = _describe(scene, parts, gaps, gains, corner, haze)
    if shadow is not None:
        extra["shadow"] = {k: (v if k != "offset_px" else v.tolist()) for k, v in shadow.items()}
        extra["shadow"]["offset_cm"] = scene.shadow_cm
    if scene.fin_opacity < 1:
        extra["fin_opacity"] = scene.fin_opacity
    if extra:
        doc["nuisances"] = extra
    if second is not None:
        s2 = second["swimmer"]
        doc["second_swimmer"] = {
            "truth": scene_truth(s2, scene, "second"),
            "swimmer": asdict(s2),
            "pool_offset_cm": second["pose"].offset.tolist(),
            "body_length_ratio": s2.body_length_cm / sw.body_length_cm,
            "min_gap_to_main_cm": gaps["second"],
        }
    Path(out).with_suffix(".json").write_text(json.dumps(doc, indent=1))
    return doc


def _describe(scene: Scene, parts: dict, gaps: dict, gains, corner, haze: float) -> dict:
    """What the optional parts did, for the JSON (empty for the default scene)."""
    side_name = {(0, -1): "left", (0, 1): "right", (1, -1): "bottom", (1, 1): "top"}
    gaps = {k: (None if math.isinf(v) else v) for k, v in gaps.items()}  # None: never in view together
    d = {}
    if scene.floor != "blue_tiles" or haze > 0:
        d["floor"] = scene.floor
        d["haze"] = haze
    if scene.grayscale:
        d["grayscale_stream"] = "monochrome (VideoWriter isColor=False)"
    if corner is not None:
        d["vignette"] = {"corner": corner, "strength": scene.vignette}
    if gains is not None:
        d["exposure_gain_bgr"] = np.round(gains, 4).tolist()
    if "wall" in parts:
        w = parts["wall"]
        d["occluder"] = {
            "kind": w["style"],
            "side": side_name[w["side"]],
            "band_cm": w["band_cm"],
            "in_view_cm": w["in_view_cm"],
            "min_gap_to_swimmer_cm": gaps["wall"],
        }
    if "hand" in parts:
        h = parts["hand"]
        d["occluder"] = {
            "kind": "hand",
            "side": side_name[h["side"]],
            "in_view_s": [h["t_in_s"], h["t_out_s"] + h["ramp_s"]],
            "min_gap_to_swimmer_cm": gaps["hand"],
            "deepest_in_view_cm": h.get("deepest_cm", 0.0) - 2.0,
        }
    if "second" in parts:
        d["second_swimmer_side"] = side_name[parts["second"]["side"]]
    return d

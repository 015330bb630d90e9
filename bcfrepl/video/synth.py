"""Synthetic overhead pool footage of the simulated BCFbot, with its ground truth (Sec. 4.2, 5.1-5.2).

The paper films the robot from above, on the thrust mount (Fig. 6a) and swimming in a
2.5 m x 4 m pool (Fig. 6b, 10). No footage of it is public, so the video analysis is
checked on footage rendered from the simulation, where the truth is known:

1. one :class:`bcfrepl.sim.BatchSim` run (swimming from rest for ``settle_s``, then the
   clip), every physics step recorded;
2. every frame rendered by MuJoCo's offscreen renderer (EGL, headless) from an overhead
   camera ``camera_height_m`` above the water, tilted by ``tilt_deg`` (slight perspective)
   and turned by ``yaw_deg`` against the pool axes, the robot's pose set from the recorded
   sensors (``root_x/y`` = head position, ``root_yaw`` = heading, joints = measured angles);
   a red disc marks the head centre and a green one the fin tip (``markers``);
3. the nuisances of a pool added with numpy / OpenCV: tiled floor (rendered), moving
   ripples (refraction warp and caustic light), specular glints, motion blur (the mean of
   ``blur_subframes`` renders across the exposure; by default this frame's and the previous
   one's: a shutter open for one frame period), uneven light, sensor noise, and the codec's compression
   (H.264 in a fragmented MP4 that survives truncation, or Motion-JPEG in AVI: :mod:`bcfrepl.video.containers`).

The ground truth is :func:`bcfrepl.video.analyze.midline_metrics` on the simulation's own
:class:`~bcfrepl.analysis.kinematics.Midline` (nose, joints, fin tip at every physics step
of the clip's time span): the same function the video analysis feeds, so the numbers
compare one for one. The truth file also holds the exact calibration (the homography of
the water plane at ``water_plane_z_m``), so ``--calib TRUTH.json`` works.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from ..errors import UsageError  # noqa: E402
from ..params import RobotParams  # noqa: E402
from .containers import CODECS, ClipWriter  # noqa: E402


@dataclass(frozen=True)
class SynthConfig:
    """What is filmed and how; every nuisance can be switched off (0)."""

    width_px: int = 1280
    height_px: int = 720
    fps: float = 30.0
    duration_s: float = 4.0  #: length of the clip
    settle_s: float = 4.0  #: swimming from rest before the clip starts (transient left out)
    mount: str = "swim"  #: 'swim' (free, Fig. 6b) or 'thrust' (head on the mount, Fig. 6a)
    markers: bool = True  #: red disc on the head centre, green disc on the fin tip
    camera_height_m: float = 2.0  #: camera above the water plane
    tilt_deg: float = 4.0  #: camera tilt from straight down (perspective)
    yaw_deg: float = 3.0  #: camera rotation about the vertical against the pool axes
    margin_m: float = 0.12  #: free water around the robot's path in the view
    water_plane_z_m: float = 0.025  #: the calibrated plane: the water surface at the robot's top
    ripple_px: float = 0.8  #: refraction displacement of the ripples (pixels, peak)
    caustics: float = 0.10  #: brightness modulation of the caustic light (fraction)
    glints: int = 14  #: specular glints alive at any time
    blur_subframes: int = 2  #: renders averaged per frame (motion blur); 1 = none
    shutter_frames: float = 1.0  #: exposure spanned by the blur subframes, in frame periods (1: with
    #: 2 subframes the older one is the previous frame's render, so a frame costs one render)
    uneven_light: float = 0.30  #: peak-to-peak gain variation across the frame (fraction)
    noise_sigma: float = 3.0  #: sensor noise, grey levels (of 255)
    seed: int = 0  #: every random nuisance draws from this seed

    def validate(self) -> None:
        if self.mount not in ("swim", "thrust"):
            raise UsageError(f"--mount: must be 'swim' or 'thrust', got {self.mount!r}")
        if not (16 <= self.width_px <= 4096 and 16 <= self.height_px <= 4096):
            raise UsageError(f"--size: width and height must be 16..4096 px, got {self.width_px}x{self.height_px}")
        if not (1 <= self.fps <= 240):
            raise UsageError(f"--fps: must be 1..240, got {self.fps}")
        if not (0 < self.duration_s <= 120):
            raise UsageError(f"--duration: must be in (0, 120] s, got {self.duration_s}")
        if self.settle_s < 0:
            raise UsageError(f"--settle: must be >= 0 s, got {self.settle_s}")
        if self.blur_subframes < 1:
            raise UsageError("blur_subframes must be >= 1")


# ---------------------------------------------------------------------------------------
# the scene
# ---------------------------------------------------------------------------------------
def render_mjcf(params, mount: str, cam: dict, config: SynthConfig) -> str:
    """The model's MJCF with a pool, markers, lighting and the synthetic camera added.

    Only visual elements are added (no mass, no collisions, no fluid), so the model's
    joint layout is the physics model's and a recorded pose can be replayed into it.
    """
    from ..model import make_mjcf

    p = params
    xml = make_mjcf(p, mount)
    W, H = config.width_px, config.height_px
    xml = re.sub(
        r"<visual>.*?</visual>",
        f'<visual><global offwidth="{max(W, 640)}" offheight="{max(H, 480)}"/>'
        '<quality shadowsize="0" offsamples="4"/><headlight ambient="0.35 0.35 0.35" '
        'diffuse="0.4 0.4 0.4" specular="0.1 0.1 0.1"/></visual>',
        xml,
        flags=re.S,
    )
    # tiled pool floor: light grout lines on blue tiles, 12.5 cm tiles
    xml = re.sub(
        r'<texture name="water".*?/>',
        '<texture name="water" type="2d" builtin="flat" rgb1="0.16 0.42 0.62" mark="edge" '
        'markrgb="0.45 0.65 0.78" width="256" height="256"/>',
        xml,
        flags=re.S,
    )
    xml = re.sub(
        r'<material name="water".*?/>', '<material name="water" texture="water" texrepeat="48 48" specular="0.1"/>', xml
    )
    xml = xml.replace('size="3 3 0.01"', 'size="3 3 0.01"')
    vis = 'contype="0" conaffinity="0" mass="0" fluidshape="none" group="2"'
    a, _, c = p.head_semi_axes_m
    if config.markers:
        head_marker = (
            f'<geom name="marker_head" type="cylinder" size="0.011 0.0008" pos="0 0 {c + 0.0008:.6g}" '
            f'rgba="0.85 0.05 0.05 1" {vis}/>'
        )
        xml = xml.replace('<site name="head" size="0.005"/>', '<site name="head" size="0.005"/>\n      ' + head_marker)
        tip_x = -(p.last_link_length_m + p.fin_chord_m)
        fin_marker = (
            f'<geom name="marker_fin" type="cylinder" size="0.008 0.0008" '
            f'pos="{tip_x:.6g} 0 {p.fin_span_m / 2 + 0.0008:.6g}" rgba="0.1 0.8 0.15 1" {vis}/>'
        )
        xml = re.sub(r'(<site name="fin_tip"[^>]*/>)', r"\1\n" + fin_marker, xml)
    camera = (
        f'<camera name="synth" pos="{cam["pos"][0]:.9g} {cam["pos"][1]:.9g} {cam["pos"][2]:.9g}" '
        f'xyaxes="{" ".join(f"{v:.9g}" for v in cam["xaxis"])} {" ".join(f"{v:.9g}" for v in cam["yaxis"])}" '
        f'fovy="{cam["fovy_deg"]:.9g}"/>'
    )
    light = (
        '<light pos="0.3 -0.4 3" dir="-0.1 0.13 -1" directional="true" diffuse="0.55 0.55 0.55" '
        'specular="0.3 0.3 0.3"/>'
    )
    xml = xml.replace('<light pos="0 0 3" dir="0 0 -1" directional="true"/>', light + "\n    " + camera)
    return xml


def place_camera(points_xy_m: np.ndarray, config: SynthConfig) -> dict:
    """Overhead camera framing every point (N, 2) with ``margin_m`` to spare."""
    lo = points_xy_m.min(axis=0) - config.margin_m
    hi = points_xy_m.max(axis=0) + config.margin_m
    c = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    aspect = config.width_px / config.height_px
    D = config.camera_height_m
    # turning the camera by yaw needs a larger view to keep the same box inside
    ya = math.radians(config.yaw_deg)
    hx = abs(half[0] * math.cos(ya)) + abs(half[1] * math.sin(ya))
    hy = abs(half[0] * math.sin(ya)) + abs(half[1] * math.cos(ya))
    half_h = max(hy, hx / aspect) * (1 + 2 * math.sin(math.radians(abs(config.tilt_deg))))
    fovy = 2 * math.degrees(math.atan(half_h / D))
    t = math.radians(config.tilt_deg)
    x = np.array([1.0, 0.0, 0.0])
    y = np.array([0.0, math.cos(t), math.sin(t)])
    z = np.cross(x, y)
    Rz = np.array([[math.cos(ya), -math.sin(ya), 0], [math.sin(ya), math.cos(ya), 0], [0, 0, 1]])
    x, y, z = Rz @ x, Rz @ y, Rz @ z
    target = np.array([c[0], c[1], config.water_plane_z_m])
    pos = target + D * z
    return {"pos": pos.tolist(), "xaxis": x.tolist(), "yaxis": y.tolist(), "zaxis": z.tolist(), "fovy_deg": fovy}


def project_px(cam: dict, world_xyz: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pinhole projection of world points (N, 3) to OpenCV pixel coordinates (N, 2)."""
    R = np.stack([cam["xaxis"], cam["yaxis"], cam["zaxis"]], 1)
    pc = (np.asarray(world_xyz, float) - np.asarray(cam["pos"])) @ R
    f = (height / 2) / math.tan(math.radians(cam["fovy_deg"]) / 2)
    u = width / 2 + f * pc[:, 0] / -pc[:, 2] - 0.5
    v = height / 2 - f * pc[:, 1] / -pc[:, 2] - 0.5
    return np.stack([u, v], 1)


# ---------------------------------------------------------------------------------------
# the nuisances
# ---------------------------------------------------------------------------------------
class Pool:
    """Ripples, caustics, glints, uneven light and noise for frames of one size."""

    def __init__(self, config: SynthConfig, px_per_m: float):
        self.c = config
        self.rng = np.random.default_rng(config.seed)
        W, H = config.width_px, config.height_px
        self.W, self.H = W, H
        self.lw, self.lh = max(W // 8, 8), max(H // 8, 8)  # the smooth fields are made small, then upscaled
        ly, lx = np.mgrid[0 : self.lh, 0 : self.lw].astype(np.float32)
        self.lx, self.ly = lx * (W / self.lw) / px_per_m, ly * (H / self.lh) / px_per_m  # metres
        K = 7
        ang = self.rng.uniform(0, 2 * np.pi, K)
        lam_m = self.rng.uniform(0.04, 0.15, K)  # ripple wavelengths
        self.k = np.stack([np.cos(ang), np.sin(ang)], 1) * (2 * np.pi / lam_m)[:, None]
        # capillary-gravity waves: c^2 = g/k + sigma k / rho
        kk = 2 * np.pi / lam_m
        self.w = np.sqrt(9.81 * kk + 0.072 * kk**3 / 1000.0)
        self.ph = self.rng.uniform(0, 2 * np.pi, K)
        self.amp = self.rng.uniform(0.5, 1.0, K)
        # uneven light: a tilted gradient and a vignette, fixed for the clip
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        gx, gy = self.rng.normal(size=2)
        g = (gx * (xx / W - 0.5) + gy * (yy / H - 0.5)) / (abs(gx) + abs(gy) + 1e-9)
        r2 = ((xx / W - 0.5) ** 2 + (yy / H - 0.5) ** 2) / 0.5
        gain = 1.0 + config.uneven_light * (0.6 * g - 0.4 * r2)
        self.gain = (gain / gain.mean()).astype(np.float32)
        self.noise = np.zeros((H, W, 3), np.float32)
        import cv2

        cv2.setRNGSeed(int(config.seed))
        self.grid_x, self.grid_y = xx, yy
        s = np.arange(-7, 8, dtype=np.float32)
        self.sprite = np.exp(-(s[:, None] ** 2 + s[None] ** 2) / (2 * 2.0**2)).astype(np.float32)
        self.live: list[list[float]] = []  # [u, v, frames_left, intensity, du, dv]

    def _height(self, t: float):
        """Ripple height field (unit amplitude) and its gradient on the small grid."""
        h = np.zeros_like(self.lx)
        hx = np.zeros_like(self.lx)
        hy = np.zeros_like(self.lx)
        for k, w, ph, a in zip(self.k, self.w, self.ph, self.amp):
            arg = k[0] * self.lx + k[1] * self.ly - w * t + ph
            h += a * np.sin(arg)
            ca = a * np.cos(arg)
            kn = np.hypot(*k)
            hx += ca * k[0] / kn
            hy += ca * k[1] / kn
        n = self.amp.sum()
        return (h / n).astype(np.float32), (hx / n).astype(np.float32), (hy / n).astype(np.float32)

    def apply(self, rgb: np.ndarray, t: float) -> np.ndarray:
        """Frame (H, W, 3) float32 0..255 RGB -> uint8 BGR with every nuisance."""
        import cv2

        c = self.c
        img = rgb
        h, hx, hy = self._height(t)
        if c.ripple_px > 0:
            dx = cv2.resize(hx * c.ripple_px, (self.W, self.H), interpolation=cv2.INTER_LINEAR)
            dy = cv2.resize(hy * c.ripple_px, (self.W, self.H), interpolation=cv2.INTER_LINEAR)
            img = cv2.remap(img, self.grid_x + dx, self.grid_y + dy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        light = self.gain
        if c.caustics > 0:
            # caustics: bright where the surface focuses light (crests of the summed waves)
            ca = (np.clip(h, 0, None) ** 2 * 4 - 0.5) * c.caustics + 1.0
            light = light * cv2.resize(ca.astype(np.float32), (self.W, self.H))
        img *= light[..., None]
        if c.glints > 0:
            self._glints(img)
        if c.noise_sigma > 0:
            cv2.randn(self.noise, 0.0, float(c.noise_sigma))
            img += self.noise
        np.clip(img, 0, 255, out=img)
        return cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_RGB2BGR)

    def _glints(self, img: np.ndarray) -> None:
        while len(self.live) < self.c.glints:
            self.live.append(
                [
                    self.rng.uniform(8, self.W - 8),
                    self.rng.uniform(8, self.H - 8),
                    float(self.rng.integers(2, 7)),
                    self.rng.uniform(120, 320),
                    self.rng.normal(0, 2),
                    self.rng.normal(0, 2),
                ]
            )
        r = self.sprite.shape[0] // 2
        keep = []
        for g in self.live:
            u, v = int(g[0]), int(g[1])
            if r <= u < self.W - r and r <= v < self.H - r:
                img[v - r : v + r + 1, u - r : u + r + 1] += (g[3] * self.sprite)[..., None]
            g[0] += g[4]
            g[1] += g[5]
            g[2] -= 1
            if g[2] > 0:
                keep.append(g)
        self.live = keep


# ---------------------------------------------------------------------------------------
# the clip
# ---------------------------------------------------------------------------------------
def _pose_qpos(model, trace, i: int, mount: str) -> np.ndarray:
    """qpos of the render model at physics step i, from the recorded sensors."""
    import mujoco

    q = np.zeros(model.nq)
    hx, hy = trace.head_xy_m[0, i]
    vals = {"root_x": hx, "root_y": hy, "root_yaw": trace.heading_rad[0, i]}
    for j in range(trace.params.n_joints):
        vals[f"joint{j + 1}"] = trace.joint_pos_rad[0, i, j]
    for name, v in vals.items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid >= 0:
            q[model.jnt_qposadr[jid]] = v
    return q


def simulate(gait, params, config: SynthConfig):
    """The physics run behind a clip: (trace, index of the first frame's step)."""
    from ..sim import BatchSim

    sim = BatchSim(params, config.mount, nsim=1, nthread=1)
    sim.cpg.set(
        freq_hz=gait.freq_hz,
        psi_rad=np.array([gait.psi_rad]),
        amp_rad=np.array([gait.amp_rad]),
        offset_rad=np.array([gait.offsets_rad]),
    )
    sim.reset()
    nsteps = int(round((config.settle_s + config.duration_s) / sim.dt_s)) + 2
    return sim.run(nsteps)


def truth_midline(trace, params, t_from_s: float, t_to_s: float):
    """The simulation's own Midline (nose, joints, fin tip) over t_from < t <= t_to, in metres."""
    from ..analysis.kinematics import Midline
    from ..model import midline_arclength_m

    m = trace.select(t_from_s, t_to_s)
    ml = Midline(
        trace.time_s[m], trace.midline_xyz_m[0, m, :, :2], np.array(midline_arclength_m(params)), trace.head_xy_m[0, m]
    )
    return ml, trace.heading_rad[0, m]


def synthesize(gait, params: RobotParams, config: SynthConfig = SynthConfig(), out=None, progress: bool = True) -> dict:
    """Render a clip of ``gait`` by the robot of ``params`` (its head replaced by the gait's
    when the gait names one) to ``out`` (mp4/avi/mov) and return its ground truth.

    The truth (also written beside the clip as ``out`` with suffix ``.json``) holds the
    gait, the parameter set's name and digest, the configuration, the calibration
    (``image_px`` / ``pool_cm`` of four points on the water plane, exact), and ``truth``:
    :func:`bcfrepl.video.analyze.midline_metrics` of the simulation's Midline over the
    clip's time span.
    """
    import mujoco

    from .analyze import midline_metrics

    config.validate()
    if gait.head and gait.head != params.head:
        params = params.replace(head=gait.head)
    gait.validate(params)
    out = Path(out) if out is not None else None
    if out is not None and out.suffix.lower() not in CODECS:
        raise UsageError(f"--out: unsupported container {out.suffix!r}; use one of {sorted(CODECS)}")
    if out is not None and CODECS[out.suffix.lower()] == "libx264" and (config.width_px % 2 or config.height_px % 2):
        raise UsageError(
            f"--size: H.264 ({out.suffix}) needs an even width and height, got {config.width_px}x{config.height_px}"
        )

    trace = simulate(gait, params, config)
    dt = trace.dt_s
    n_frames = int(round(config.duration_s * config.fps))
    t0 = config.settle_s
    frame_t = t0 + np.arange(n_frames) / config.fps
    t_last = frame_t[-1]
    step_of = lambda t: int(np.clip(round(t / dt) - 1, 0, trace.time_s.size - 1))  # noqa: E731

    # camera framing the whole clip (every midline point of every step)
    exposure_s = config.shutter_frames / config.fps
    win = trace.select(t0 - exposure_s - 1e-9, t_last)
    pts = trace.midline_xyz_m[0, win, :, :2].reshape(-1, 2)
    cam = place_camera(np.vstack([pts, trace.head_xy_m[0, win]]), config)
    model = mujoco.MjModel.from_xml_string(render_mjcf(params, config.mount, cam, config))
    data = mujoco.MjData(model)
    W, Hh = config.width_px, config.height_px
    f_px = (Hh / 2) / math.tan(math.radians(cam["fovy_deg"]) / 2)
    px_per_m = f_px / config.camera_height_m
    pool = Pool(config, px_per_m)

    # exact calibration: four points on the water plane and their pixels
    lo, hi = pts.min(0) - config.margin_m / 2, pts.max(0) + config.margin_m / 2
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    img_px = project_px(cam, np.c_[corners, np.full(4, config.water_plane_z_m)], W, Hh)
    calibration = {
        "image_px": img_px.round(3).tolist(),
        "pool_cm": (corners * 100).round(4).tolist(),
        "source": "synthetic camera, exact (water plane)",
    }

    writer = None
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            writer = ClipWriter(out, config.fps, (W, Hh))
        except UsageError as e:
            raise UsageError(f"--out: {e}") from None
    opt = mujoco.MjvOption()
    opt.sitegroup[:] = 0
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_frames, desc="render", unit="frame")
    frames_px = []
    try:
        with mujoco.Renderer(model, Hh, W) as r:
            renders: dict = {}  # physics step -> image: a blur subframe on the previous frame's time is reused
            for tk in frame_t:
                acc = np.zeros((Hh, W, 3), np.float32)
                nsub = config.blur_subframes
                steps = [step_of(tk - (exposure_s * j / (nsub - 1) if nsub > 1 else 0.0)) for j in range(nsub)]
                for i in steps:
                    if i not in renders:
                        data.qpos[:] = _pose_qpos(model, trace, i, config.mount)
                        mujoco.mj_kinematics(model, data)
                        mujoco.mj_camlight(model, data)
                        r.update_scene(data, camera="synth", scene_option=opt)
                        renders[i] = r.render().copy()
                    acc += renders[i]
                for i in [i for i in renders if i < min(steps)]:
                    del renders[i]
                frame = pool.apply(acc / nsub, tk)
                if writer is not None:
                    writer.write(frame)
                else:
                    frames_px.append(frame)
                if bar is not None:
                    bar.update(1)
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()

    # truth over the clip's span: (first frame - one frame period, last frame]
    ml, heading = truth_midline(trace, params, t0 - 1.0 / config.fps, t_last)
    truth = midline_metrics(ml, heading, head_length_cm=200 * params.head_semi_axes_m[0])
    doc = {
        "what": "bcfrepl synthetic overhead footage, ground truth",
        "video": out.name if out is not None else None,
        "gait": asdict(gait),
        "params": params.name,
        "params_digest": params.digest(),
        "config": asdict(config),
        "camera": cam,
        "px_per_cm_nominal": px_per_m / 100,
        "n_frames": n_frames,
        "frame0_time_s": t0,
        "calibration": calibration,
        "truth": truth,
    }
    if out is not None:
        out.with_suffix(".json").write_text(json.dumps(doc, indent=1, allow_nan=True))
    else:
        doc["frames"] = frames_px
    return doc

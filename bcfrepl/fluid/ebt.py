"""Lighthill's elongated-body reactive forces for the BCFbot model (paper Sec. 4.1, 5.1, 6.1).

MuJoCo's ellipsoid fluid model is quasi-steady: it leaves out the acceleration part of added
mass (FACTS.md), i.e. the reactive force of large-amplitude elongated-body theory (EBT,
Lighthill 1971; applied to multibody swimming robots by Porez, Boyer & Ijspeert, IJRR 2014).
``fluid_model='ebt'`` adds it on top of the quasi-steady drag and lift, through the MuJoCo
passive-force plugin ``bcfrepl.ebt`` (``ebt_plugin.c``, compiled on first use against the
wheel's headers). Its parts and their parameters:

* **sections** (``ebt_section_coef``, ``ebt_added_mass_coef``): every link and the fin carry
  the strip-theory added mass m' = beta rho pi d^2 / 4 per length across their axis (d the
  section depth: ``link_height_m``, ``fin_span_m``) and m' L^3 / 12 in yaw, with Kirchhoff's
  reactive wrench (the slices' -d/dt(m w n) summed over the segment);
* **the head** (``head_added_mass_coef``): an ellipsoid's potential-flow added mass from Lamb's
  coefficients, anisotropic (surge << sway), plus its added yaw inertia. MuJoCo's body mass is
  isotropic, so this is applied as a force by the plugin, not as mass;
* **the trailing edge** (``ebt_trailing_edge_coef``): the lateral momentum shed into the wake,
  F = m_te (1/2 w^2 t - u w n) with m_te = beta rho pi s^2 / 4 at the fin's edge.

How it stays stable at 2 ms (``ebt_coupling='implicit'``): the added-mass accelerations are
solved with the step, (M + G' Ma G) qacc = f - G' Ma gdot, nothing lagged (the C file's header:
one dense Cholesky in C; :func:`reactive_qfrc` solves the equivalent Woodbury form, so the
test oracle is an independent formulation);
the trailing-edge force is linearly implicit in the edge velocity. ``'explicit'`` (lagged
accelerations) is kept to show that the fin's added mass, ~50x its own, diverges.

:func:`reference_step` is a slow numpy implementation of the same forces (a Python
``mjcb_passive`` on one ``MjData``), the test oracle of the C path.

The same plugin carries two terms beside any fluid family (:func:`needs_plugin`): the wave-making
drag of a body under a free surface (``surface_depth_m``, ``wave_drag_coef``;
:func:`wave_drag_N_per_m` is its formula, the oracle of the plugin's force) and the caudal fin's
foil lift (``foil_lift_coef``; :func:`foil_lift_slope_per_rad`). The library also registers the
actuator plugin ``bcfrepl.servo`` (a position servo with a dead band, ``servo_deadband_rad``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import RobotParams

HERE = Path(__file__).resolve().parent
PLUGIN_NAME = "bcfrepl.ebt"
U_GATE_M_S = 0.01  #: the trailing-edge term ramps in over u = 0 .. 1 cm/s (matches ebt_plugin.c)


# --------------------------------------------------------------------------------------
# the plugin library
_LOADED: list = []


def plugin_library(force: bool = False) -> Path:
    """Build (if stale) ``libbcfrepl_ebt.so`` beside this file; return its path."""
    from ..native import build_ext

    return build_ext(HERE / "ebt_plugin.c", HERE / "libbcfrepl_ebt.so", mujoco_flags(), force=force)


def mujoco_flags() -> tuple:
    """Include path and link flags for code built against the mujoco wheel's headers and library."""
    import mujoco

    base = Path(mujoco.__file__).resolve().parent
    libs = sorted(base.glob("libmujoco.so*"))
    if not libs:
        raise RuntimeError(f"no libmujoco.so* beside {base}")
    return (f"-I{base / 'include'}", str(libs[0]), f"-Wl,-rpath,{base}")


def load_plugin() -> None:
    """Register the plugin with MuJoCo once per process (MuJoCo refuses a second registration)."""
    if _LOADED:
        return
    import mujoco

    lib = plugin_library()
    mujoco.mj_loadPluginLibrary(str(lib))
    _LOADED.append(lib)


# --------------------------------------------------------------------------------------
# added masses from the parameter set
def lamb_coefficients(a: float, b: float, c: float) -> tuple[float, float, float]:
    """Lamb's alpha0, beta0, gamma0 of an ellipsoid with semi-axes a, b, c (Lamb, Hydrodynamics, Art. 114)."""
    from scipy.integrate import quad

    def integ(s2):
        f = lambda lam: a * b * c / ((s2 + lam) * np.sqrt((a * a + lam) * (b * b + lam) * (c * c + lam)))
        return quad(f, 0, np.inf, limit=200)[0]

    return integ(a * a), integ(b * b), integ(c * c)


def ellipsoid_added_mass(semi_axes_m, fluid_density_kg_m3: float) -> dict:
    """Potential-flow added mass of an ellipsoid moving in the x-y plane: surge, sway, yaw (about z).

    m_x = alpha0 / (2 - alpha0) rho V; m_y likewise with beta0;
    I_z = rho V / 5 (a^2 - b^2)^2 (beta0 - alpha0) / (2 (a^2 - b^2) + (a^2 + b^2)(alpha0 - beta0))  (Lamb Art. 373).
    """
    a, b, c = semi_axes_m
    rho_v = fluid_density_kg_m3 * 4.0 / 3.0 * np.pi * a * b * c
    al, be, _ = lamb_coefficients(a, b, c)
    if abs(a - b) < 1e-12:
        iz = 0.0
    else:
        iz = rho_v / 5 * (a * a - b * b) ** 2 * (be - al) / (2 * (a * a - b * b) + (a * a + b * b) * (al - be))
    return {
        "surge_kg": al / (2 - al) * rho_v,
        "sway_kg": be / (2 - be) * rho_v,
        "yaw_kg_m2": float(iz),
        "displaced_kg": rho_v,
    }


def added_mass_per_length_kg_m(depth_m: float, p: RobotParams) -> float:
    """Strip theory: beta rho pi d^2 / 4 for a section of depth d."""
    return p.ebt_added_mass_coef * p.fluid_density_kg_m3 * np.pi * depth_m**2 / 4


@dataclass(frozen=True)
class Section:
    """One rigid segment's added mass about its centre (body frame, x forward)."""

    name: str
    body: int  #: MuJoCo body id
    centre_m: tuple  #: (x, y) in the body frame
    surge_kg: float
    sway_kg: float
    yaw_kg_m2: float


GRAVITY_M_S2 = 9.81  #: the free surface's restoring gravity (the planar model itself has gravity off)


def wave_drag_N_per_m(speed_m_s, half_height_m: float, depth_m: float, fluid_density_kg_m3: float, coef: float = 1.0):
    """Wave-making drag per unit crest-parallel extent of a section of half-height ``a`` whose centre runs
    at ``depth_m`` under a free surface: Lamb's (Hydrodynamics Art. 247; Havelock 1926) submerged
    cylinder, R' = 4 pi^2 rho g^3 a^4 U^-4 exp(-2 g h / U^2), written as
    4 pi^2 rho U^2 a (a/h)^3 gam^3 exp(-2 gam), gam = g h / U^2, times ``coef``. It peaks at gam = 1.5
    and vanishes in deep water and at rest. ``depth_m`` below ``a`` is read as ``a`` (the doublet's
    validity ends there). The plugin's formula (ebt_plugin.c, 'wave')."""
    U = np.asarray(speed_m_s, float)
    h = max(float(depth_m), float(half_height_m))
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        gam = GRAVITY_M_S2 * h / U**2
        r = coef * 4 * np.pi**2 * fluid_density_kg_m3 * U**2 * half_height_m * (half_height_m / h) ** 3
        out = r * gam**3 * np.exp(-2 * gam)
    return np.where(U > 1e-6, np.nan_to_num(out, nan=0.0, posinf=0.0), 0.0)


def foil_lift_slope_per_rad(span_m: float, chord_m: float) -> float:
    """Lift slope of a low-aspect-ratio plate, 2 pi AR / (AR + 2), AR = span / chord (Helmbold's
    simple form; it tends to 2 pi for a long wing and to pi AR for a short one)."""
    ar = span_m / chord_m
    return float(2 * np.pi * ar / (ar + 2))


@dataclass(frozen=True)
class WaveSection:
    """A section's wave-making geometry: centre (body frame), half-height, length, width."""

    name: str
    body: int
    centre_m: tuple
    half_height_m: float
    length_m: float
    width_m: float


@dataclass(frozen=True)
class EbtConfig:
    sections: tuple
    te_body: int
    te_pos_m: tuple
    te_mass_kg: float  #: m_te (kg/m) times the trailing-edge coefficient
    implicit: bool
    wave: tuple = ()  #: WaveSection's (the surface term; empty: deep water)
    wave_depth_m: float = float("inf")
    wave_coef: float = 0.0
    foil: tuple = ()  #: (body, px, py, chord, area, lift slope, stall, coef) of the fin's foil term; empty: off

    def attributes(self) -> dict:
        sec = " ".join(
            f"{s.body} {s.centre_m[0]:.12g} {s.centre_m[1]:.12g} {s.surge_kg:.12g} {s.sway_kg:.12g} "
            f"{s.yaw_kg_m2:.12g} 0"
            for s in self.sections
            if s.surge_kg > 0 or s.sway_kg > 0 or s.yaw_kg_m2 > 0
        )
        te = (
            f"{self.te_body} {self.te_pos_m[0]:.12g} {self.te_pos_m[1]:.12g} {self.te_mass_kg:.12g}"
            if self.te_mass_kg > 0
            else ""
        )
        out = {"sections": sec, "te": te, "coupling": "implicit" if self.implicit else "explicit"}
        if self.wave:
            out["wave"] = f"{GRAVITY_M_S2:.12g} {self.wave_depth_m:.12g} {self.wave_coef:.12g} " + " ".join(
                f"{w.body} {w.centre_m[0]:.12g} {w.centre_m[1]:.12g} {w.half_height_m:.12g} {w.length_m:.12g} "
                f"{w.width_m:.12g}"
                for w in self.wave
            )
        if self.foil:
            out["foil"] = " ".join(f"{x:.12g}" for x in self.foil)
        return out


def needs_plugin(p: RobotParams) -> bool:
    """Whether a parameter set's model carries the passive plugin: the reactive forces (fluid_model
    'ebt'), the surface term or the foil term."""
    return p.fluid_model == "ebt" or p.surface_term or p.foil_lift_coef > 0


def config_for(p: RobotParams) -> EbtConfig:
    """The plugin's configuration for a parameter set. Body ids follow make_mjcf's nesting:
    world 0, head 1, link i at 1 + i. The reactive parts only with fluid_model 'ebt'; the surface
    and foil terms with any fluid model."""
    cfg = _reactive_config(p)
    n = p.n_joints
    lengths = [p.joint_spacing_m] * (n - 1) + [p.last_link_length_m]
    wave = ()
    if p.surface_term:  # the head and the links; the 0.7 mm fin, edgewise, makes no waves of its own
        ax, ay, az = p.head_semi_axes_m
        wave = (WaveSection("head", 1, (0.0, 0.0), az, 2 * ax, 2 * ay),) + tuple(
            WaveSection(f"link{i + 1}", 2 + i, (-L / 2, 0.0), p.link_height_m / 2, L, p.link_width_m)
            for i, L in enumerate(lengths)
        )
    foil = ()
    if p.foil_lift_coef > 0:
        ch, sp = p.fin_chord_m, p.fin_span_m
        foil = (
            1 + n,
            -lengths[-1] - 0.75 * ch,
            0.0,
            ch,
            ch * sp,
            foil_lift_slope_per_rad(sp, ch),
            p.foil_stall_rad,
            p.foil_lift_coef,
        )
    return EbtConfig(
        cfg.sections,
        cfg.te_body,
        cfg.te_pos_m,
        cfg.te_mass_kg,
        cfg.implicit,
        wave,
        p.surface_depth_m,
        p.wave_drag_coef,
        foil,
    )


def _reactive_config(p: RobotParams) -> EbtConfig:
    n = p.n_joints
    if p.fluid_model != "ebt":
        return EbtConfig((), 1 + n, (0.0, 0.0), 0.0, p.ebt_coupling == "implicit")
    lengths = [p.joint_spacing_m] * (n - 1) + [p.last_link_length_m]
    head = ellipsoid_added_mass(p.head_semi_axes_m, p.fluid_density_kg_m3)
    k = p.head_added_mass_coef
    secs = [Section("head", 1, (0.0, 0.0), k * head["surge_kg"], k * head["sway_kg"], k * head["yaw_kg_m2"])]
    ml = added_mass_per_length_kg_m(p.link_height_m, p) * p.ebt_section_coef
    for i, L in enumerate(lengths):
        secs.append(Section(f"link{i + 1}", 2 + i, (-L / 2, 0.0), 0.0, ml * L, ml * L**3 / 12))
    mf = added_mass_per_length_kg_m(p.fin_span_m, p)
    ch = p.fin_chord_m
    secs.append(
        Section(
            "fin",
            1 + n,
            (-lengths[-1] - ch / 2, 0.0),
            0.0,
            mf * ch * p.ebt_section_coef,
            mf * ch**3 / 12 * p.ebt_section_coef,
        )
    )
    return EbtConfig(
        tuple(secs), 1 + n, (-lengths[-1] - ch, 0.0), mf * p.ebt_trailing_edge_coef, p.ebt_coupling == "implicit"
    )


def plugin_xml(cfg: EbtConfig) -> str:
    attrs = "".join(f'<config key="{k}" value="{v}"/>' for k, v in cfg.attributes().items())
    return (
        f'  <extension>\n    <plugin plugin="{PLUGIN_NAME}">\n      <instance name="ebt">{attrs}</instance>\n'
        f"    </plugin>\n  </extension>\n"
    )


def patch_mjcf(xml: str, params: RobotParams, mount: str, plugin: bool = True) -> str:
    """The quasi-steady model's XML with the passive plugin added (``plugin=False``: unchanged, for the
    numpy reference). Loads the plugin library into MuJoCo."""
    if not plugin or not needs_plugin(params):
        return xml
    load_plugin()
    cfg = config_for(params)
    m = re.search(r"<compiler[^>]*/>\n", xml)
    if m is None:
        raise ValueError("patch_mjcf: no <compiler .../> element in the model")
    return xml[: m.end()] + plugin_xml(cfg) + xml[m.end() :]


# --------------------------------------------------------------------------------------
# the numpy reference (slow: one MjData, Python per step)
def _frame(d, body, c):
    R = d.xmat[body].reshape(3, 3)
    pt = d.xpos[body] + R[:, 0] * c[0] + R[:, 1] * c[1]
    t = R[:2, 0] / np.hypot(R[0, 0], R[1, 0])
    return pt, t, np.array([-t[1], t[0]])


def reactive_qfrc(m, d, cfg: EbtConfig, lam_prev: np.ndarray, qacc_prev: np.ndarray):
    """Generalized reactive force (nv,) and the new multipliers, computed as ebt_plugin.c does."""
    import mujoco

    nv = m.nv
    q = np.zeros(nv)
    rows, gdot, masses = [], [], []
    for s in cfg.sections:
        if not (s.surge_kg > 0 or s.sway_kg > 0 or s.yaw_kg_m2 > 0):
            continue
        pt, t, n = _frame(d, s.body, s.centre_m)
        jp, jr, jdp, jdr = (np.zeros((3, nv)) for _ in range(4))
        mujoco.mj_jac(m, d, jp, jr, pt, s.body)
        mujoco.mj_jacDot(m, d, jdp, jdr, pt, s.body)
        v, W = jp[:2] @ d.qvel, jr[2] @ d.qvel
        ad, aw = jdp[:2] @ d.qvel, jdr[2] @ d.qvel
        u, w = v @ t, v @ n
        dm = s.sway_kg - s.surge_kg
        F = dm * W * (w * t + u * n)
        q += jp[:2].T @ F + jr[2] * (-dm * u * w)
        for mass, g, gd in (
            (s.surge_kg, t @ jp[:2], t @ ad),
            (s.sway_kg, n @ jp[:2], n @ ad),
            (s.yaw_kg_m2, jr[2], aw),
        ):
            if mass > 0:
                rows.append(g), gdot.append(gd), masses.append(mass)
    lam = np.zeros(0)
    if rows:
        G, gdot, Ma = np.array(rows), np.array(gdot), np.array(masses)
        if cfg.implicit:
            M = np.zeros((nv, nv))
            mujoco.mj_fullM(m, d, M)
            A = G @ np.linalg.solve(M, G.T)
            mujoco.mj_fwdActuation(m, d)
            bias = np.zeros(nv)
            mujoco.mj_rne(m, d, 0, bias)
            b = G @ np.linalg.solve(M, d.qfrc_passive + q + d.qfrc_actuator - bias)
            lam = np.linalg.solve(A + np.diag(1 / Ma), -(b + gdot))
        else:
            lam = -Ma * (G @ qacc_prev + gdot)
        q += G.T @ lam
    if cfg.te_mass_kg > 0:
        pt, t, n = _frame(d, cfg.te_body, cfg.te_pos_m)
        jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jac(m, d, jp, jr, pt, cfg.te_body)
        v = jp[:2] @ d.qvel
        u, w = v @ t, v @ n
        mte = cfg.te_mass_kg * float(np.clip(u / U_GATE_M_S, 0, 1))
        F = mte * (0.5 * w * w * t - u * w * n)
        if cfg.implicit and mte > 0:
            D = mte * (w * np.outer(t, n) - w * np.outer(n, t) - u * np.outer(n, n))
            M = np.zeros((nv, nv))
            mujoco.mj_fullM(m, d, M)
            J = jp[:2]
            Am = J @ np.linalg.solve(M, J.T)
            B = np.eye(2) - m.opt.timestep * D @ Am
            if abs(np.linalg.det(B)) > 1e-9:
                F = np.linalg.solve(B, F)
        q += jp[:2].T @ F
    return q, lam


def reference_step(model, data, cfg: EbtConfig, nsteps: int, ctrl: np.ndarray, record=lambda d: None):
    """Step ``data`` (a model *without* the plugin) ``nsteps`` times with the reactive forces
    computed in numpy through ``mjcb_passive``; ``ctrl`` is (nsteps, nu); ``record(d)`` after each step."""
    import mujoco

    state = {"lam": np.zeros(sum((s.surge_kg > 0) + (s.sway_kg > 0) + (s.yaw_kg_m2 > 0) for s in cfg.sections))}

    def cb(m, d):
        q, lam = reactive_qfrc(m, d, cfg, state["lam"], d.qacc.copy())
        state["lam"] = lam if lam.size else state["lam"]
        d.qfrc_passive[:] += q

    mujoco.set_mjcb_passive(cb)
    try:
        for k in range(nsteps):
            data.ctrl[:] = ctrl[k]
            mujoco.mj_step(model, data)
            record(data)
    finally:
        mujoco.set_mjcb_passive(None)

"""Typed, documented physical parameter sets of the simulated BCFbot (paper Sec. 3.4, 4.1).

Every number that reaches the MuJoCo model lives here, with its unit in its name and
its *source*: ``paper`` (stated in Hameed et al. 2025), ``assumption`` (our choice, the
paper is silent; the reason is in the doc string), ``mujoco-default`` (MuJoCo's own
default, kept on purpose) or ``calibration`` (fitted, see ``bcfrepl.selection.fluid_fit``).

A parameter set is a frozen dataclass, :class:`RobotParams`. Named sets:

``uncalibrated``
    The paper's geometry and MuJoCo's default fluid coefficients.
``inertia-water``, ``inertia-dmc-swimmer``
    MuJoCo's inertia-box fluid model with nothing fitted, in water (1000 kg/m^3) and at the
    density of dm_control's swimmer (3000 kg/m^3).
``calibrated``
    ``data/params/calibrated.json``, written by :mod:`bcfrepl.selection.fluid_fit`: the quasi-steady
    model with two fitted fluid coefficients (provenance in the file, the fit report beside it).
``calibrated-<family>``, ``calibrated-<family>-speed``
    ``data/params/selected/*.json``, written by the model-selection study (:mod:`bcfrepl.selection`,
    ``make calibrate``): one set per fluid model family (inertia, quasisteady, ebt), fitted to the
    three forces, or to the forces and one speed (``-speed``).
``default``
    The set every command uses unless told otherwise: the one :mod:`bcfrepl.selection` chose
    (:func:`default_name`; ``data/params/model_selection.json``).

A parameter *file* is JSON: ``{"base": "uncalibrated", "values": {"fluid_density_kg_m3": 1000}}``.
Unknown keys are an error (a typo must not silently leave the default in place).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SOURCES = ("paper", "assumption", "mujoco-default", "calibration", "datasheet", "literature")


def _p(value: Any, unit: str, source: str, doc: str, bounds: tuple | None = None):
    """A declared parameter; ``bounds`` (lower, upper) is the range its source allows (what a search may
    free), while ``value`` may be the ideal limit that leaves the term out (inf, 0)."""
    assert source in SOURCES, source
    meta = {"unit": unit, "source": source, "doc": doc}
    if bounds is not None:
        assert bounds[0] < bounds[1], bounds
        meta["bounds"] = tuple(bounds)
    return field(default=value, metadata=meta)


#: the fluid models a parameter set can name (``fluid_model``; ``--fluid`` on every command that simulates)
FLUID_MODELS = ("quasisteady", "ebt", "inertia")

#: fluid density of dm_control's own swimming tasks with the inertia-box model (suite/swimmer.xml: 3000;
#: suite/fish.xml: 5000), against water's 1000: the "as dm_control's swimmer" reading of the inertia model
DM_CONTROL_SWIMMER_DENSITY_KG_M3 = 3000.0
WATER_DENSITY_KG_M3 = 1000.0

# MuJoCo's default fluidcoef: blunt drag, slender drag, angular drag, Kutta lift, Magnus lift.
MUJOCO_DEFAULT_FLUIDCOEF = (0.5, 0.25, 1.5, 1.0, 1.0)


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the BCFbot model; see the module doc for sources."""

    # --- body plan (paper Sec. 4.1) --------------------------------------------------
    n_joints: int = _p(4, "1", "paper", "Four 1-DoF yaw joints (Sec. 4.1).")
    joint_spacing_m: float = _p(0.065, "m", "paper", "Distance between consecutive joints (Sec. 4.1).")
    last_link_length_m: float = _p(
        0.065,
        "m",
        "assumption",
        "Length of the segment behind joint 4 that carries the fin; the paper gives only the "
        "joint spacing, so the last segment is taken as long as the others.",
    )
    link_width_m: float = _p(0.02, "m", "assumption", "Lateral width of the rectangular link bars (servo housings).")
    link_height_m: float = _p(0.03, "m", "assumption", "Vertical height of the link bars.")
    body_density_kg_m3: float = _p(
        1000.0,
        "kg/m^3",
        "assumption",
        "Density of head and links: the robot is trimmed to neutral buoyancy (Sec. 4.2).",
    )

    # --- head (Fig. 2: big head with Pi and battery, small head for backward swimming) -
    head: str = _p("big", "-", "paper", "Which head is fitted: 'big' (Sec. 4-6.2) or 'small' (Sec. 6.3).")
    big_head_semi_axes_m: tuple = _p(
        (0.06, 0.03, 0.025),
        "m",
        "assumption",
        "Semi-axes (x forward, y lateral, z up) of the big ellipsoid head; 12 x 6 x 5 cm holds a "
        "Raspberry Pi 4B (8.5 x 5.6 cm) and a battery.",
    )
    small_head_semi_axes_m: tuple = _p(
        (0.04, 0.025, 0.02), "m", "assumption", "Semi-axes of the small head of Fig. 2 (right)."
    )
    big_head_mass_kg: float = _p(
        0.0,
        "kg",
        "assumption",
        "Mass of the big head; 0 means 'from the ellipsoid volume at body density' (neutral buoyancy, "
        "0.19 kg for 12 x 6 x 5 cm). Hardware bound 0.15 - 0.5 kg: a Raspberry Pi 4B (46 g), a 2S LiPo "
        "(60 - 130 g), a machined plastic shell (50 - 150 g) and ballast, trimmed neutrally buoyant, so a "
        "heavier head also displaces more water (Sec. 4.2, 6.3: 'a big and heavy head').",
    )
    small_head_mass_kg: float = _p(0.0, "kg", "assumption", "Mass of the small head; 0 = from volume.")
    big_head_yaw_inertia_kg_m2: float = _p(
        0.0,
        "kg m^2",
        "assumption",
        "Yaw inertia of the big head about its centre; 0 = a uniform ellipsoid of the head's mass, "
        "m (a^2 + b^2) / 5 (1.7e-4 kg m^2 at 0.19 kg). Hardware bound 0.5 - 2x that: the Pi and battery "
        "sit near the centre (less) or a battery at the nose end (more).",
    )
    small_head_yaw_inertia_kg_m2: float = _p(
        0.0, "kg m^2", "assumption", "Yaw inertia of the small head; 0 = uniform ellipsoid of its mass."
    )

    # --- caudal fin (Sec. 4.1: 0.7 mm carbon-fibre sheet) -----------------------------
    fin_thickness_m: float = _p(0.0007, "m", "paper", "Caudal fin sheet thickness (Sec. 4.1).")
    fin_chord_m: float = _p(0.07, "m", "assumption", "Fin length along the body axis.")
    fin_span_m: float = _p(0.08, "m", "assumption", "Fin height (dorso-ventral span).")
    fin_density_kg_m3: float = _p(1600.0, "kg/m^3", "assumption", "Carbon-fibre laminate density.")

    # --- servos (Sec. 4.1: position servos in every segment) --------------------------
    servo_kp_Nm_per_rad: float = _p(10.0, "N m/rad", "assumption", "Position-servo stiffness.")
    servo_kv_Nms_per_rad: float = _p(0.0, "N m s/rad", "assumption", "Position-servo velocity damping.")
    servo_torque_limit_Nm: float = _p(
        1.5,
        "N m",
        "datasheet",
        "Servo stall torque: the clamp of the position servo's torque, and with servo_no_load_speed_rad_s its "
        "torque-speed line (a 15 kg cm class servo). Bounds: standard-size servos that fit a 6.5 cm segment "
        "(Sec. 4.1): Hitec HS-645MG 0.77 - 0.94 N m (4.8 - 6 V), TowerPro MG996R 0.92 - 1.08 N m, Dynamixel "
        "AX-12A / XL430-W250 1.4 - 1.5 N m (11.1 - 12 V), waterproof digital servos up to ~2.5 N m.",
        bounds=(0.75, 2.5),
    )
    servo_no_load_speed_rad_s: float = _p(
        float("inf"),
        "rad/s",
        "datasheet",
        "No-load speed of the servo's output: the torque-speed line tau <= tau_stall (1 - omega / omega_0) of "
        "a DC-motor servo, modelled as the clamped position servo plus a back-EMF damping tau_stall / omega_0 "
        "on the joint (implicit in MuJoCo's integrator). inf = the ideal servo (no back-EMF). Bounds: 0.10 - "
        "0.24 s per 60 deg (HS-645MG 0.24 - 0.20 s at 4.8 - 6 V, MG996R 0.17 - 0.14 s; Dynamixel XL430-W250 "
        "57 - 61 rpm, AX-12A 59 rpm).",
        bounds=(4.4, 10.5),
    )
    servo_update_rate_hz: float = _p(
        float("inf"),
        "Hz",
        "datasheet",
        "How often the servo takes a new set point: the command is held between updates (zero-order hold, "
        "bcfrepl.sim). inf = continuous. Bounds: an analog hobby servo's 50 Hz PWM frame (20 ms; also a PCA9685 "
        "driver's default on a Raspberry Pi) to the 333 Hz a digital servo accepts.",
        bounds=(50.0, 333.0),
    )
    servo_deadband_rad: float = _p(
        0.0,
        "rad",
        "datasheet",
        "Dead band of the servo's position loop: no torque while |command - angle| is inside it, the error "
        "less the band outside (actuator plugin bcfrepl.servo). 0 = none. Bounds: a dead band width of 1 - 8 us "
        "of pulse (digital servos 1 - 2 us, MG996R 5 us, HS-645MG 8 us) at ~11 us per degree (500 - 2500 us "
        "over 180 deg).",
        bounds=(0.0016, 0.0126),
    )
    joint_range_rad: float = _p(1.2, "rad", "assumption", "Mechanical joint limit, +- (servo travel ~ +-70 deg).")
    joint_armature_kg_m2: float = _p(
        1e-4,
        "kg m^2",
        "assumption",
        "Reflected rotor inertia of each servo; also keeps the light fin stable at 2 ms (FACTS).",
    )
    joint_damping_Nms_per_rad: float = _p(0.0, "N m s/rad", "assumption", "Passive joint damping.")

    # --- fluid (MuJoCo's ellipsoid model) ----------------------------------------------
    fluid_density_kg_m3: float = _p(1000.0, "kg/m^3", "paper", "Water (the pool, Sec. 4.2).")
    fluid_viscosity_Pa_s: float = _p(0.0009, "Pa s", "assumption", "Water at ~25 C.")
    head_fluidcoef: tuple = _p(
        MUJOCO_DEFAULT_FLUIDCOEF,
        "1",
        "mujoco-default",
        "Head: blunt drag, slender drag, angular drag, Kutta lift, Magnus lift.",
    )
    link_fluidcoef: tuple = _p(MUJOCO_DEFAULT_FLUIDCOEF, "1", "mujoco-default", "Links: as head_fluidcoef.")
    fin_fluidcoef: tuple = _p(MUJOCO_DEFAULT_FLUIDCOEF, "1", "mujoco-default", "Fin: as head_fluidcoef.")

    fluid_model: str = _p(
        "quasisteady",
        "-",
        "assumption",
        "'quasisteady': MuJoCo's ellipsoid fluid model alone (the *_fluidcoef coefficients); 'ebt': plus "
        "Lighthill's elongated-body reactive forces (bcfrepl.fluid), the added-mass part MuJoCo leaves out "
        "(FACTS.md); 'inertia': MuJoCo's inertia-box model (quadratic and viscous drag on each body's "
        "equivalent inertia box, no lift; what dm_control's swimmer and fish use), set by the fluid density "
        "and viscosity only (the *_fluidcoef are ignored).",
    )
    ebt_added_mass_coef: float = _p(
        1.0,
        "1",
        "assumption",
        "beta: added mass per length of a section of depth d is beta rho pi d^2 / 4 (links: link_height_m, "
        "fin and trailing edge: fin_span_m). 1 = Lighthill's strip theory; a rectangular plate of aspect "
        "ratio ~1 has ~0.6 of it (Brennen 1982), so 0.5 - 1 is the defensible range. Only with fluid_model 'ebt'.",
    )
    ebt_trailing_edge_coef: float = _p(
        1.0,
        "1",
        "assumption",
        "Scale of the trailing-edge momentum flux of elongated-body theory (1 = Lighthill 1971, 0 = off; "
        "the study switches it). Only with fluid_model 'ebt'.",
    )
    ebt_section_coef: float = _p(
        1.0,
        "1",
        "assumption",
        "Scale of the links' and fin's added-mass (reactive) wrench (1 = strip theory, 0 = off). Only with 'ebt'.",
    )
    head_added_mass_coef: float = _p(
        1.0,
        "1",
        "assumption",
        "Scale of the head's potential-flow added mass (Lamb's ellipsoid: surge, sway, yaw; anisotropic, "
        "applied by bcfrepl.fluid, not as body mass). 1 = potential flow; 0 = off. Only with 'ebt'.",
    )
    surface_depth_m: float = _p(
        float("inf"),
        "m",
        "paper",
        "Depth of the body's centreline below the free surface; inf = deep water (no wave-making drag). Sec. "
        "4.2 trims the robot so that 'the robot's body (tail and fin) [is] just under the surface'. Bounds: "
        "the links' top at the surface (half their height) to about twice their height.",
        bounds=(0.015, 0.06),
    )
    wave_drag_coef: float = _p(
        1.0,
        "1",
        "literature",
        "Scale of the wave-making drag of a body under a free surface (bcfrepl.fluid.ebt.wave_drag_N_per_m): "
        "1 = Lamb's (Hydrodynamics Art. 247, Havelock 1926) wave resistance of a submerged 2D section, per unit "
        "crest-parallel extent, on each head and link section. A 2D strip radiates the most; a finite body "
        "less, so 1 is the upper bound. At its peak (g h / U^2 = 1.5) the term raises a link's drag a few "
        "times over its deep-water value, the size of Hertel's (1966) up-to-5x for bodies at half a diameter "
        "under the surface. Only when surface_depth_m is finite.",
        bounds=(0.25, 1.0),
    )
    foil_lift_coef: float = _p(
        0.0,
        "1",
        "literature",
        "Scale of the caudal fin's foil lift (bcfrepl.fluid.ebt: thin-aerofoil lift at the 3/4-chord point, "
        "slope 2 pi AR / (AR + 2), perpendicular to the local flow so that it carries the leading-edge suction, "
        "with Wagner's unsteady build-up (R.T. Jones' two-exponential approximation, the time-domain form of "
        "Theodorsen's C(k)); it replaces the fin's quasi-steady Kutta lift). 0 = off; 1 = theory. Bounds: "
        "measured lift slopes of low-aspect-ratio flat plates lie at 0.6 - 1 of 2 pi AR / (AR + 2) "
        "(Torres & Mueller 2004).",
        bounds=(0.6, 1.0),
    )
    foil_stall_rad: float = _p(
        0.6,
        "rad",
        "literature",
        "Effective angle of attack beyond which the foil's lift stops growing (a clamp); low-aspect-ratio plates "
        "stall late, near 0.5 - 0.8 rad of incidence (Torres & Mueller 2004).",
        bounds=(0.5, 0.8),
    )
    ebt_coupling: str = _p(
        "implicit",
        "-",
        "assumption",
        "How the reactive forces are coupled to MuJoCo's step: 'implicit' (added mass solved with the "
        "dynamics, only the other forces lagged one step; stable at 2 ms) or 'explicit' (lagged accelerations; "
        "diverges for the fin, kept to show it).",
    )

    # --- thrust mount (Sec. 3.4, Fig. 4-left) -------------------------------------------
    mount_yaw: str = _p(
        "held",
        "-",
        "assumption",
        "'held': the mount holds yaw as well as x and y (the rig's rod turns only about "
        "horizontal axes); 'free': yaw free on the mount (Sec. 3.4 literally locks only x, y).",
    )
    mount_stiffness_N_per_m: float = _p(
        2.0e4,
        "N/m",
        "assumption",
        "Stiffness of the simulated load cell holding the head in x and y (head moves < 0.3 mm at 5 N).",
    )
    mount_damping_Ns_per_m: float = _p(100.0, "N s/m", "assumption", "Damping of the simulated load cell.")

    # --- integration -------------------------------------------------------------------
    timestep_s: float = _p(
        0.002,
        "s",
        "assumption",
        "Physics step; at 2 ms the quasi-steady results are within 1 % of a 4x smaller step (tests/test_tasks.py); "
        "with the reactive forces (ebt) F_a within 5 % and speeds within 2 % (tests/test_fluid.py).",
    )
    integrator: str = _p(
        "implicit",
        "-",
        "assumption",
        "MuJoCo integrator. 'implicit' (velocity derivatives of the fluid forces included, asymmetric) "
        "stays stable at 2 ms with the calibrated lift; 'implicitfast' (symmetric part only) failed there "
        "for turning gaits at 1.3 - 1.6 Hz and costs ~25 % less per step.",
    )

    # --- electrical power model (for CoT, eq. 11-12) ------------------------------------
    electronics_power_W: float = _p(
        4.0,
        "W",
        "assumption",
        "Raspberry Pi 4B and servo driver electronics, constant (Pi 4B: 2.7 W idle, 6.4 W loaded).",
    )
    servo_supply_V: float = _p(6.0, "V", "assumption", "Servo supply voltage.")
    servo_idle_current_A: float = _p(0.15, "A", "assumption", "Per-servo quiescent current.")
    servo_torque_constant_Nm_per_A: float = _p(
        0.6, "N m/A", "assumption", "Output-shaft torque per ampere (stall 1.5 N m at 2.5 A)."
    )
    servo_winding_resistance_ohm: float = _p(2.4, "ohm", "assumption", "Motor winding resistance (6 V / 2.5 A stall).")
    servo_gear_efficiency: float = _p(0.5, "1", "assumption", "Gearbox efficiency of a hobby servo.")

    # ---------------------------------------------------------------------------------
    name: str = field(default="custom", metadata={"unit": "-", "source": "assumption", "doc": "Set name."})

    def __post_init__(self):
        errors = []
        if self.head not in ("big", "small"):
            errors.append(f"head must be 'big' or 'small', got {self.head!r}")
        if self.mount_yaw not in ("held", "free"):
            errors.append(f"mount_yaw must be 'held' or 'free', got {self.mount_yaw!r}")
        if self.fluid_model not in FLUID_MODELS:
            errors.append(f"fluid_model must be one of {', '.join(FLUID_MODELS)}, got {self.fluid_model!r}")
        if self.ebt_coupling not in ("implicit", "explicit"):
            errors.append(f"ebt_coupling must be 'implicit' or 'explicit', got {self.ebt_coupling!r}")
        if not self.servo_no_load_speed_rad_s > 0 or not self.servo_update_rate_hz > 0:
            errors.append("servo_no_load_speed_rad_s and servo_update_rate_hz must be > 0 (inf: ideal)")
        if not self.surface_depth_m > 0:
            errors.append(f"surface_depth_m must be > 0 (inf: deep water), got {self.surface_depth_m}")
        for k in (
            "servo_deadband_rad",
            "wave_drag_coef",
            "foil_lift_coef",
            "ebt_added_mass_coef",
            "ebt_trailing_edge_coef",
            "ebt_section_coef",
            "head_added_mass_coef",
            "big_head_yaw_inertia_kg_m2",
            "small_head_yaw_inertia_kg_m2",
        ):
            if not getattr(self, k) >= 0:
                errors.append(f"{k} must be >= 0, got {getattr(self, k)}")
        if self.integrator not in ("implicitfast", "implicit", "Euler", "RK4"):
            errors.append(f"integrator unknown: {self.integrator!r}")
        if self.n_joints < 1:
            errors.append("n_joints must be >= 1")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name.endswith(("_m", "_kg_m3", "_s", "_Nm", "_V", "_ohm")) and isinstance(v, (int, float)):
                if not v > 0:
                    errors.append(f"{f.name} must be > 0, got {v}")
            if f.name.endswith("fluidcoef") and len(v) != 5:
                errors.append(f"{f.name} needs 5 coefficients, got {len(v)}")
        if errors:
            raise ValueError("invalid parameter set: " + "; ".join(errors))

    # --- derived quantities ------------------------------------------------------------
    @property
    def servo_back_emf_damping_Nms_per_rad(self) -> float:
        """tau_stall / omega_0: the slope of the torque-speed line (0 for the ideal servo)."""
        return self.servo_torque_limit_Nm / self.servo_no_load_speed_rad_s

    @property
    def surface_term(self) -> bool:
        """Whether the wave-making drag is on (a finite depth and a nonzero coefficient)."""
        return bool(np.isfinite(self.surface_depth_m) and self.wave_drag_coef > 0)

    @property
    def head_semi_axes_m(self) -> tuple:
        return self.big_head_semi_axes_m if self.head == "big" else self.small_head_semi_axes_m

    @property
    def head_mass_kg(self) -> float:
        m = self.big_head_mass_kg if self.head == "big" else self.small_head_mass_kg
        if m > 0:
            return m
        a, b, c = self.head_semi_axes_m
        return 4.0 / 3.0 * 3.141592653589793 * a * b * c * self.body_density_kg_m3

    @property
    def head_yaw_inertia_kg_m2(self) -> float:
        """Declared yaw inertia of the fitted head, or 0 (then the ellipsoid geom's own)."""
        return self.big_head_yaw_inertia_kg_m2 if self.head == "big" else self.small_head_yaw_inertia_kg_m2

    @property
    def body_length_m(self) -> float:
        """Head length + links + fin chord: the robot's length."""
        return (
            2 * self.head_semi_axes_m[0]
            + (self.n_joints - 1) * self.joint_spacing_m
            + self.last_link_length_m
            + self.fin_chord_m
        )

    def replace(self, **changes) -> RobotParams:
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise KeyError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        changes = {k: tuple(v) if isinstance(v, list) else v for k, v in changes.items()}
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {
            f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in dataclasses.fields(self)
        }

    def digest(self) -> str:
        """A short hash of every value: cache keys and provenance use it."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]

    @staticmethod
    def declared_bounds() -> dict:
        """Every parameter declared with bounds: name -> (lower, upper, source, doc)."""
        return {
            f.name: (*f.metadata["bounds"], f.metadata["source"], f.metadata["doc"])
            for f in dataclasses.fields(RobotParams)
            if "bounds" in f.metadata
        }

    @staticmethod
    def table() -> list[dict]:
        """One row per parameter: name, default, unit, source, doc (for the README and notebooks)."""
        rows = []
        for f in dataclasses.fields(RobotParams):
            rows.append({"name": f.name, "value": f.default, **f.metadata})
        return rows


UNCALIBRATED = RobotParams(name="uncalibrated")
CALIBRATED_FILE = Path(__file__).resolve().parents[1] / "data" / "params" / "calibrated.json"
PRESETS: dict[str, RobotParams] = {
    "uncalibrated": UNCALIBRATED,
    # MuJoCo's inertia-box model, nothing fitted: in water (the physical reading) and at dm_control's
    # swimmer density (the reading a dm_control-based model would start from)
    "inertia-water": UNCALIBRATED.replace(
        name="inertia-water", fluid_model="inertia", fluid_density_kg_m3=WATER_DENSITY_KG_M3
    ),
    "inertia-dmc-swimmer": UNCALIBRATED.replace(
        name="inertia-dmc-swimmer", fluid_model="inertia", fluid_density_kg_m3=DM_CONTROL_SWIMMER_DENSITY_KG_M3
    ),
}


def _load_file(path: Path, base_presets: dict) -> RobotParams:
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"parameter file {path}: not valid JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("values", {}), dict):
        raise ValueError(f"parameter file {path}: expected {{'base': NAME, 'values': {{...}}}}")
    base = doc.get("base", "uncalibrated")
    if base not in base_presets:
        raise ValueError(f"parameter file {path}: unknown base {base!r}")
    try:
        return base_presets[base].replace(name=doc.get("name", path.stem), **doc.get("values", {}))
    except (KeyError, TypeError) as e:
        raise ValueError(f"parameter file {path}: {e}") from None


SELECTED_DIR = CALIBRATED_FILE.parent / "selected"
FITTED_DIR = CALIBRATED_FILE.parent / "fitted"  #: presets written by ``bcfrepl rig fit --out NAME``
SELECTION_FILE = CALIBRATED_FILE.parent / "model_selection.json"

if CALIBRATED_FILE.exists():  # written by bcfrepl.selection.fluid_fit: the two-coefficient quasi-steady fit
    PRESETS["calibrated"] = _load_file(CALIBRATED_FILE, PRESETS).replace(name="calibrated")
for _f in sorted(SELECTED_DIR.glob("*.json")):  # written by bcfrepl.selection (make calibrate), one per family, fit set
    PRESETS[_f.stem] = _load_file(_f, PRESETS).replace(name=_f.stem)


def default_name() -> str:
    """The preset ``default`` stands for: the model chosen by bcfrepl.selection (``model_selection.json``),
    else the two-coefficient calibration, else ``uncalibrated``."""
    if SELECTION_FILE.exists():
        name = json.loads(SELECTION_FILE.read_text())["default"]["name"]
        if name in PRESETS:
            return name
    return "calibrated" if "calibrated" in PRESETS else "uncalibrated"


PRESETS["default"] = PRESETS[default_name()].replace(name="default")


def load_params(spec: str | Path | RobotParams | None = None, **overrides) -> RobotParams:
    """Resolve a parameter set: a preset name, a JSON file, or a RobotParams; then overrides.

    For the entry points (the command lines through ``bcfrepl.cli_args.resolve_params``, the
    notebooks, benchmark mains, ``tasks.load``, the fluid factor study):
    they resolve a set once and pass the RobotParams down; the library functions below them take
    ``params: RobotParams`` and use it as is. tests/test_params.py lists the modules that call
    this, each with the reason.

    Raises ``ValueError`` with a one-line message for an unknown name or a bad file.
    """
    if spec is None:
        spec = "default"
    if isinstance(spec, RobotParams):
        params = spec
    elif str(spec) in PRESETS:
        params = PRESETS[str(spec)]
    elif (FITTED_DIR / f"{spec}.json").is_file():  # a twin fitted to a lab's trial logs (bcfrepl rig fit)
        params = _load_file(FITTED_DIR / f"{spec}.json", PRESETS).replace(name=str(spec))
    else:
        path = Path(spec)
        if not path.is_file():
            raise ValueError(f"unknown parameter set {str(spec)!r}: not one of {sorted(PRESETS)} nor a file")
        params = _load_file(path, PRESETS)
    if overrides:
        params = params.replace(**overrides)
    return params


def save_params(p: RobotParams, path: str | Path, provenance: dict | None = None) -> Path:
    """Write ``p`` as a parameter file: base 'uncalibrated' plus every value that differs
    (and, when given, a ``provenance`` record: who made it, from what)."""
    ref = UNCALIBRATED.to_dict()
    values = {k: v for k, v in p.to_dict().items() if v != ref[k] and k != "name"}
    doc = {"base": "uncalibrated", "name": p.name}
    if provenance is not None:
        doc["provenance"] = provenance
    doc["values"] = values
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def params_from_dict(values: dict, digest: str | None = None, what: str = "stored parameter set") -> RobotParams:
    """A parameter set stored whole (``RobotParams.to_dict()``, as a training run's config or a trial
    log records it) back as a RobotParams; nothing is resolved by name.

    Its values go over the uncalibrated set, so a field added since the set was stored takes its
    default; a field this version does not know is an error. ``digest``: the digest stored beside the
    values; when given, the values must hash to it (a hand-edited or truncated record is refused).
    Raises ``ValueError`` with a one-line message.
    """
    if not isinstance(values, dict):
        raise ValueError(f"{what}: expected the set's values (a dict), got {type(values).__name__}")
    if digest is not None:
        got = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:16]
        if got != digest:
            raise ValueError(f"{what}: its values hash to {got}, not to the digest {digest} stored beside them")
    try:
        return UNCALIBRATED.replace(**values)
    except (KeyError, TypeError) as e:
        raise ValueError(f"{what}: {e}") from None


def same_robot(a: RobotParams, b: RobotParams) -> bool:
    """Whether two sets describe the same robot: every value equal, the set's name aside."""
    return a.replace(name="") == b.replace(name="")


def check_named_set(stored: RobotParams, named: RobotParams, what: str, stored_digest: str | None = None) -> None:
    """Refuse a set given by name for a saved result made on another: one line naming both digests.

    ``what``: the saved result ("run runs/x"); ``stored_digest``: the digest it records (default:
    the stored set's own)."""
    if not same_robot(stored, named):
        raise ValueError(
            f"{what} was made on parameter set {stored.name!r} ({stored_digest or stored.digest()}); "
            f"{named.name!r} is another set ({named.digest()}): leave out --params to use the stored set"
        )

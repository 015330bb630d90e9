"""The model-selection study's design, declared as data (its protocol): families, free parameters, fit sets, checks.

:func:`protocol` gathers every declared choice (the fit sets and the claims they use up, each
family's free parameters with bounds and reasons, the fit trials, the power model's parameter and
cell, the held-out split, the physical checks' settings, the rule) in one plain-JSON structure;
its hash (:func:`protocol_sha256`) is stored with every study, and :data:`PROTOCOL_CHANGES` lists
every change with the result it followed. The claims' names, their split and the rule itself are
:mod:`bcfrepl.claims` (the replication table reads them too); :func:`protocol` includes them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .. import claims, paper
from ..claims import FITTED_TARGETS, FORCE_TARGETS_N, SPEED_TARGET
from ..gaits import EvalConfig
from ..params import DM_CONTROL_SWIMMER_DENSITY_KG_M3, RobotParams
from ..replication import BACKWARD_TARGET_N
from .fluid_fit import FreeParameter, calibrated_base, set_value

FREQ_HZ = paper.TRAIN_FREQ_HZ
#: the posture lags of Sec. 5.1 (the reading of :data:`bcfrepl.paper.WAVE_FRACTION_READING`,
#: :data:`bcfrepl.claims.FITTED_TARGETS`)
POSTURE_LAGS_RAD = {g: psi for g, psi, _ in FITTED_TARGETS}

#: the third fit set: a feasibility study of the paper's simulation section, reported per family and never
#: chosen from (its candidates are scored on the claims the paper measured on its robot only)
PAPER_SIM = {
    "name": "paper-sim",
    "description": "F_a at the three posture lags and the three simulated fin tracks at 1 Hz read as speeds "
    "(Sec. 5.1 in full)",
    "search": {"seeds": [0, 1, 2], "pop_size": 32, "generations": 14, "polish_evals": 24},
    "verdict": "per seed: holds when some evaluated set has all six claims within 20 %, partly within 40 %, else "
    "not; over the seeds (bcfrepl.selection.search.stable_verdict): holds when any seed holds, 'not within the "
    "bounds' only when every seed says not and their best values agree within 10 %, else partly or undecided",
}

# --- free parameters ------------------------------------------------------------------
_COMMON = (
    FreeParameter(
        "fin_span_m",
        0.05,
        0.10,
        "fin height: from the body's depth (5 cm head) to twice it; BCF robots of this size carry "
        "6 - 10 cm caudal fins (Fig. 2 shows a fin about as tall as the head)",
    ),
    FreeParameter(
        "fin_chord_m",
        0.05,
        0.09,
        "fin length along the body: 12 - 20 % of a 45 cm robot (Fig. 2), as in carangiform robots",
    ),
    FreeParameter(
        "big_head_mass_kg",
        0.15,
        0.50,
        "Raspberry Pi 4B (46 g), a 2S LiPo (60 - 130 g), a 50 - 150 g shell and ballast, trimmed "
        "neutrally buoyant (Sec. 4.2, 6.3: 'a big and heavy head')",
    ),
    FreeParameter(
        "head_yaw_inertia_rel",
        0.5,
        2.0,
        "head yaw inertia over a uniform ellipsoid's: Pi and battery near the centre (less) or a "
        "battery at the nose (more)",
    ),
)
_ELLIPSOID = (
    FreeParameter(
        "fin_fluidcoef[0]",
        0.25,
        2.0,
        "fin blunt drag: MuJoCo's default 0.5; a flat plate normal to the flow has C_D ~ 1.2 - 2 "
        "(Hoerner), up to ~4x the default in MuJoCo's area convention",
    ),
    FreeParameter(
        "all_fluidcoef[3]",
        0.25,
        3.0,
        "Kutta lift on every geom: MuJoCo's default 1.0; a slender plate's lift slope allows ~3x",
    ),
    FreeParameter(
        "body_fluidcoef[0]",
        0.1,
        1.0,
        "head and link blunt drag: MuJoCo's default 0.5; streamlined bodies 0.1 - 0.3, bluff ones ~1 (Hoerner)",
    ),
)


@dataclass(frozen=True)
class Family:
    """A fluid model family: its base parameter set and its declared free parameters."""

    name: str
    label: str
    fluid_model: str
    free: tuple
    base_overrides: dict = field(default_factory=dict)

    def base(self) -> RobotParams:
        return calibrated_base().replace(fluid_model=self.fluid_model, **self.base_overrides)

    def apply(self, x, base: RobotParams | None = None) -> RobotParams:
        p = self.base() if base is None else base
        for fp, v in zip(self.free, x):  # order matters: the head's mass before its relative inertia
            p = set_value(p, fp.key, float(v))
        return p

    @property
    def lower(self) -> np.ndarray:
        return np.array([f.lower for f in self.free])

    @property
    def upper(self) -> np.ndarray:
        return np.array([f.upper for f in self.free])


FAMILIES = {
    "inertia": Family(
        "inertia",
        "inertia-box",
        "inertia",
        (
            FreeParameter(
                "fluid_density_kg_m3",
                1000.0,
                5000.0,
                "the inertia-box model has no lift; water is 1000, dm_control's swimming tasks use it at an "
                f"effective {DM_CONTROL_SWIMMER_DENSITY_KG_M3:.0f} (swimmer) and 5000 (fish)",
            ),
        )
        + _COMMON,
    ),
    "quasisteady": Family("quasisteady", "quasi-steady", "quasisteady", _COMMON + _ELLIPSOID),
    "ebt": Family(
        "ebt",
        "elongated-body",
        "ebt",
        _COMMON
        + _ELLIPSOID
        + (
            FreeParameter(
                "ebt_added_mass_coef",
                0.5,
                1.0,
                "beta: 1 = Lighthill's strip theory; a rectangular plate of aspect ratio ~1 has ~0.6 (Brennen 1982)",
            ),
        ),
    ),
}


def _robot_free() -> tuple:
    """The robot's physics beside a fluid family's own parameters: the servo's torque-speed line and
    update rate, the surface's depth and wave drag, the fin's foil lift (bounds and sources:
    :meth:`bcfrepl.params.RobotParams.declared_bounds`)."""
    b = RobotParams.declared_bounds()
    keys = (
        "servo_torque_limit_Nm",
        "servo_no_load_speed_rad_s",
        "servo_update_rate_hz",
        "surface_depth_m",
        "wave_drag_coef",
        "foil_lift_coef",
    )
    return tuple(FreeParameter(k, b[k][0], b[k][1], f"{b[k][2]}: {b[k][3]}") for k in keys)


#: the quasi-steady and elongated-body families with the robot's physics freed beside them
#: (:func:`_robot_free`); searched, assessed and chosen from like the three fluid families
FAMILIES.update(
    {
        f"{name}+robot": Family(
            f"{name}+robot",
            f"{FAMILIES[name].label} + robot",
            FAMILIES[name].fluid_model,
            FAMILIES[name].free + _robot_free(),
            dict(FAMILIES[name].base_overrides),
        )
        for name in ("quasisteady", "ebt")
    }
)


# --- the fit objectives -----------------------------------------------------------------
FIT_CONFIG = EvalConfig(mount_cycles=3, swim_cycles=12, swim_window_cycles=4, nthread=1)


PAPER_FIT_TARGETS = {"forces_N": FORCE_TARGETS_N, "speed_cm_s": SPEED_TARGET[1]}
#: the paper's simulation section in full (Sec. 5.1): the three forces and the three simulated fin tracks
#: at 1 Hz read as speeds (distance per tail beat), each at its posture lag
PAPER_SIM_TARGETS = {"forces_N": FORCE_TARGETS_N, "speeds_cm_s": {g: paper.sim_speed_1hz_cm_s(g) for g in paper.GAITS}}


OBJECTIVE = {
    "forces": "force_residual",
    "forces+speed": "all_residual",
    "paper-sim": "all_residual",
}  #: what each fit set minimises


# --- the power model ----------------------------------------------------------------------
POWER_PARAMETER = FreeParameter(
    "servo_idle_current_A",
    0.1,
    0.5,
    "each servo's current beyond its copper losses while it follows the CPG (motor no-load current, "
    "driver electronics): hobby-servo datasheets give 0.1 - 0.5 A no-load running current at 6 V",
)


# --- physical checks ------------------------------------------------------------------------
STROUHAL_RANGE = (0.2, 0.4)
CONTINUITY_LAGS_RAD = np.round(np.arange(0.0, 1.6001, 0.05), 4)  #: the gait map the continuity check reads
JUMP_CM_S = 5.0  #: a speed change larger than this between neighbouring lags (0.05 rad apart) is a jump
PUSH_M_S = 0.2  #: the pushed starts that reveal a bistable lag: +-20 cm/s along the body at t = 0


# --- the protocol as data ---------------------------------------------------------------------
def protocol() -> dict:
    """The whole protocol as one declared structure (plain JSON): the fit sets and what they use
    up, each family's free parameters with bounds and reasons, the power model's parameter and
    cell, the held-out split, the physical checks and the rule. :func:`bcfrepl.selection.study.run` stores it and its
    hash (:func:`protocol_sha256`) with every study; ``tests/test_selection.py`` fails when the code's
    protocol differs from the stored study's, and when :data:`PROTOCOL_CHANGES` does not end with it."""
    return {
        "fit_sets": {
            fs: {"description": d, "objective": OBJECTIVE[fs], "targets": list(claims.FIT_TARGETS[fs])}
            for fs, d in claims.FIT_SETS.items()
        },
        "fit_targets": {
            "forces_N": dict(FORCE_TARGETS_N),
            "posture_lags_rad": dict(POSTURE_LAGS_RAD),
            "freq_hz": FREQ_HZ,
            "speed": list(SPEED_TARGET),
        },
        "fit_trials": repr(FIT_CONFIG),
        "free_parameters": {
            f: [{"key": fp.key, "lower": fp.lower, "upper": fp.upper, "reason": fp.reason} for fp in fam.free]
            for f, fam in FAMILIES.items()
        },
        "search": "NSGA-II (pymoo) on (force residual, speed residual) per seed, then CMA-ES (cma) per fit set",
        "paper_sim": {
            **PAPER_SIM,
            "targets": PAPER_SIM_TARGETS,
            "target_claims": list(claims.FIT_TARGETS["paper-sim"]),
            "objective": OBJECTIVE["paper-sim"],
            "chosen_from": False,
        },
        "power": {
            "parameter": {
                "key": POWER_PARAMETER.key,
                "lower": POWER_PARAMETER.lower,
                "upper": POWER_PARAMETER.upper,
                "reason": POWER_PARAMETER.reason,
            },
            "fitted_cell": list(claims.POWER_FIT_CELL),
        },
        "split": {c.id: c.set for c in claims.CLAIMS},
        "registry": claims.registry_record(),
        "assessment": {
            "trials": repr(EvalConfig()),
            "backward_target_N": BACKWARD_TARGET_N,
            "turn_offsets_rad": list(paper.TURN_OFFSETS_RAD),
            "freqs_hz": list(paper.FREQS_HZ),
            "table1_scale": paper.TABLE1_SCALE,
            "wave_fraction_reading": dict(paper.WAVE_FRACTION_READING),
        },
        "checks": {
            "forward": "every trained gait swims forward at 1 Hz",
            "order": "speed anguilliform < sub-carangiform < carangiform at 1 Hz",
            "continuous": {"lags_rad": CONTINUITY_LAGS_RAD.tolist(), "jump_cm_s": JUMP_CM_S, "push_m_s": PUSH_M_S},
            "strouhal": list(STROUHAL_RANGE),
        },
        "rule": {
            "tolerance": claims.VERDICT_TOLERANCE,
            "code": {f.__name__: _source(f) for f in _RULE_CODE()},
            "order": [
                "most physical checks passed (all first)",
                "largest fraction of validation quantities reproduced",
                "largest fraction of validation claims reproduced",
                "lowest validation median relative error",
                "name",
            ],
        },
    }


def _RULE_CODE():
    """The functions whose code is the rule: the verdict, the grouping, what a fit uses up, the headline, the choice."""
    from .. import replication

    return (
        replication.verdict,
        claims.quantity_verdict,
        claims.canonical,
        claims.canonical_reads,
        claims.relations_held,
        claims.fitted_observables,
        claims.used_up,
        claims.model_set,
        claims.held_out_content,
        claims.quantities,
        claims.tally,
        claims.headline,
        claims.choose_default,
    )


def _source(f) -> str:
    """A function's code without its docstring and comments (what it does, not how it is described)."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(f)))
    fn = tree.body[0]
    if fn.body and isinstance(fn.body[0], ast.Expr) and isinstance(getattr(fn.body[0], "value", None), ast.Constant):
        fn.body = fn.body[1:]
    return ast.dump(fn, annotate_fields=False)


def protocol_sha256(p: dict | None = None) -> str:
    """The hash of :func:`protocol` (canonical JSON, sorted keys)."""
    import hashlib

    p = protocol() if p is None else p
    return hashlib.sha256(json.dumps(p, sort_keys=True, default=_json_default).encode()).hexdigest()


#: Every change of the protocol, oldest first, with the result it followed (the first declaration
#: came before the study's first run but after the replication table had shown every claim's verdict
#: for three models; every later version was made after results had been seen, and says so).
#: The last entry's ``protocol_sha256`` is :func:`protocol_sha256` (tested).
PROTOCOL_CHANGES = (
    {
        "commit": "9c4d6de",
        "date": "2026-12-15",
        "change": "first declaration: three families, two fit sets, NSGA-II + CMA-ES, validation / test split, "
        "four physical checks, the rule by validation claims reproduced; the power model fitted the electronics' "
        "constant draw to one Table 1 cell within a Raspberry Pi 4B's range",
        "followed": "results already seen: the README of c705e18 (2026-12-13) showed every later validation and "
        "test claim with its verdict for three models (uncalibrated, quasi-steady, elongated-body); the split "
        "was declared here, after them, before the study's first run",
        "protocol_sha256": None,
    },
    {
        "commit": "8b151cd",
        "date": "2026-12-15",
        "change": "the power model's free parameter became the servos' idle current (0.1 - 0.5 A, hobby-servo "
        "datasheets) in place of the electronics' draw",
        "followed": "the study's first run: made in the commit that stored the first results, so after they were seen",
        "protocol_sha256": None,
    },
    {
        "commit": "c023960",
        "date": "2026-12-15",
        "change": "a fit set that uses a held-out claim's paper number counts that claim as fitted for its models "
        "(the forces+speed fit set uses up the sub-carangiform's simulated fin track)",
        "followed": "the stored study of 8b151cd (default calibrated-ebt-speed)",
        "protocol_sha256": None,
    },
    {
        "commit": "8705494",
        "date": "2026-12-17",
        "change": "one measurement counts once: the rig's two fin-track ratios (Sec. 5.2), which we can only "
        "simulate with the same fin tracks as the validation ratios, leave the test set and are shown beside the "
        "validation ratios; scores per quantity (claims sharing a measurement or a mechanism); the rule compares "
        "fractions of validation quantities, then of claims, not raw counts; the protocol stored with its hash",
        "followed": "the stored study of 8b151cd (default calibrated-ebt-speed; its counts are in that commit's "
        "data/params/model_selection.json), whose test set held the rig ratios with the validation ratios' numbers",
        "protocol_sha256": "80bbbad52a6bf743f91f5c0edee3b56b0c0e23771881b06e3ea086665d58e3c4",
    },
    {
        "commit": "81455f2",
        "date": "2026-12-17",
        "change": "a third fit set, the paper's simulation (Sec. 5.1 in full: the three forces and the three "
        "simulated fin tracks at 1 Hz as speeds), searched per family with a smaller search than the two fit sets "
        "(PAPER_SIM['search']), a verdict per family from its archive, its optimum scored on the claims the paper "
        "measured on its robot only; reported beside the study, never a candidate for the default",
        "followed": "the re-assessed study of 8705494 (default calibrated-ebt-speed), whose fronts test the forces "
        "against one speed only",
        "protocol_sha256": "912508609253ad4be7c31c9092b5c7c586d8581278f130050c4e281ed800364f",
    },
    {
        "commit": "5499d2e",
        "date": "2026-12-24",
        "change": "one claim registry (bcfrepl.claims.CLAIMS): each claim by id with its observables; quantities "
        "from declared relations (fin track = speed / f, CoT = power / speed, CoTu = power / yaw rate, one power "
        "model, speed proportional to f measured per model); one rule for what a fit uses up (its targets and "
        "every claim whose observables it determines); the CoT cells join the validation set with the speeds "
        "they divide by; new claims: the sub-carangiform's speed growth 0.7 -> 1.6 Hz, its turning peak "
        "frequency, the carangiform's least turning rate; the hash covers the registry, the grouping, the "
        "verdict rule's code, the assessment's trials, targets and scales",
        "followed": "the stored study of 912508609253 (default calibrated-ebt-speed) and a reading of it that "
        "found the validation quantities resting on three swims and the test set re-testing the validation "
        "speeds through every CoT cell",
        "protocol_sha256": "1ce60cf6bdc107d0bf714125261949106c925b4fe3db5c912d75caceefe10927",
    },
    {
        "commit": "(this version)",
        "date": "2026-12-24",
        "change": "two families more, quasisteady+robot and ebt+robot (the fluid family's parameters and the robot's "
        "physics: the servo's torque-speed line and update rate, the surface's depth and wave drag, the fin's foil "
        "lift, with declared bounds and sources); the main study searches three seeds per family (was two); the "
        "paper-simulation fit set searches at the main study's size per seed with three seeds (was one seed of "
        "160) and states its verdict over the seeds (stable_verdict)",
        "followed": "the stored study of 1ce60cf6bdc1 (default calibrated-ebt-speed) and a multi-seed "
        "paper-simulation search of the five families (data/physics/multi_seed_paper_sim.json) whose result was "
        "seen before this change",
        "protocol_sha256": "576aef57234da2ed21fed31dd574d1f5e78f8893510f6fb87c12ed1d4155a4e0",
    },
)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))

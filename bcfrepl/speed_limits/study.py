"""What limits the BCFbot's speed: each factor alone and combined (paper Sec. 4.1, 5.1, 6.1, 6.3).

The three gaits are held at the base set's trained lags (:func:`trained_lags_rad`: the shared
lags where the base set's F_a equals the paper's training targets, computed from the set, by
default the two-coefficient quasi-steady calibration ``calibrated``), so a factor changes the
robot and the fluid, not the command. Each variant of :data:`VARIANTS` is evaluated on the mount
and swimming freely (:func:`bcfrepl.gaits.evaluate`), and the free-swimming midline is read by
:mod:`bcfrepl.speed_limits.diagnostics` (recoil, fin-edge velocity, slip, Lighthill thrust, U0,
balance speed). :func:`factor_table` returns one row per (variant, gait); :func:`speed_sweep`
the speeds over 0.7 - 1.6 Hz; :func:`mechanism_sweep` and :func:`mechanism_summary` what the
robot's physics beside the fluid family (:data:`SPEED_FREQUENCY_MECHANISMS`: the servo's torque-speed
line, update rate and dead band, the wave-making drag under the surface, the fin's foil lift; each
declared in the parameter set with bounds and sources) does to the growth of speed with frequency, the
gaits' speed ratio, F_a and the joint amplitudes reached; :func:`fin_stiffness_check` whether the
0.7 mm fin may be taken rigid under the model's own fin loads; :func:`calibrate_ebt` refits the calibration under the
physically defensible EBT combination (:data:`DEFENSIBLE`) into ``data/params/calibrated_ebt.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .. import paper, paths
from ..gaits import EvalConfig, Gait, evaluate
from ..params import RobotParams, load_params

BASE = "calibrated"  #: the parameter set every variant starts from
#: the paper's simulated fin tracks at 1 Hz read as speeds (Sec. 5.1; bcfrepl.paper)
PAPER_SPEED_1HZ_CM_S = {g: paper.sim_speed_1hz_cm_s(g) for g in paper.GAITS}
_LAGS: dict = {}


def trained_lags_rad(base=BASE, config: EvalConfig = EvalConfig()) -> dict:
    """The base set's trained lags: per gait, the shared lag where F_a meets the paper's training
    target on the mount (or the closest lag when out of reach; ``bcfrepl.replication.gait_lags``),
    computed once per set and trial config."""
    from ..replication import gait_lags

    p = load_params(base)
    key = (p.digest(), repr(config))
    if key not in _LAGS:
        lags = gait_lags(p, config)
        _LAGS[key] = {g: float(r["psi_rad"] if r["reached"] else r["closest_psi_rad"]) for g, r in lags.items()}
    return dict(_LAGS[key])


CALIBRATED_EBT_PATH = paths.DATA / "params" / "calibrated_ebt.json"

#: The physically defensible combination: the reactive forces on, the fin's added mass at a
#: 3D plate's ~0.6 of strip theory (Brennen 1982, aspect ratio ~1), the head at the heavy end
#: of its hardware bound (Pi 4B, LiPo, shell: 0.35 kg, neutrally buoyant).
DEFENSIBLE = {"fluid_model": "ebt", "ebt_added_mass_coef": 0.6, "big_head_mass_kg": 0.35}

VARIANTS = {
    "quasi-steady (calibrated)": {},
    "EBT: trailing edge only": {"fluid_model": "ebt", "ebt_section_coef": 0.0, "head_added_mass_coef": 0.0},
    "EBT: head added mass only": {"fluid_model": "ebt", "ebt_section_coef": 0.0, "ebt_trailing_edge_coef": 0.0},
    "EBT: added mass only (links, fin, head)": {"fluid_model": "ebt", "ebt_trailing_edge_coef": 0.0},
    "EBT: full (beta 1)": {"fluid_model": "ebt"},
    "EBT: full, beta 0.6": {"fluid_model": "ebt", "ebt_added_mass_coef": 0.6},
    "head 0.15 kg": {"big_head_mass_kg": 0.15},
    "head 0.45 kg": {"big_head_mass_kg": 0.45},
    "head 0.45 kg, 2x yaw inertia": {"big_head_mass_kg": 0.45, "big_head_yaw_inertia_kg_m2": 8.1e-4},
    "servo kp 30 N m/rad": {"servo_kp_Nm_per_rad": 30.0},
    "servo torque limit 0.5 N m": {"servo_torque_limit_Nm": 0.5},
    "servo torque limit 3 N m": {"servo_torque_limit_Nm": 3.0},
    "defensible: EBT beta 0.6 + head 0.35 kg": DEFENSIBLE,
    "defensible + kp 30, 3 N m": {**DEFENSIBLE, "servo_kp_Nm_per_rad": 30.0, "servo_torque_limit_Nm": 3.0},
    "bound: very heavy head (5 kg, 0.05 kg m^2; not physical)": {
        "big_head_mass_kg": 5.0,
        "big_head_yaw_inertia_kg_m2": 0.05,
    },
}


def _swim_midlines(p, psis, freq_hz, config: EvalConfig):
    """Free-swimming midlines (analysis window) of shared-lag gaits, as the evaluator runs them."""
    from ..analysis import kinematics as kin
    from ..model import midline_arclength_m
    from ..sim import BatchSim

    sim = BatchSim(p, "swim", nsim=len(psis), nthread=config.nthread, cpg_config=config.cpg)
    sim.cpg.set(freq_hz=freq_hz, psi_rad=np.array([[x] * (p.n_joints - 1) for x in psis]))
    sim.reset()
    tr = sim.run(int(round(config.swim_cycles / freq_hz / sim.dt_s)))
    w = tr.select(tr.time_s[-1] - config.swim_window_cycles / freq_hz)
    s = np.array(midline_arclength_m(p))
    return [
        kin.Midline(tr.time_s[w], tr.midline_xyz_m[j, w, :, :2], s, tr.head_xy_m[j, w]) for j in range(len(psis))
    ], tr


def variant_rows(
    name: str,
    overrides: dict,
    base=BASE,
    freq_hz: float = 1.0,
    lags: dict | None = None,
    config: EvalConfig = EvalConfig(),
) -> list[dict]:
    """Metrics and speed diagnostics of the gaits ``lags`` (default: the base set's
    :func:`trained_lags_rad`) under one variant."""
    import warnings

    from .diagnostics import diagnose, towed_drag

    lags = trained_lags_rad(base, config) if lags is None else lags
    p = load_params(base, **overrides).replace(name=name[:40])
    gaits = list(lags)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = evaluate([Gait.make(lags[g], freq_hz) for g in gaits], p, config)
    mids, tr = _swim_midlines(p, [lags[g] for g in gaits], freq_hz, config)
    drag = towed_drag(p)
    rows = []
    for g, r, m, bad in zip(gaits, res, mids, tr.unstable):
        row = {
            "variant": name,
            "gait": g,
            "psi_rad": lags[g],
            "freq_hz": freq_hz,
            "speed_cm_s": r["speed_cm_s"],
            "mean_force_N": r["mean_force_N"],
            "mean_thrust_N": r["mean_thrust_N"],
            "amplitude_cm": r["amplitude_cm"],
            "track_wavelength_cm": r["track_wavelength_cm"],
            "power_W": r["power_W"],
            "unstable": bool(r["unstable"] or bad),
            "paper_speed_1hz_cm_s": PAPER_SPEED_1HZ_CM_S[g],
        }
        if not row["unstable"]:
            row.update(diagnose(m, freq_hz, r["speed_cm_s"], p, drag))
        rows.append(row)
    return rows


def factor_table(
    variants: dict = VARIANTS,
    base=BASE,
    freq_hz: float = 1.0,
    config: EvalConfig = EvalConfig(),
    progress: bool = True,
) -> pd.DataFrame:
    """One row per (variant, gait): speed, mount forces, diagnostics; plus the speed's change
    against the first variant (the reference)."""
    items = list(variants.items())
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(items, desc="variants")
    rows = [r for name, ov in items for r in variant_rows(name, ov, base, freq_hz, config=config)]
    df = pd.DataFrame(rows)
    ref = df[df["variant"] == next(iter(variants))].set_index("gait")["speed_cm_s"]
    df["speed_vs_ref"] = df["speed_cm_s"] / df["gait"].map(ref)
    return df


def speed_sweep(
    variants: dict,
    base=BASE,
    freqs_hz=paper.FREQS_HZ,
    lags: dict | None = None,
    config: EvalConfig = EvalConfig(),
) -> pd.DataFrame:
    """Free-swimming speed over frequency for each variant at the fixed gait lags (default: the
    base set's :func:`trained_lags_rad`)."""
    import warnings

    lags = trained_lags_rad(base, config) if lags is None else lags
    rows = []
    for name, ov in variants.items():
        p = load_params(base, **ov)
        gaits = [Gait.make(lags[g], f) for g in lags for f in freqs_hz]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = evaluate(gaits, p, config)
        for gt, r in zip(gaits, res):
            g = next(k for k in lags if abs(lags[k] - gt.psi_rad[0]) < 1e-12)
            rows.append(
                {
                    "variant": name,
                    "gait": g,
                    "freq_hz": gt.freq_hz,
                    "speed_cm_s": r["speed_cm_s"],
                    "mean_force_N": r["mean_force_N"],
                }
            )
    return pd.DataFrame(rows)


def calibrate_ebt(restarts: int = 4, seed: int = 0, write: bool = True, progress: bool = True) -> dict:
    """Refit the calibration's free parameters (fin blunt drag, Kutta lift) to the three force
    targets under :data:`DEFENSIBLE`; write ``data/params/calibrated_ebt.json`` (the default
    calibration file is left alone)."""
    from bcfrepl.selection.fluid_fit import CALIBRATED_BASE_OVERRIDES, Calibration, calibrated_base, fit

    cal = Calibration(restarts=restarts, seed=seed)
    base = calibrated_base().replace(**DEFENSIBLE)
    result = fit(cal, base=base, progress=progress)
    p = cal.apply(result["best_x"], base, name="calibrated_ebt")
    if write:
        ref = load_params("uncalibrated").to_dict()
        values = {k: v for k, v in p.to_dict().items() if v != ref[k] and k != "name"}
        doc = {
            "base": "uncalibrated",
            "name": "calibrated_ebt",
            "provenance": {
                "fitted": result["free"],
                "targets": result["targets"],
                "declared": {**CALIBRATED_BASE_OVERRIDES, **DEFENSIBLE},
                "best_rel_residuals": result["best_rel_residuals"],
                "best_at_bound": result["best_at_bound"],
                "by": "bcfrepl.speed_limits.study.calibrate_ebt",
                "date": time.strftime("%Y-%m-%d"),
            },
            "values": values,
        }
        CALIBRATED_EBT_PATH.parent.mkdir(parents=True, exist_ok=True)
        CALIBRATED_EBT_PATH.write_text(json.dumps(doc, indent=2) + "\n")
    return {"params": p, "fit": result}


# --- what bends the speed-frequency curve: the robot's physics, one term at a time and combined --------
@dataclass(frozen=True)
class Mechanism:
    """A physical term of the robot, declared in :class:`bcfrepl.params.RobotParams` with bounds and a
    source (:meth:`RobotParams.declared_bounds`), swept at ``settings`` (label, parameter overrides)
    across those bounds. ``params`` are the parameters it sets."""

    name: str
    params: tuple
    settings: tuple

    def bounds(self) -> dict:
        """parameter -> (lower, upper) as declared."""
        b = RobotParams.declared_bounds()
        return {k: b[k][:2] for k in self.params}

    def source(self) -> str:
        b = RobotParams.declared_bounds()
        return " | ".join(f"{k}: {b[k][3]}" for k in self.params)


def _bound(name: str, end: int) -> float:
    return RobotParams.declared_bounds()[name][end]


def _mechanisms() -> tuple:
    lo, hi = 0, 1
    weak = {  # the declared servo class's weakest and slowest member, and its strongest and fastest
        "servo_torque_limit_Nm": _bound("servo_torque_limit_Nm", lo),
        "servo_no_load_speed_rad_s": _bound("servo_no_load_speed_rad_s", lo),
        "servo_update_rate_hz": _bound("servo_update_rate_hz", lo),
        "servo_deadband_rad": _bound("servo_deadband_rad", hi),
    }
    strong = {
        "servo_torque_limit_Nm": _bound("servo_torque_limit_Nm", hi),
        "servo_no_load_speed_rad_s": _bound("servo_no_load_speed_rad_s", hi),
        "servo_update_rate_hz": _bound("servo_update_rate_hz", hi),
        "servo_deadband_rad": _bound("servo_deadband_rad", lo),
    }
    ts = ("servo_torque_limit_Nm", "servo_no_load_speed_rad_s")
    d_lo, d_hi = _bound("surface_depth_m", lo), _bound("surface_depth_m", hi)
    surface = lambda d, c=1.0: {"surface_depth_m": d, "wave_drag_coef": c}  # noqa: E731
    foil = lambda c: {"foil_lift_coef": c}  # noqa: E731
    return (
        Mechanism(
            "servo torque-speed line",
            ts,
            (("weakest", {k: weak[k] for k in ts}), ("strongest", {k: strong[k] for k in ts})),
        ),
        Mechanism(
            "servo update rate",
            ("servo_update_rate_hz",),
            ((f"{weak['servo_update_rate_hz']:g} Hz", {"servo_update_rate_hz": weak["servo_update_rate_hz"]}),),
        ),
        Mechanism(
            "servo dead band",
            ("servo_deadband_rad",),
            ((f"{weak['servo_deadband_rad']:g} rad", {"servo_deadband_rad": weak["servo_deadband_rad"]}),),
        ),
        Mechanism(
            "servo (all four)", tuple(weak), (("weakest class member", weak), ("strongest class member", strong))
        ),
        Mechanism(
            "surface (wave drag)",
            ("surface_depth_m", "wave_drag_coef"),
            (
                (f"depth {d_lo:g} m", surface(d_lo)),
                (f"depth {2 * d_lo:g} m", surface(2 * d_lo)),
                (f"depth {d_hi:g} m", surface(d_hi)),
                (
                    f"depth {2 * d_lo:g} m, coef {_bound('wave_drag_coef', lo):g}",
                    surface(2 * d_lo, _bound("wave_drag_coef", lo)),
                ),
            ),
        ),
        Mechanism(
            "fin foil lift",
            ("foil_lift_coef",),
            tuple((f"coef {c:g}", foil(c)) for c in (_bound("foil_lift_coef", lo), _bound("foil_lift_coef", hi))),
        ),
        Mechanism(
            "combined",
            tuple(weak) + ("surface_depth_m", "wave_drag_coef", "foil_lift_coef"),
            (
                (f"weakest servo, depth {d_lo:g} m, foil 1", {**weak, **surface(d_lo), **foil(1.0)}),
                (f"strongest servo, depth {2 * d_lo:g} m, foil 1", {**strong, **surface(2 * d_lo), **foil(1.0)}),
            ),
        ),
    )


SPEED_FREQUENCY_MECHANISMS = _mechanisms()


def mechanism_sweep(
    base: str | None = None,
    mechanisms=SPEED_FREQUENCY_MECHANISMS,
    freqs_hz=paper.FREQS_HZ,
    config: EvalConfig = EvalConfig(),
    progress: bool = False,
) -> pd.DataFrame:
    """Speeds, turning rates and joint amplitudes reached over ``freqs_hz`` of the base set's trained gaits
    (default: the chosen default set) with each mechanism's settings, and without any (``none``): one row
    per (mechanism, setting, gait, frequency); and, at the paper's training frequency, F_a at the posture
    lags of Sec. 5.1 (``posture_force_N``, the same for every frequency of a setting). The lags stay those
    trained without the terms (a policy retrained with them would find others; the slope over
    frequency is what this reads)."""
    import warnings

    from ..claims import FITTED_TARGETS
    from ..params import default_name

    base = default_name() if base is None else base
    lags = trained_lags_rad(base, config)
    p0 = load_params(base)
    settings = [("none", "-", {})] + [(m.name, lab, ov) for m in mechanisms for lab, ov in m.settings]
    if progress:
        from tqdm.auto import tqdm

        settings = tqdm(settings, desc="mechanisms", unit="setting")
    rows = []
    for name, label, ov in settings:
        p = p0.replace(**ov)
        straight = [Gait.make(lags[g], f) for g in lags for f in freqs_hz]
        turning = [Gait.make(lags[g], f, offsets=paper.TURN_OFFSETS_RAD) for g in lags for f in freqs_hz]
        posture = [Gait.make(psi, paper.TRAIN_FREQ_HZ) for _, psi, _ in FITTED_TARGETS]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = evaluate(straight + turning, p, config)
            fa = {
                g: r["mean_force_N"] for (g, _, _), r in zip(FITTED_TARGETS, evaluate(posture, p, config, swim=False))
            }
        n = len(straight)
        for k, (gt, r) in enumerate(zip(straight, res[:n])):
            g = list(lags)[k // len(freqs_hz)]
            rows.append(
                {
                    "base": base,
                    "mechanism": name,
                    "setting": label,
                    "overrides": json.dumps(ov, sort_keys=True),
                    "gait": g,
                    "freq_hz": gt.freq_hz,
                    "joint_amplitude_rad": r["joint_amplitude_rad"],
                    "joint_amplitude_mount_rad": r["joint_amplitude_mount_rad"],
                    "tail_amplitude_cm": r["amplitude_cm"],
                    "speed_cm_s": r["speed_cm_s"],
                    "yaw_rate_deg_s": abs(res[n + k]["yaw_rate_deg_s"]),
                    "posture_force_N": fa[g],
                    "unstable": bool(r["unstable"] or res[n + k]["unstable"]),
                }
            )
    return pd.DataFrame(rows)


def _on_bound(overrides: dict) -> bool:
    b = RobotParams.declared_bounds()
    return any(k in b and (np.isclose(v, b[k][0]) or np.isclose(v, b[k][1])) for k, v in overrides.items())


def mechanism_summary(df: pd.DataFrame, tol: float = 0.2) -> pd.DataFrame:
    """Per (mechanism, setting): the speed's growth from the lowest to the highest frequency per gait
    (ours, the paper's beside), the carangiform / anguilliform speed ratio at 1 Hz (the paper's simulated
    fin tracks' and its robot's mid-range ratio beside), the joint amplitude reached at the highest
    frequency, F_a at the posture lags, the speed claims of Sec. 6.1 (min and max per gait) within
    ``tol``, the turning maxima of Sec. 6.2 within ``tol``, and whether a value sits on a bound."""
    from ..claims import FORCE_TARGETS_N
    from ..replication import verdict

    sim = {g: paper.sim_speed_1hz_cm_s(g) for g in paper.GAITS}
    mid = {g: sum(paper.SPEED_RANGE_CM_S[g]) / 2 for g in paper.GAITS}
    out = []
    for (name, label), d in df.groupby(["mechanism", "setting"], sort=False):
        row = {"mechanism": name, "setting": label}
        speed_ok = turn_ok = 0
        v1 = {}
        for g, dg in d.groupby("gait", sort=False):
            dg = dg.sort_values("freq_hz")
            v = dg["speed_cm_s"].to_numpy()
            lo, hi = paper.SPEED_RANGE_CM_S[g]
            row[f"growth {g}"] = v[-1] / v[0] if v[0] > 0 else float("nan")
            row[f"paper growth {g}"] = hi / lo
            row[f"joint amplitude {g} at {dg['freq_hz'].iloc[-1]:g} Hz (rad)"] = dg["joint_amplitude_rad"].iloc[-1]
            row[f"F_a {g} (N)"] = dg["posture_force_N"].iloc[0]
            near1 = dg.iloc[int(np.argmin(np.abs(dg["freq_hz"].to_numpy() - 1.0)))]
            v1[g] = near1["speed_cm_s"]
            speed_ok += (verdict(lo, v.min(), tol) == "reproduced") + (verdict(hi, v.max(), tol) == "reproduced")
            turn_ok += verdict(paper.TURN_MAX_DEG_S[g], dg["yaw_rate_deg_s"].max(), tol) == "reproduced"
        row["carangiform / anguilliform at 1 Hz"] = v1["carangiform"] / v1["anguilliform"]
        row["paper sim ratio"] = sim["carangiform"] / sim["anguilliform"]
        row["paper robot mid-range ratio"] = mid["carangiform"] / mid["anguilliform"]
        row["F_a rms rel. error"] = float(
            np.sqrt(np.mean([(row[f"F_a {g} (N)"] / t - 1) ** 2 for g, t in FORCE_TARGETS_N.items()]))
        )
        row["speed claims reproduced (of 6)"] = int(speed_ok)
        row["turning maxima reproduced (of 3)"] = int(turn_ok)
        row["on a bound"] = _on_bound(json.loads(d["overrides"].iloc[0]))
        row["unstable"] = bool(d["unstable"].any())
        out.append(row)
    return pd.DataFrame(out)


# --- is the 0.7 mm fin rigid under the model's own loads? -------------------------------------------
#: woven carbon-fibre / epoxy laminate, in-plane modulus (quasi-isotropic to 0/90 woven): 40 - 70 GPa
FIN_MODULUS_PA = (40e9, 70e9)


def fin_loads(params: RobotParams, psi_rad: float, freq_hz: float, cycles: int = 8, stride: int = 5) -> dict:
    """The fin's lateral load over the last cycle of free swimming from rest: the fluid force on the fin
    normal to it (MuJoCo's fluid model on the fin geom, read as the change of the generalized fluid
    force with the fin's coefficients zeroed; the slide joints' rows are the world force) plus its
    reactive part (the fin's strip-theory added mass times its centre's lateral acceleration, with
    fluid_model 'ebt'), and the fin centre's speed. Peak and rms over the cycle, every ``stride`` steps."""
    import mujoco
    import mujoco.rollout

    from ..fluid.ebt import added_mass_per_length_kg_m
    from ..model import make_model
    from ..sim import BatchSim

    p = params
    sim = BatchSim(p, "swim", nsim=1, nthread=1)
    sim.cpg.set(freq_hz=freq_hz, psi_rad=np.full((1, p.n_joints - 1), psi_rad))
    sim.reset()
    nsteps = int(round(cycles / freq_hz / sim.dt_s))
    cmds = sim.cpg.rollout(nsteps, sim.dt_s)
    if sim.servo_period_s > 0:
        cmds = sim.hold(cmds)
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    ctrl = np.zeros((1, nsteps, m.nu))
    ctrl[..., : p.n_joints] = cmds
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s0, spec)
    states, _ = mujoco.rollout.rollout(m, d, s0[None], ctrl)
    fin_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "fin")
    fin_body = int(m.geom_bodyid[fin_geom])
    m_off = make_model(p, "swim")
    m_off.geom_fluid[fin_geom, 1:6] = 0.0  # the fin's five coefficients: no fluid force on it
    d_off = mujoco.MjData(m_off)
    m_add = added_mass_per_length_kg_m(p.fin_span_m, p) * p.fin_chord_m * p.ebt_section_coef
    reactive = p.fluid_model == "ebt"
    per_cycle = int(round(1 / freq_hz / sim.dt_s))
    loads, speeds = [], []
    acc = np.zeros(6)
    for k in range(nsteps - per_cycle, nsteps, stride):
        for mm, dd in ((m, d), (m_off, d_off)):
            mujoco.mj_setState(mm, dd, states[0, k], spec)
            dd.ctrl[:] = ctrl[0, k]
            mujoco.mj_forward(mm, dd)
        F = d.qfrc_fluid[:2] - d_off.qfrc_fluid[:2]
        R = d.xmat[fin_body].reshape(3, 3)
        n = R[:2, 1]  # the fin's normal in the plane (its body y axis)
        f_n = float(F @ n)
        if reactive:
            mujoco.mj_rnePostConstraint(m, d)
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_GEOM, fin_geom, acc, 0)
            f_n -= m_add * float(acc[3:5] @ n)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, fin_geom, vel, 0)
        loads.append(f_n)
        speeds.append(float(np.hypot(vel[3], vel[4])))
    loads, speeds = np.abs(np.array(loads)), np.array(speeds)
    return {
        "fin_load_peak_N": float(loads.max()),
        "fin_load_rms_N": float(np.sqrt(np.mean(loads**2))),
        "fin_speed_peak_m_s": float(speeds.max()),
        "fin_speed_rms_m_s": float(np.sqrt(np.mean(speeds**2))),
    }


def fin_stiffness_check(
    base: str | RobotParams | None = None,
    freqs_hz=paper.FREQS_HZ,
    modulus_pa=FIN_MODULUS_PA,
    lags: dict | None = None,
) -> pd.DataFrame:
    """Per gait (the base set's trained lags) and frequency: the model's own peak lateral fin load as a
    uniform load q per metre of chord, the tip deflection of the fin as a cantilever clamped at the
    fin's root (q L^4 / 8 EI, L the chord, EI = E s t^3 / 12 over the span s), and the stiffness ratio
    EI / (rho U^2 L^3 s) at the fin's peak speed U, for the laminate's modulus range. A fin is
    hydrodynamically flexible where that ratio is near or below 1. ``lags``: gait -> shared lag (rad)
    instead of the trained ones."""
    from ..params import default_name

    base = default_name() if base is None else base
    p = base if isinstance(base, RobotParams) else load_params(base)
    if lags is None and isinstance(base, str):
        lags = trained_lags_rad(base)
    elif lags is None:
        from ..replication import gait_lags

        lags = {g: float(r["psi_rad"] if r["reached"] else r["closest_psi_rad"]) for g, r in gait_lags(p).items()}
    L, s, t = p.fin_chord_m, p.fin_span_m, p.fin_thickness_m
    ei = [E * s * t**3 / 12 for E in modulus_pa]
    rows = []
    for g, psi in lags.items():
        for f in freqs_hz:
            ld = fin_loads(p, psi, f)
            q = ld["fin_load_peak_N"] / L
            U = ld["fin_speed_peak_m_s"]
            ratio = [e / (p.fluid_density_kg_m3 * U**2 * L**3 * s) for e in ei]
            rows.append(
                {
                    "params": p.name,
                    "gait": g,
                    "freq_hz": f,
                    **ld,
                    "load_per_chord_N_m": q,
                    "EI_N_m2 (E low - high)": f"{ei[0]:.3g} - {ei[1]:.3g}",
                    "tip_deflection_mm_max": q * L**4 / (8 * ei[0]) * 1e3,
                    "tip_deflection_mm_min": q * L**4 / (8 * ei[1]) * 1e3,
                    "deflection_over_chord_max": q * L**3 / (8 * ei[0]),
                    "stiffness_ratio_min": min(ratio),
                    "stiffness_ratio_max": max(ratio),
                }
            )
    return pd.DataFrame(rows)


def mechanism_docs_table(summary: pd.DataFrame) -> pd.DataFrame:
    """The summary's columns the docs show, and a first row with the paper's values (growths from the
    robot's speed ranges of Sec. 6.1, the ratio from its simulated fin tracks at 1 Hz, Sec. 5.1; the
    force targets of Sec. 5.1), all from :mod:`bcfrepl.paper`."""
    from ..claims import FORCE_TARGETS_N

    g3 = paper.GAITS
    cols = (
        ["mechanism", "setting"]
        + [f"growth {g}" for g in g3]
        + ["carangiform / anguilliform at 1 Hz"]
        + [f"F_a {g} (N)" for g in g3]
        + [c for c in summary.columns if c.startswith("joint amplitude")]
        + ["speed claims reproduced (of 6)", "turning maxima reproduced (of 3)", "on a bound"]
    )
    ref = {"mechanism": "paper", "setting": "Sec. 5.1, 6.1"}
    ref.update({f"growth {g}": summary[f"paper growth {g}"].iloc[0] for g in g3})
    ref["carangiform / anguilliform at 1 Hz"] = summary["paper sim ratio"].iloc[0]
    ref.update({f"F_a {g} (N)": FORCE_TARGETS_N[g] for g in g3})
    out = pd.concat([pd.DataFrame([ref]), summary[cols]], ignore_index=True)[cols]
    return out.rename(columns=lambda c: c.replace("joint amplitude ", "amplitude ").replace(" (rad)", " rad"))


def mechanism_held_out(
    base: str | None = None,
    mechanisms=SPEED_FREQUENCY_MECHANISMS,
    fit_set: str = "forces+speed",
    profile: str = "quick",
    progress: bool = False,
) -> pd.DataFrame:
    """The held-out scores of the default set (or ``base``) with each mechanism's settings: the whole
    replication study per setting (:func:`bcfrepl.replication.cached_study`; its gait lags trained again
    with the term, unlike :func:`mechanism_sweep`), scored as the model-selection study scores a
    candidate (:func:`bcfrepl.selection.study.score`, the claims ``fit_set`` used up left out): per
    held-out set, quantities and claims reproduced of all, and the median relative error."""
    from ..params import default_name
    from ..replication import cached_study, rows_for
    from ..selection.study import score

    base = default_name() if base is None else base
    settings = [("none", "-", {})] + [(m.name, lab, ov) for m in mechanisms for lab, ov in m.settings]
    if progress:
        from tqdm.auto import tqdm

        settings = tqdm(settings, desc="held-out per setting", unit="setting")
    rows = []
    for name, label, ov in settings:
        p = load_params(base, **ov)
        sc = score(pd.DataFrame(rows_for(cached_study(p, profile))), "value", fit_set)
        row = {"mechanism": name, "setting": label}
        for k in ("validation", "test"):
            q = sc[k]["quantities"]
            row[f"{k}: quantities reproduced"] = f"{q['reproduced']} of {q['n']}"
            row[f"{k}: claims reproduced"] = f"{sc[k]['reproduced']} of {sc[k]['n']}"
            row[f"{k}: median rel. error"] = sc[k]["median_rel_error"]
        row["on a bound"] = _on_bound(ov)
        rows.append(row)
    return pd.DataFrame(rows)

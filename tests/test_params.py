"""Every parameter of the set reaches the model (or the power model); files are checked."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from bcfrepl.analysis import energetics
from bcfrepl.model import make_model
from bcfrepl.params import SOURCES, UNCALIBRATED, RobotParams, load_params

_MODEL_ARRAYS = [
    "geom_size",
    "geom_pos",
    "body_mass",
    "body_inertia",
    "body_pos",
    "geom_fluid",
    "actuator_gainprm",
    "actuator_biasprm",
    "actuator_forcerange",
    "actuator_ctrlrange",
    "jnt_range",
    "dof_armature",
    "dof_damping",
    "body_ipos",
    "plugin_attr",
]
_POWER_FIELDS = {
    "electronics_power_W",
    "servo_supply_V",
    "servo_idle_current_A",
    "servo_torque_constant_Nm_per_A",
    "servo_winding_resistance_ohm",
    "servo_gear_efficiency",
}


def _snapshot(p, mount):
    m = make_model(p, mount)
    snap = {k: np.array(getattr(m, k)).copy() for k in _MODEL_ARRAYS}
    snap["opt"] = np.array([m.opt.timestep, m.opt.density, m.opt.viscosity, m.opt.integrator])
    snap["nq"] = np.array([m.nq])
    return snap


def _differs(a, b):
    return any(a[k].shape != b[k].shape or not np.allclose(a[k], b[k], rtol=0, atol=0) for k in a)


def _perturbed(p, f):
    v = getattr(p, f.name)
    if isinstance(v, bool):
        return None
    if isinstance(v, int):
        return v + 1
    if isinstance(v, float):
        return v * 1.1 if v != 0 else 0.5
    if isinstance(v, tuple):
        return tuple(x * 1.1 + 0.01 for x in v)
    return {
        "head": "small",
        "mount_yaw": "free",
        "integrator": "RK4",
        "fluid_model": "ebt",
        "ebt_coupling": "explicit",
    }.get(f.name)


#: the new terms' parameters default to their ideal / deep-water limit (inf, 0): perturb to a value inside
#: their bounds, and switch on what a coefficient scales (a finite depth, the foil)
_FROM_LIMIT = {
    "servo_no_load_speed_rad_s": 6.0,
    "servo_update_rate_hz": 50.0,
    "servo_deadband_rad": 0.005,
    "surface_depth_m": 0.03,
    "foil_lift_coef": 0.8,
}
_NEEDS = {"wave_drag_coef": {"surface_depth_m": 0.03}, "foil_stall_rad": {"foil_lift_coef": 1.0}}
_EBT_ONLY = {
    "ebt_added_mass_coef",
    "ebt_trailing_edge_coef",
    "ebt_section_coef",
    "head_added_mass_coef",
    "ebt_coupling",
}


@pytest.mark.parametrize(
    "field", [f for f in dataclasses.fields(RobotParams) if f.name != "name"], ids=lambda f: f.name
)
def test_every_parameter_reaches_the_model(field):
    base = load_params("uncalibrated")
    new_value = _FROM_LIMIT.get(field.name, _perturbed(base, field))
    assert new_value is not None, f"no perturbation defined for {field.name}"
    base = base.replace(**_NEEDS.get(field.name, {}))
    if field.name == "servo_update_rate_hz":  # a zero-order hold of the commands in bcfrepl.sim, not the model
        from bcfrepl.sim import BatchSim

        assert (
            BatchSim(base).servo_period_s == 0
            and BatchSim(base.replace(servo_update_rate_hz=50.0)).servo_period_s == 0.02
        )
        return
    if field.name in _EBT_ONLY:  # these act through the reactive-force plugin (bcfrepl.fluid)
        base = base.replace(fluid_model="ebt")
    if field.name in ("small_head_semi_axes_m", "small_head_mass_kg", "small_head_yaw_inertia_kg_m2"):
        base = base.replace(head="small")
    if field.name == "small_head_mass_kg":
        new_value = 0.2
    if field.name == "big_head_mass_kg":
        new_value = 0.5
    if field.name.endswith("_head_yaw_inertia_kg_m2"):
        new_value = 3e-4
    if field.name == "fluid_model":
        new_value = "ebt"
        try:
            import bcfrepl.fluid  # noqa: F401  (the elongated-body issue)
        except ModuleNotFoundError:
            with pytest.raises(ModuleNotFoundError):
                make_model(base.replace(fluid_model="ebt"))
            return
    changed = base.replace(**{field.name: new_value})
    if field.name in _POWER_FIELDS:
        tau, w = np.full((10, 4), 0.3), np.full((10, 4), 1.0)
        assert not np.allclose(energetics.input_power_W(tau, w, base), energetics.input_power_W(tau, w, changed))
        return
    mounts = ["thrust", "swim"] if field.name.startswith("mount_") is False else ["thrust"]
    assert any(_differs(_snapshot(base, m), _snapshot(changed, m)) for m in mounts), field.name


def test_every_field_documented_with_unit_and_source():
    for row in RobotParams.table():
        assert row["unit"] and row["doc"], row["name"]
        assert row["source"] in SOURCES


def test_the_model_built_from_a_set_has_its_body_plan():
    """What the model compiles to, not the set's own fields: as many yaw hinges as n_joints,
    spaced joint_spacing_m, behind the head's half-length; a fin sheet fin_thickness_m thick; for
    the paper's values (Sec. 4.1: four joints 6.5 cm apart, a 0.7 mm fin) and for changed ones."""
    for p in (load_params("uncalibrated"), load_params("uncalibrated", joint_spacing_m=0.05, fin_thickness_m=0.001)):
        m = make_model(p, "swim")
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        hinges = [j for j in range(m.njnt) if m.joint(j).name.startswith("joint")]
        assert len(hinges) == p.n_joints and all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in hinges)
        x = np.array([d.xanchor[j][0] for j in hinges])
        np.testing.assert_allclose(-x[0], p.head_semi_axes_m[0], atol=1e-12)
        np.testing.assert_allclose(-np.diff(x), p.joint_spacing_m, atol=1e-12)
        assert 2 * m.geom("fin").size.min() == pytest.approx(p.fin_thickness_m, rel=1e-12)
    paper_plan = load_params("uncalibrated")
    assert (paper_plan.n_joints, paper_plan.joint_spacing_m, paper_plan.fin_thickness_m) == (4, 0.065, 0.0007)


def test_parameter_file_roundtrip_and_errors(tmp_path):
    good = tmp_path / "p.json"
    good.write_text(json.dumps({"base": "uncalibrated", "values": {"fluid_density_kg_m3": 1200, "head": "small"}}))
    p = load_params(good)
    assert p.fluid_density_kg_m3 == 1200 and p.head == "small" and p.name == "p"
    assert make_model(p).opt.density == 1200
    bad_key = tmp_path / "bad.json"
    bad_key.write_text(json.dumps({"values": {"fluid_densty": 1}}))
    with pytest.raises(ValueError, match="fluid_densty"):
        load_params(bad_key)
    not_json = tmp_path / "x.json"
    not_json.write_text("{nope")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_params(not_json)
    with pytest.raises(ValueError, match="unknown parameter set"):
        load_params("no-such-set")
    with pytest.raises(ValueError, match="head"):
        load_params("uncalibrated", head="huge")
    with pytest.raises(ValueError, match="must be > 0"):
        load_params("uncalibrated", fin_span_m=-1.0)


def test_digest_changes_with_values():
    p = load_params("uncalibrated")
    assert p.digest() == load_params("uncalibrated").digest()
    assert p.digest() != p.replace(fin_span_m=0.09).digest()


def test_model_compiles_for_both_heads_and_mounts():
    for head in ("big", "small"):
        for mount in ("thrust", "swim"):
            m = make_model(load_params("uncalibrated", head=head), mount)
            assert m.nu == (6 if mount == "thrust" else 4)
            d = mujoco.MjData(m)
            mujoco.mj_step(m, d, 10)
            assert np.all(np.isfinite(d.qpos))


#: The modules that resolve a parameter set by name, file or None (``load_params``): the entry points.
#: Every other module takes a RobotParams and uses it as is (``params: RobotParams``).
RESOLVING_MODULES = {
    "bcfrepl/params.py": "defines load_params",
    "bcfrepl/cli_args.py": "--params of every command line",
    "bcfrepl/bench.py": "benchmark main",
    "bcfrepl/speed_limits/bench.py": "benchmark main",
    "bcfrepl/rl/bench.py": "benchmark main",
    "bcfrepl/video/bench.py": "benchmark main",
    "bcfrepl/tasks/__init__.py": "tasks.load, the dm_control-style public entry",
    "bcfrepl/speed_limits/study.py": "the fluid factor study's entry functions take a base set's name and overrides",
    "bcfrepl/rig/fit_report.py": "the unfitted default, the baseline each fit's held-out prediction is compared with",
    "bcfrepl/rig/fit_study.py": "the fit study's hidden sets, read from their files after the blind fit",
    "hardware/laptop/emulators.py": "the emulated rig's hidden set, from the file its configuration names",
}


#: The modules that take the set ``default`` names when given none (``PRESETS["default"]``): the set
#: is fixed where the config or the sweep is made and then stored whole with the run.
DEFAULTING_MODULES = {
    "bcfrepl/rl/env.py": "EnvConfig.params' default, stored whole in the run's config",
    "bcfrepl/rl/sweep.py": "sweep(params=None): one set for every job, stored whole in each run",
    "bcfrepl/rig/trials.py": "TrialSpec.params' default, stored whole in the trial's log",
}


def _modules_that(root, found) -> set:
    import ast

    out = set()
    for f in sorted([*(root / "bcfrepl").rglob("*.py"), *(root / "hardware").rglob("*.py")]):
        rel = f.relative_to(root).as_posix()
        if rel != "bcfrepl/params.py" and any(found(node) for node in ast.walk(ast.parse(f.read_text()))):
            out.add(rel)
    return out


def test_only_the_entry_points_resolve_a_parameter_set_by_name():
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def calls_load_params(node):
        if not isinstance(node, ast.Call):
            return False
        fn = node.func
        return (
            fn.id if isinstance(fn, ast.Name) else fn.attr if isinstance(fn, ast.Attribute) else None
        ) == "load_params"

    def reads_a_preset(node):
        v = node.value if isinstance(node, ast.Subscript) else None
        return (isinstance(v, ast.Name) and v.id == "PRESETS") or (isinstance(v, ast.Attribute) and v.attr == "PRESETS")

    calling = _modules_that(root, calls_load_params)
    assert calling == set(RESOLVING_MODULES) - {"bcfrepl/params.py"}, (
        sorted(calling - set(RESOLVING_MODULES)),
        sorted(set(RESOLVING_MODULES) - calling - {"bcfrepl/params.py"}),
    )
    defaulting = _modules_that(root, reads_a_preset)
    assert defaulting == set(DEFAULTING_MODULES), defaulting


def test_a_stored_set_comes_back_whole_and_a_named_other_set_is_refused():
    from bcfrepl.params import check_named_set, params_from_dict, same_robot

    p = load_params("uncalibrated", big_head_mass_kg=0.4).replace(name="trained-on")
    values = json.loads(json.dumps(p.to_dict()))  # as a saved config holds it
    back = params_from_dict(values, p.digest())
    assert back == p and back.digest() == p.digest()
    tampered = dict(values, big_head_mass_kg=0.41)
    with pytest.raises(ValueError, match=p.digest()):
        params_from_dict(tampered, p.digest())
    with pytest.raises(ValueError, match="no_such_field"):
        params_from_dict({**values, "no_such_field": 1})
    check_named_set(p, p.replace(name="another-name"), "run x")  # the same robot under another name
    assert same_robot(p, p.replace(name="x")) and not same_robot(p, UNCALIBRATED)
    with pytest.raises(ValueError) as e:
        check_named_set(p, UNCALIBRATED, "run x")
    msg = str(e.value)
    assert "\n" not in msg and p.digest() in msg and UNCALIBRATED.digest() in msg

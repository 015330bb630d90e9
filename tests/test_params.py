"""Every parameter of the set reaches the model (or the power model); files are checked."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from bcfrepl.analysis import energetics
from bcfrepl.model import make_model
from bcfrepl.params import SOURCES, RobotParams, load_params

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


def test_paper_values():
    p = load_params("uncalibrated")
    assert p.n_joints == 4 and p.joint_spacing_m == 0.065 and p.fin_thickness_m == 0.0007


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
    "bcfrepl/fluid/bench.py": "benchmark main",
    "bcfrepl/rl/bench.py": "benchmark main",
    "bcfrepl/video/bench.py": "benchmark main",
    "bcfrepl/tasks/__init__.py": "tasks.load, the dm_control-style public entry",
    "bcfrepl/rig/trials.py": "run_trial resolves its TrialSpec's name once",
    "bcfrepl/rig/analyze.py": "log_params: the set of a log that records none",
    "bcfrepl/fluid/study.py": "the fluid factor study's entry functions take a base set's name and overrides",
    "bcfrepl/rl/env.py": "the TorchRL env's config names its set (saved and resumed trainings)",
    "bcfrepl/rl/evaluate.py": "eval_run loads a saved run: the set its config records by name",
}


def test_only_the_entry_points_resolve_a_parameter_set_by_name():
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    calling = set()
    for f in sorted([*(root / "bcfrepl").rglob("*.py"), *(root / "hardware").rglob("*.py")]):
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                fn = node.func
                name = fn.id if isinstance(fn, ast.Name) else fn.attr if isinstance(fn, ast.Attribute) else None
                if name == "load_params":
                    calling.add(f.relative_to(root).as_posix())
    assert calling <= set(RESOLVING_MODULES), sorted(calling - set(RESOLVING_MODULES))

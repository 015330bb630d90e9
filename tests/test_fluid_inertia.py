"""MuJoCo's inertia-box fluid model (``fluid_model='inertia'``) against the formula of MuJoCo's docs.

MuJoCo's fluid docs ("Inertia model"): each body is its equivalent inertia box, half-sizes
r_x = sqrt(3 / (2 M) (I_yy + I_zz - I_xx)) (and cyclic); in the body's inertial frame the force
is f_i = -2 rho r_j r_k |v_i| v_i - 6 beta pi r_eq v_i with r_eq = (r_x + r_y + r_z) / 3. The
tests tow bodies at a fixed velocity and compare MuJoCo's ``qfrc_fluid`` with that formula,
written here from the docs (not from the code under test).
"""

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from bcfrepl.model import make_mjcf, make_model
from bcfrepl.params import DM_CONTROL_SWIMMER_DENSITY_KG_M3, load_params


def _box_half_sizes(mass, inertia):
    ixx, iyy, izz = inertia
    return np.sqrt(1.5 / mass * np.array([iyy + izz - ixx, izz + ixx - iyy, ixx + iyy - izz]))


def _documented_force(rho, beta, r, v_local):
    """Force of the inertia model on one body, in its inertial frame (MuJoCo docs)."""
    r_eq = r.mean()
    area = np.array([r[1] * r[2], r[2] * r[0], r[0] * r[1]])
    return -2.0 * rho * area * np.abs(v_local) * v_local - 6.0 * beta * np.pi * r_eq * v_local


@pytest.mark.parametrize("U", [0.05, 0.2, 0.5])
def test_towed_box_drag_equals_the_documented_formula(U):
    p = load_params("inertia-dmc-swimmer")
    size = (0.05, 0.02, 0.015)  # half sizes (m): a box's equivalent inertia box is itself
    xml = f"""<mujoco><option density="{p.fluid_density_kg_m3}" viscosity="{p.fluid_viscosity_Pa_s}" gravity="0 0 0"/>
      <worldbody><body><joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" axis="0 1 0"/>
      <geom type="box" size="{size[0]} {size[1]} {size[2]}" density="1000"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qvel[:] = [U, 0.3 * U]
    mujoco.mj_forward(m, d)
    r = _box_half_sizes(m.body_mass[1], m.body_inertia[1])
    np.testing.assert_allclose(r, size, rtol=1e-9)  # the equivalent box of a box is the box
    f = _documented_force(p.fluid_density_kg_m3, p.fluid_viscosity_Pa_s, r, np.array([U, 0.3 * U, 0.0]))
    np.testing.assert_allclose(d.qfrc_fluid, f[:2], rtol=1e-9)
    # quadratic in speed at these Reynolds numbers: viscous part below 1 %
    assert abs(6 * p.fluid_viscosity_Pa_s * np.pi * r.mean() * U) < 0.01 * abs(f[0])


@pytest.mark.parametrize("mount", ["swim", "thrust"])
def test_the_robot_under_the_inertia_model_feels_the_documented_drag_on_every_body(mount):
    p = load_params("inertia-dmc-swimmer")
    xml = make_mjcf(p, mount)
    assert 'fluidshape="ellipsoid"' not in xml and "plugin" not in xml
    m = make_model(p, mount)
    assert m.opt.density == DM_CONTROL_SWIMMER_DENSITY_KG_M3
    d = mujoco.MjData(m)
    v_world = np.array([0.25, -0.1, 0.0])
    d.qvel[:2] = v_world[:2]  # tow the straight robot: every body moves at v_world
    mujoco.mj_forward(m, d)
    expected = np.zeros(3)
    for b in range(1, m.nbody):
        if m.body_mass[b] <= 0:
            continue
        R = d.ximat[b].reshape(3, 3)  # the body's inertial frame in world coordinates
        r = _box_half_sizes(m.body_mass[b], m.body_inertia[b])
        expected += R @ _documented_force(m.opt.density, m.opt.viscosity, r, R.T @ v_world)
    np.testing.assert_allclose(d.qfrc_fluid[:2], expected[:2], rtol=1e-8)
    # the ellipsoid model would give another number: the switch really changes the model
    d2 = mujoco.MjData(q := make_model(p.replace(fluid_model="quasisteady"), mount))
    d2.qvel[:2] = v_world[:2]
    mujoco.mj_forward(q, d2)
    assert not np.allclose(d2.qfrc_fluid[:2], d.qfrc_fluid[:2], rtol=0.05)


def test_inertia_model_drag_scales_with_density():
    forces = []
    for rho in (1000.0, 3000.0):
        m = make_model(load_params("inertia-water", fluid_density_kg_m3=rho, fluid_viscosity_Pa_s=1e-12), "swim")
        d = mujoco.MjData(m)
        d.qvel[0] = 0.3
        mujoco.mj_forward(m, d)
        forces.append(d.qfrc_fluid[0])
    assert forces[1] == pytest.approx(3.0 * forces[0], rel=1e-6) and forces[0] < 0


def test_gait_cli_takes_fluid_inertia_and_rejects_an_unknown_model():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcfrepl.cli",
            "gait",
            "--psi",
            "0.5",
            "--fluid",
            "inertia",
            "--set",
            f"fluid_density_kg_m3={DM_CONTROL_SWIMMER_DENSITY_KG_M3}",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert np.isfinite(r["mean_force_N"]) and r["mean_force_N"] > 0.5 and np.isfinite(r["speed_cm_s"])
    bad = subprocess.run(
        [sys.executable, "-m", "bcfrepl.cli", "gait", "--psi", "0.5", "--fluid", "box"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "inertia" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1

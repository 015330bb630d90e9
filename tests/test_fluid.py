"""The elongated-body reactive forces (bcfrepl.fluid): closed form, glide, work, timestep, C = numpy."""

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from bcfrepl.analysis.kinematics import Midline
from bcfrepl.cpg import CPG
from bcfrepl.fluid import ebt
from bcfrepl.gaits import Gait, evaluate
from bcfrepl.model import make_mjcf, make_model
from bcfrepl.params import load_params
from bcfrepl.speed_limits import diagnostics as dg

NO_QS = {f"{g}_fluidcoef": (0.0, 0.0, 0.0, 0.0, 0.0) for g in ("head", "link", "fin")}  # reactive forces alone


def _wave_midline(U=0.2, f=1.0, a=0.005, lam=0.4, length=0.3):
    w, k = 2 * np.pi * f, 2 * np.pi / lam
    t = np.arange(0, 4, 1e-3)
    xi = np.unique(np.concatenate([np.linspace(0, length, 31), [length - 1e-3]]))
    X = U * t[:, None] - xi[None]
    Y = a * np.sin(k * xi[None] - w * t[:, None])
    return Midline(t, np.stack([X, Y], -1), xi), w, k


@pytest.mark.parametrize("U", [0.1, 0.2, 0.3])
def test_travelling_wave_thrust_equals_lighthill_closed_form(U):
    # (U > 0: the large-amplitude edge term needs flow leaving the edge; at U = 0 it is gated off)
    m, w, k = _wave_midline(U=U)
    mte = 5.0
    closed = 0.25 * mte * 0.005**2 * w**2 * (1 - (U * k / w) ** 2)
    lt = dg.lighthill_thrust(m, mte)
    assert lt["thrust_large_amp_N"] == pytest.approx(closed, rel=0.02)
    assert lt["thrust_small_amp_N"] == pytest.approx(closed, rel=0.02)
    assert dg.zero_thrust_speed_cm_s(m) == pytest.approx(w / k * 100, rel=0.02)


def _plugin_force(m, d):
    """The plugin's share of qfrc_passive (the rest: springs, dampers, gravity compensation, fluid)."""
    return d.qfrc_passive - d.qfrc_spring - d.qfrc_damper - d.qfrc_gravcomp - d.qfrc_fluid


def test_c_plugin_trailing_edge_force_equals_the_formula():
    """The plugin's edge force at a given state = 1/2 m w^2 t - u w n, from numpy (no sections)."""
    p = load_params(
        "default", fluid_model="ebt", ebt_section_coef=0.0, head_added_mass_coef=0.0, ebt_coupling="explicit"
    )
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    cfg = ebt.config_for(p)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-0.4, 0.4, m.nq)
        d.qvel[:] = rng.uniform(-0.5, 0.5, m.nv)
        d.qvel[0] = 0.3
        mujoco.mj_forward(m, d)
        q_ref, _ = ebt.reactive_qfrc(m, d, cfg, np.zeros(0), np.zeros(m.nv))
        np.testing.assert_allclose(_plugin_force(m, d), q_ref, atol=1e-12)
        assert np.abs(q_ref).max() > 1e-4  # the state does produce a force


def test_glide_at_constant_speed_feels_no_reactive_force():
    p = load_params("default", fluid_model="ebt", fluid_viscosity_Pa_s=1e-12, **NO_QS)  # no drag at all
    m = make_model(p, "swim")
    d = mujoco.MjData(m)
    d.qvel[0] = 0.3
    for _ in range(500):
        mujoco.mj_step(m, d)
        assert np.abs(_plugin_force(m, d)).max() < 1e-12
    assert d.qvel[0] == pytest.approx(0.3, abs=1e-9)
    assert d.qpos[0] == pytest.approx(0.3 * 500 * m.opt.timestep, rel=1e-9)


def _work_last_cycle(p, cycles=4, psi=0.6):
    """Work of the reactive forces over the last of ``cycles`` 1 Hz tail beats on the mount."""
    m = make_model(p, "thrust")
    d = mujoco.MjData(m)
    cpg = CPG(1, 4)
    cpg.set(psi_rad=psi)
    cpg.reset()
    n = int(round(cycles / m.opt.timestep))
    cmd = cpg.rollout(n, m.opt.timestep)[0]
    P = np.empty(n)
    for k in range(n):
        d.ctrl[:4] = cmd[k]
        v = d.qvel.copy()
        mujoco.mj_step(m, d)
        P[k] = _plugin_force(m, d) @ v
    last = slice(n - int(round(1 / m.opt.timestep)), n)
    return P[last].sum() * m.opt.timestep, np.abs(P[last]).sum() * m.opt.timestep


def test_oscillating_in_still_fluid_gains_no_net_work():
    # The added-mass (potential-flow) part is conservative: over a steady (periodic) cycle its work
    # vanishes, up to the time discretisation (4 % at 2 ms, 0.6 % at 0.5 ms). The quasi-steady
    # drag stays on so that the motion settles to a periodic one (without any drag the
    # servo/added-mass mode rings and the motion is not periodic).
    W, Wabs = _work_last_cycle(load_params("default", fluid_model="ebt", ebt_trailing_edge_coef=0.0, timestep_s=0.0005))
    assert Wabs > 0.1 and abs(W) < 0.02 * Wabs
    # the trailing edge only ever takes energy out (shed into the wake): never a net gain
    W, Wabs = _work_last_cycle(
        load_params("default", fluid_model="ebt", ebt_section_coef=0.0, head_added_mass_coef=0.0)
    )
    assert Wabs > 1e-3 and W <= 0


@pytest.mark.parametrize("mount", ["swim", "thrust"])
def test_c_plugin_force_equals_numpy_at_random_states_with_gravity(mount):
    """Every term (sections, head, edge, implicit coupling with the actuators and the bias force the
    plugin computes itself) at arbitrary states, gravity switched on in the plane so that the
    plugin's own bias RNE is checked with a gravity term too."""
    p = load_params("default", fluid_model="ebt")
    mc = make_model(p, mount)
    mr = mujoco.MjModel.from_xml_string(make_mjcf(p.replace(fluid_model="quasisteady"), mount))
    for m in (mc, mr):
        m.opt.gravity[:] = (0.7, -0.4, 0.0)
    dc, dr = mujoco.MjData(mc), mujoco.MjData(mr)
    cfg = ebt.config_for(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        qpos, qvel = rng.uniform(-0.4, 0.4, mc.nq), rng.uniform(-0.5, 0.5, mc.nv)
        qvel[0] = 0.3
        ctrl = rng.uniform(-1, 1, mc.nu)
        for m, d in ((mc, dc), (mr, dr)):
            d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
            mujoco.mj_forward(m, d)
        q_ref, _ = ebt.reactive_qfrc(mr, dr, cfg, np.zeros(0), np.zeros(mr.nv))
        assert np.abs(q_ref).max() > 1e-3
        np.testing.assert_allclose(_plugin_force(mc, dc), q_ref, rtol=0, atol=1e-10 * np.abs(q_ref).max())


@pytest.mark.parametrize("mount", ["swim", "thrust"])
def test_c_path_equals_numpy_reference(mount):
    p = load_params("default", fluid_model="ebt")
    mc = make_model(p, mount)
    mr = mujoco.MjModel.from_xml_string(make_mjcf(p.replace(fluid_model="quasisteady"), mount))
    cpg = CPG(1, 4)
    cpg.set(psi_rad=0.6)
    cpg.reset()
    n = 300
    ctrl = np.zeros((n, mc.nu))
    ctrl[:, :4] = cpg.rollout(n, p.timestep_s)[0]
    dc, dr = mujoco.MjData(mc), mujoco.MjData(mr)
    qc, qr = [], []
    for k in range(n):
        dc.ctrl[:] = ctrl[k]
        mujoco.mj_step(mc, dc)
        qc.append(dc.qpos.copy())
    ebt.reference_step(mr, dr, ebt.config_for(p), n, ctrl, lambda d: qr.append(d.qpos.copy()))
    qc, qr = np.array(qc), np.array(qr)
    assert np.abs(qc).max() > 0.1
    np.testing.assert_allclose(qc, qr, atol=1e-10)
    # and the reactive forces did change the motion
    dq = mujoco.MjData(mr)
    qq = []
    for k in range(n):
        dq.ctrl[:] = ctrl[k]
        mujoco.mj_step(mr, dq)
        qq.append(dq.qpos.copy())
    assert np.abs(np.array(qq) - qc).max() > 1e-3


@pytest.mark.parametrize("params,force_rel", [("calibrated", 0.03), ("default", 0.05)])
def test_timestep_convergence_at_2ms(params, force_rel):
    # the reactive forces at 2 ms against a 4x smaller step: on the two-coefficient set within 3 %;
    # on the selected default (smaller fin, beta 0.5) F_a runs up to ~4 % high at 2 ms, speeds within 2 %
    gaits = [Gait.make(x) for x in (0.93, 0.13)]
    r2 = evaluate(gaits, load_params(params, fluid_model="ebt"))
    r05 = evaluate(gaits, load_params(params, fluid_model="ebt", timestep_s=0.0005))
    for a, b in zip(r2, r05):
        assert not a["unstable"]
        assert a["speed_cm_s"] == pytest.approx(b["speed_cm_s"], rel=0.02)
        assert a["mean_force_N"] == pytest.approx(b["mean_force_N"], rel=force_rel)


def test_explicit_coupling_diverges_where_implicit_is_stable():
    g = [Gait.make(0.58)]
    with pytest.warns(UserWarning, match="unstable"):
        bad = evaluate(g, load_params("default", fluid_model="ebt", ebt_coupling="explicit"), swim=False)[0]
    good = evaluate(g, load_params("default", fluid_model="ebt"), swim=False)[0]
    assert bad["unstable"] and np.isnan(bad["mean_force_N"])
    assert not good["unstable"] and np.isfinite(good["mean_force_N"])


def test_head_added_mass_is_lambs_and_matches_mujoco_virtual_mass():
    p = load_params("default")
    am = ebt.ellipsoid_added_mass(p.head_semi_axes_m, p.fluid_density_kg_m3)
    gf = make_model(p, "swim").geom_fluid[1]  # head geom: flag, 5 coefficients, virtual mass x3, inertia x3
    assert am["surge_kg"] == pytest.approx(gf[6] * 1000, rel=1e-4)
    assert am["sway_kg"] == pytest.approx(gf[7] * 1000, rel=1e-4)
    assert am["yaw_kg_m2"] == pytest.approx(gf[11] * 1000, rel=1e-4)
    assert am["surge_kg"] < am["sway_kg"] < am["displaced_kg"]
    sphere = ebt.ellipsoid_added_mass((0.05, 0.05, 0.05), 1000.0)
    assert sphere["sway_kg"] == pytest.approx(0.5 * sphere["displaced_kg"], rel=1e-6)  # a sphere: half its volume


def test_quasisteady_model_unchanged_by_the_new_fields():
    p = load_params("calibrated")
    xml = make_mjcf(p, "swim")
    assert "plugin" not in xml and "<inertial" not in xml
    assert make_model(p.replace(big_head_yaw_inertia_kg_m2=3e-4), "swim").body_inertia[1, 2] == pytest.approx(3e-4)


def test_towed_drag_is_quadratic_and_balance_speed_finite():
    td = dg.towed_drag(load_params("default"))
    U, D = np.array(td["speeds_m_s"]), np.array(td["drag_N"])
    assert np.all(D > 0)
    np.testing.assert_allclose(D, td["k_D_N_s2_m2"] * U**2, rtol=0.05)
    m, _, _ = _wave_midline(U=0.2, a=0.03)
    ub = dg.balance_speed_cm_s(m, 5.0, td["k_D_N_s2_m2"])
    assert 0 < ub < dg.zero_thrust_speed_cm_s(m)


def test_gait_cli_with_ebt_and_head_parameters():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcfrepl.cli",
            "gait",
            "--psi",
            "0.6",
            "--fluid",
            "ebt",
            "--set",
            "big_head_mass_kg=0.35",
            "--set",
            "head_added_mass_coef=0.5",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert np.isfinite(r["speed_cm_s"]) and r["speed_cm_s"] > 5
    bad = subprocess.run(
        [sys.executable, "-m", "bcfrepl.cli", "gait", "--psi", "0.6", "--set", "ebt_coupling=semi"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "ebt_coupling" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_bench_runs_and_reports_both_clocks():
    from bcfrepl.speed_limits.bench import bench

    out = bench(reps=1, nsteps=50, nsim=2)
    for mount in ("thrust", "swim"):
        assert out[f"{mount}_us_per_step_quasisteady_cpu"] > 0 and out[f"{mount}_us_per_step_ebt_cpu"] > 0
        assert np.isfinite(out[f"{mount}_ratio_cpu"]) and np.isfinite(out[f"{mount}_ratio_wall"])
    assert out["met"] in ("yes", "no")
    with pytest.raises(ValueError, match="reps"):
        bench(reps=0)

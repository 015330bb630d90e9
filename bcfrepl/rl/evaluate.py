"""Evaluating trained policies: the learned gait, its distance to the iso-force set, switching (Sec. 5.1, 6).

- :func:`learned_setpoint`: the deterministic policy's CPG set point for a target, taken
  as the decision at rest (the first observation of an episode: lags 0, F_d).
- :func:`eval_run`: that set point held while the frequency changes (Sec. 6: the
  frequency is changed after training, the gait kept) and run through
  :func:`bcfrepl.gaits.evaluate` on the mount and swimming: ``target_N``,
  ``mean_force_N``, ``rel_error``, ``psi``, ``body_wavelength_cm``,
  ``track_wavelength_cm``, ``speed_cm_s``, and the distance to the iso-force set.
- :func:`iso_force_lag`: the shared lag with F_a = F_d on the mount, by a 1-D search
  with ``gaits.evaluate(swim=False)`` (the CPG is open loop given its set points, so
  the set {psi : F_a(psi) = F_d} is a property of the gait map, not of the policy).
- :func:`nearest_iso_force_point`: for three independent lags (``n_lags=3``) that set is
  a 2-D surface in the 3-lag space; the nearest point of it to the learned lags, from a
  coarse cached 3-D gait map (:func:`lag_force_map`, ``bcfrepl.mapping.gait_map``), its
  cubic interpolant, and closest-point steps on the simulator itself; where the point
  lies (along and off the diagonal). :func:`distance_to_iso_force` picks 1-D or 3-D.
- :func:`switching_transient`: one goal-conditioned policy in closed loop, F_d changed
  in steps; the CPG's smooth convergence and the time until F_a is within 5 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from ..gaits import EvalConfig, Gait, evaluate
from ..params import RobotParams
from .env import ThrustEnv
from .train import TrainConfig, deterministic_action, load_run


def mount_force_N(
    lags,
    params: RobotParams,
    freq_hz: float = 1.0,
    amp_rad: float = 0.3,
    signed: bool = False,
    mount_cycles: int = 3,
    offsets_rad: float = 0.0,
) -> np.ndarray:
    """F_a on the mount for each row of lags (one shared lag or N-1 lags per row)."""
    p = params
    rows = np.atleast_2d(np.asarray(lags, float))
    if rows.shape[0] == 1 and rows.shape[1] > p.n_joints - 1:
        rows = rows.T
    gaits = [Gait.make(r if r.size > 1 else r[0], freq_hz, amp_rad, offsets_rad, n_joints=p.n_joints) for r in rows]
    res = evaluate(gaits, p, EvalConfig(mount_cycles=mount_cycles), swim=False)
    fa = np.array([r["mean_force_N"] for r in res])
    if signed:
        fa = fa * np.sign([r["mean_thrust_N"] for r in res])
    return fa


def iso_force_lag(
    target_N: float, params: RobotParams, freq_hz: float = 1.0, amp_rad: float = 0.3, n_grid: int = 33, refine: int = 3
) -> dict:
    """The shared neighbour lag psi* with F_a(psi*) = F_d (first crossing from psi = 0 on).

    Forward targets search psi in [0, pi], negative targets psi in [-pi, 0] with the force
    signed by the mean thrust. Returns ``psi_rad`` (nan when unreachable), ``force_N``,
    ``reachable``, and the grid's ``max_force_N`` / ``min_force_N``.
    """
    signed = target_N < 0
    sgn = -1.0 if signed else 1.0
    grid = sgn * np.linspace(0.0, np.pi, n_grid)
    F = mount_force_N(grid[:, None], params, freq_hz, amp_rad, signed=signed)
    d = F - target_N
    out = {
        "target_N": float(target_N),
        "max_force_N": float(F.max()),
        "min_force_N": float(F.min()),
        "grid_rad": grid.tolist(),
        "grid_force_N": F.tolist(),
    }
    idx = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    if len(idx) == 0:
        out.update(psi_rad=float("nan"), force_N=float("nan"), reachable=False)
        return out
    a, b = grid[idx[0]], grid[idx[0] + 1]
    fa_, fb_ = F[idx[0]], F[idx[0] + 1]
    for _ in range(refine):  # refine the bracket on a finer grid
        sub = np.linspace(a, b, 9)
        Fs = mount_force_N(sub[:, None], params, freq_hz, amp_rad, signed=signed)
        ds = Fs - target_N
        j = np.flatnonzero(np.sign(ds[:-1]) != np.sign(ds[1:]))
        if len(j) == 0:
            break
        a, b, fa_, fb_ = sub[j[0]], sub[j[0] + 1], Fs[j[0]], Fs[j[0] + 1]
    psi = a + (target_N - fa_) * (b - a) / (fb_ - fa_)  # linear interpolation inside the bracket
    out.update(
        psi_rad=float(psi),
        force_N=float(mount_force_N([[psi]], params, freq_hz, amp_rad, signed=signed)[0]),
        reachable=True,
    )
    return out


def lag_force_map(
    params: RobotParams,
    freq_hz: float = 1.0,
    amp_rad: float = 0.3,
    offsets_rad: float = 0.0,
    bounds_rad=(0.0, np.pi),
    n_per_axis: int = 7,
    mount_cycles: int = 3,
    progress: bool = False,
) -> dict:
    """The coarse 3-D gait map F_a(psi1, psi2, psi3) on the mount, cached (``bcfrepl.cache``).

    ``n_per_axis`` lags per axis over ``bounds_rad`` (7: 343 gaits, ~8 s on 2 loaded cores,
    once per parameter set, frequency, amplitude and code version). Returns ``axis_rad`` (n,),
    ``force_N`` (n, n, n) = F_a and ``thrust_N`` = the mean thrust Fx, indexed [psi1, psi2, psi3].
    """
    from ..cache import cached
    from ..mapping import gait_map

    p = params
    if p.n_joints != 4:
        raise ValueError(f"lag_force_map: a 3-lag map needs 4 joints, the parameter set has {p.n_joints}")
    if int(n_per_axis) < 4:
        raise ValueError(f"lag_force_map: n_per_axis must be >= 4 (a cubic interpolant), got {n_per_axis}")
    axis = np.linspace(float(bounds_rad[0]), float(bounds_rad[1]), int(n_per_axis))
    inputs = {
        "params": p.digest(),
        "head": p.head,
        "freq_hz": float(freq_hz),
        "amp_rad": np.atleast_1d(amp_rad).tolist(),
        "offsets_rad": np.atleast_1d(offsets_rad).tolist(),
        "axis_rad": axis.tolist(),
        "mount_cycles": int(mount_cycles),
    }

    def compute():
        df = gait_map(
            axis,
            axis,
            axis,
            freq_hz=(float(freq_hz),),
            amp_rad=(amp_rad,),
            offsets_rad=offsets_rad,
            head=p.head,
            params=p,
            config=EvalConfig(mount_cycles=int(mount_cycles)),
            progress=progress,
            swim=False,
        )
        n = len(axis)
        return {
            "axis_rad": axis,
            "force_N": df["mean_force_N"].to_numpy().reshape(n, n, n),
            "thrust_N": df["mean_thrust_N"].to_numpy().reshape(n, n, n),
        }

    return cached("iso_force_lag_map3", inputs, compute, verbose=False)


def _surface_points(axis, G, level, n_fine: int = 25):
    """Points of {G = level} on the edges of a fine grid of the cubic interpolant of G."""
    from scipy.interpolate import RegularGridInterpolator

    f = RegularGridInterpolator((axis, axis, axis), G, method="cubic")
    fine = np.linspace(axis[0], axis[-1], n_fine)
    X = np.stack(np.meshgrid(fine, fine, fine, indexing="ij"), -1)
    D = f(X.reshape(-1, 3)).reshape(n_fine, n_fine, n_fine) - level
    pts = []
    for ax in range(3):
        a = np.moveaxis(D, ax, 0)
        xa = np.moveaxis(X, ax, 0)
        cross = np.sign(a[:-1]) != np.sign(a[1:])
        t = a[:-1][cross] / (a[:-1][cross] - a[1:][cross])
        pts.append(xa[:-1][cross] + t[:, None] * (xa[1:][cross] - xa[:-1][cross]))
    return f, np.concatenate(pts) if pts else np.zeros((0, 3))


def nearest_iso_force_point(
    lags,
    target_N: float,
    params: RobotParams,
    freq_hz: float = 1.0,
    amp_rad: float = 0.3,
    offsets_rad: float = 0.0,
    bounds_rad=(0.0, np.pi),
    n_per_axis: int = 7,
    newton_iterations: int = 6,
    fd_step_rad: float = 0.01,
    diagonal_tol_rad: float = 0.05,
    progress: bool = False,
) -> dict:
    """The point of the 2-D iso-force surface {F_a(psi1, psi2, psi3) = F_d} nearest to 3 lags.

    1. the coarse 3-D map (:func:`lag_force_map`, cached), its cubic interpolant, and the
       surface's points on a fine grid of it: the nearest one is a global first guess;
    2. SLSQP on the interpolant: min |x - lags| subject to F(x) = F_d, within the bounds;
    3. on the simulator itself, ``newton_iterations`` closest-point steps: F and its
       gradient g at y (central differences, one batch of 7 gaits), then y <- the projection
       of the lags onto the linearised surface {F(y) + g (x - y) = F_d}.

    Returns ``distance_rad`` (|lags - nearest|), ``nearest_lags_rad``, ``nearest_force_N``
    (simulated), ``nearest_mean_lag_rad`` (its position along the diagonal),
    ``nearest_off_diagonal_rad`` (its distance from the diagonal), ``near_diagonal``, the
    surface's extent in the box (``surface_mean_lag_range_rad``, ``surface_max_off_diagonal_rad``),
    the map-only answer ``map_distance_rad``, and ``reachable`` (False: no such surface in the box).
    A negative target signs F_a by the mean thrust (backward gaits, bounds [-pi, 0]).
    """
    from scipy.optimize import minimize

    x0 = np.asarray(lags, float).reshape(-1)
    if x0.size != 3:
        raise ValueError(f"nearest_iso_force_point: expected 3 lags, got {x0.size}")
    signed = target_N < 0
    m = lag_force_map(params, freq_hz, amp_rad, offsets_rad, bounds_rad, n_per_axis, progress=progress)
    G = m["force_N"] * (np.sign(m["thrust_N"]) if signed else 1.0)
    axis = m["axis_rad"]
    f, cloud = _surface_points(axis, G, target_N)
    out = {
        "target_N": float(target_N),
        "lags_rad": x0.tolist(),
        "map_points_per_axis": int(n_per_axis),
        "map_force_range_N": [float(G.min()), float(G.max())],
        "reachable": bool(len(cloud)),
    }
    if not len(cloud):
        return out
    lo, hi = float(axis[0]), float(axis[-1])
    y = cloud[np.argmin(((cloud - x0) ** 2).sum(1))]
    res = minimize(
        lambda x: float(((x - x0) ** 2).sum()),
        y,
        jac=lambda x: 2 * (x - x0),
        method="SLSQP",
        bounds=[(lo, hi)] * 3,
        constraints=[{"type": "eq", "fun": lambda x: float(f(x[None])[0]) - target_N}],
        options={"ftol": 1e-12, "maxiter": 100},
    )
    if res.success and abs(float(f(res.x[None])[0]) - target_N) < 1e-6:
        y = res.x
    out["map_nearest_lags_rad"] = y.tolist()
    out["map_distance_rad"] = float(np.linalg.norm(y - x0))
    steps = np.vstack([np.zeros(3), np.eye(3) * fd_step_rad, -np.eye(3) * fd_step_rad])
    Fy = float("nan")
    for _ in range(int(newton_iterations)):
        F = mount_force_N(y[None, :] + steps, params, freq_hz, amp_rad, signed=signed, offsets_rad=offsets_rad)
        Fy = float(F[0])
        g = (F[1:4] - F[4:7]) / (2 * fd_step_rad)
        if float(g @ g) < 1e-12:  # flat: no direction to the surface
            break
        y_new = np.clip(x0 - (Fy + g @ (x0 - y) - target_N) / float(g @ g) * g, lo, hi)
        if np.linalg.norm(y_new - y) < 1e-5:
            y = y_new
            break
        y = y_new
    Fy = float(mount_force_N(y[None, :], params, freq_hz, amp_rad, signed=signed, offsets_rad=offsets_rad)[0])
    mean = float(y.mean())
    off = float(np.linalg.norm(y - mean))
    cm = cloud.mean(1)
    out.update(
        distance_rad=float(np.linalg.norm(y - x0)),
        nearest_lags_rad=y.tolist(),
        nearest_force_N=Fy,
        nearest_rel_residual=float(abs(Fy - target_N) / abs(target_N)),
        nearest_mean_lag_rad=mean,
        nearest_off_diagonal_rad=off,
        near_diagonal=bool(off <= diagonal_tol_rad),
        surface_mean_lag_range_rad=[float(cm.min()), float(cm.max())],
        surface_max_off_diagonal_rad=float(np.linalg.norm(cloud - cm[:, None], axis=1).max()),
    )
    return out


def distance_to_iso_force(
    lags,
    target_N: float,
    params: RobotParams,
    freq_hz: float = 1.0,
    amp_rad: float = 0.3,
    offsets_rad: float = 0.0,
    bounds_rad=None,
    n_per_axis: int = 7,
) -> dict:
    """How far learned lags are from the iso-force set, and where on it they land.

    One lag (the policy moves along the diagonal): the set is the point psi* of
    :func:`iso_force_lag`; ``lag_distance_rad`` = |psi - psi*|. Three lags: the set is a
    surface in the 3-lag space; ``lag_distance_rad`` is the distance to its nearest point
    (:func:`nearest_iso_force_point`, under ``surface``), and ``diagonal_offset_rad`` the
    shift s of all lags along the diagonal that brings F_a to F_d (a longer way, |s| sqrt 3).
    """
    lags = np.atleast_1d(np.asarray(lags, float))
    signed = target_N < 0
    if bounds_rad is None:
        bounds_rad = (-np.pi, 0.0) if signed else (0.0, np.pi)
    ref = iso_force_lag(target_N, params, freq_hz, amp_rad)
    out = {"iso_force_lag_rad": ref["psi_rad"], "reachable": ref["reachable"], "learned_lags_rad": lags.tolist()}
    if lags.size == 1:
        if ref["reachable"]:
            out["lag_distance_rad"] = float(abs(lags[0] - ref["psi_rad"]))
        return out
    surf = nearest_iso_force_point(lags, target_N, params, freq_hz, amp_rad, offsets_rad, bounds_rad, n_per_axis)
    out["surface"] = surf
    out["reachable"] = bool(ref["reachable"] or surf["reachable"])
    out["lag_distance_rad"] = surf.get("distance_rad", float("nan"))
    # every shift that keeps the lags within the bounds, the crossing nearest to s = 0, refined
    lo, hi = float(bounds_rad[0]), float(bounds_rad[1])
    s_grid = np.unique(np.r_[np.linspace(lo - lags.min(), hi - lags.max(), 25), 0.0])

    def fa(s):
        return mount_force_N(
            lags[None, :] + s[:, None], params, freq_hz, amp_rad, signed=signed, offsets_rad=offsets_rad
        )

    F = fa(s_grid)
    d = F - target_N
    j = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    if len(j):
        k = j[np.argmin(np.minimum(np.abs(s_grid[j]), np.abs(s_grid[j + 1])))]
        sub = np.linspace(s_grid[k], s_grid[k + 1], 9)
        Fs = fa(sub)
        i = np.flatnonzero(np.sign(Fs[:-1] - target_N) != np.sign(Fs[1:] - target_N))
        i = int(i[0]) if len(i) else 0
        s = sub[i] + (target_N - Fs[i]) * (sub[i + 1] - sub[i]) / (Fs[i + 1] - Fs[i])
        out["diagonal_offset_rad"] = float(s)
        out["diagonal_shift_distance_rad"] = float(abs(s) * np.sqrt(lags.size))
    else:
        out["diagonal_offset_rad"] = float("nan")
        out["diagonal_shift_distance_rad"] = float("nan")
    if ref["reachable"]:
        out["mean_lag_minus_shared_rad"] = float(lags.mean() - ref["psi_rad"])
    return out


def learned_setpoint(actor, config: TrainConfig, target_N: float, n_joints: int) -> np.ndarray:
    """The policy's mean lags (N-1,) for F_d at rest (observation [0, ..., 0, F_d]), clipped;
    ``n_joints``: the robot's (of the parameter set the run was trained on)."""
    env_c = config.env
    n = int(n_joints)
    obs = torch.zeros(1, n)
    obs[0, -1] = float(target_N)
    a = deterministic_action(actor, TensorDict({"observation": obs}, [1]))[0].double().numpy()
    lo, hi = env_c.lag_bounds_rad
    psi = np.clip(a[: env_c.n_lags], lo, hi)
    return np.repeat(psi, n - 1) if env_c.n_lags == 1 else psi


def eval_run(
    run_dir: str | Path,
    target_N: float | None = None,
    freq_hz: float | None = None,
    iso_force: bool = True,
    nthread: int = 0,
    params: RobotParams | None = None,
) -> dict:
    """The learned gait for ``target_N`` held at ``freq_hz`` (defaults: the training target and
    frequency), evaluated on the mount and swimming freely (see the module doc). ``nthread``:
    MuJoCo threads (0: every core; the result does not depend on it).

    The robot is the parameter set the run stored. ``params`` (a set given by name, ``--params``) is
    refused when it is another robot (``ValueError`` naming both digests); a run saved before runs
    stored their set needs it."""
    config, actor, _ = load_run(run_dir, params)
    lo, hi = config.target_force_N
    target = float(lo if target_N is None else target_N)
    f = float(config.env.freq_hz if freq_hz is None else freq_hz)
    env_c = config.env
    p = env_c.params  # the set the run was trained on, as it stored it
    if env_c.head:
        p = p.replace(head=env_c.head)
    psi = learned_setpoint(actor, config, target, p.n_joints)
    g = Gait.make(psi, f, env_c.amp_rad, env_c.offsets_rad, n_joints=p.n_joints)
    r = evaluate([g], p, EvalConfig(nthread=int(nthread)))[0]
    fa = r["mean_force_N"] * (np.sign(r["mean_thrust_N"]) if target < 0 else 1.0)
    out = {
        "target_N": target,
        "freq_hz": f,
        "trained_freq_hz": env_c.freq_hz,
        "trained_target_range_N": [lo, hi],
        "mean_force_N": float(fa),
        "rel_error": float(abs(fa - target) / abs(target)),
        "psi": [float(x) for x in psi],
        "body_wavelength_cm": r["body_wavelength_cm"],
        "track_wavelength_cm": r["track_wavelength_cm"],
        "speed_cm_s": r["speed_cm_s"],
        "mean_thrust_N": r["mean_thrust_N"],
        "tail_beat_hz": r["tail_beat_hz"],
        "power_W": r["power_W"],
        "cot_J_per_m": r["cot_J_per_m"],
        "params": p.name,
        "params_digest": env_c.params.digest(),
    }
    if iso_force:
        out["iso_force"] = distance_to_iso_force(
            psi[:1] if env_c.n_lags == 1 else psi,
            target,
            p,
            f,
            env_c.amp_rad,
            env_c.offsets_rad,
            tuple(env_c.lag_bounds_rad),
        )
    return out


def switching_transient(
    run_dir: str | Path, targets_N=(1.8, 3.0, 2.4), hold_s: float = 6.0, tolerance: float = 0.05
) -> dict:
    """Closed loop, one decision per tail beat, F_d stepped through ``targets_N``.

    Returns per-physics-step ``time_s``, ``force_N`` (|F|), ``cycle_force_N`` (the running
    one-cycle mean, i.e. F_a), ``target_N``; per-decision ``decision_time_s``, ``psi_rad``
    and measured ``lags_rad``; and per switch the ``settle_s``: time from the switch until
    F_a enters +-tolerance of F_d and stays there until the next switch.
    """
    config, actor, _ = load_run(run_dir)
    c = config.env
    cycle_s = 1.0 / c.freq_hz
    n_dec = int(round(hold_s / cycle_s))
    env = ThrustEnv(
        c.with_(
            n_envs=1, episode_steps=10**6, control_timestep_s=cycle_s, log_joint_cmd=True, retarget_each_step=False
        ),
        seed=config.seed,
    )
    env.fixed_targets = np.array([targets_N[0]])
    env.fixed_initial_lags = np.zeros((1, c.n_lags))
    td = env.reset()
    steps = env.substeps
    forces, tgt, psis, lags, tdec, cmds = [], [], [], [], [], []
    t = 0.0
    for fd in targets_N:
        env.set_target(fd)
        td["observation"] = torch.as_tensor(env._observation(env.measured()[1]), dtype=torch.float32)
        for _ in range(n_dec):
            a = deterministic_action(actor, td)
            td["action"] = a
            nxt = env.step(td)["next"]
            F = env._hF[0, -steps:]
            forces.append(np.sqrt((F**2).sum(-1)))
            cmds.append(nxt["joint_cmd_rad"][0].numpy())
            tgt.append(np.full(steps, fd))
            lo, hi = env.action_bounds()
            psis.append(np.clip(a[0].double().numpy(), lo, hi)[: c.n_lags].tolist())
            lags.append(nxt["lags_rad"][0].numpy().tolist())
            tdec.append(t)
            t += steps * env.dt_s
            td = nxt
    force = np.concatenate(forces)
    target = np.concatenate(tgt)
    time_s = env.dt_s * (np.arange(len(force)) + 1)
    L = env.cycle_steps
    cs = np.cumsum(np.r_[0.0, force])
    cyc = np.full(len(force), np.nan)
    cyc[L - 1 :] = (cs[L:] - cs[:-L]) / L
    settle = []
    for k, fd in enumerate(targets_N):
        t0, t1 = k * hold_s, (k + 1) * hold_s
        m = (time_s > t0) & (time_s <= t1)
        ok = np.abs(cyc[m] - fd) <= tolerance * abs(fd)
        bad = np.flatnonzero(~ok)
        if ok.all():
            s = 0.0
        elif len(bad) and bad[-1] + 1 < ok.size:
            s = float(time_s[m][bad[-1] + 1] - t0)
        else:
            s = float("nan")
        settle.append({"target_N": float(fd), "switch_s": t0, "settle_s": s, "final_cycle_force_N": float(cyc[m][-1])})
    return {
        "time_s": time_s,
        "force_N": force,
        "cycle_force_N": cyc,
        "target_N": target,
        "decision_time_s": np.array(tdec),
        "psi_rad": np.array(psis),
        "lags_rad": np.array(lags),
        "joint_cmd_rad": np.concatenate(cmds),
        "switches": settle,
        "tolerance": tolerance,
    }

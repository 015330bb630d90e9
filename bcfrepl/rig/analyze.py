"""Trial logs -> the paper's hardware numbers (Sec. 5.2, 6; Fig. 6c, 7, 8, 9; Table 1).

Works on any trial log, simulated or recorded, through :mod:`bcfrepl.logs` only.

The motion capture tracks the *head* (markers on the head, Sec. 4.2). The body's midline
comes from the head pose and the joint angles the servos report, by forward kinematics
along the body plan of the parameter set (head half-length, joint spacing, last link and
fin): :func:`midline_from_log` returns a :class:`bcfrepl.analysis.kinematics.Midline`,
the currency the simulation and the video tracker also produce, so
:mod:`bcfrepl.analysis` computes fin-track wavelength, tail-beat frequency and amplitude
the same way for all three. Speed, yaw rate and CoT use the mocap head pose and the power
sensor, as on the rig.
"""

from __future__ import annotations

import numpy as np

from ..analysis import energetics as en
from ..analysis import kinematics as kin
from ..logs import TrialLog, read_log
from ..model import midline_arclength_m
from ..params import UNCALIBRATED, RobotParams, check_named_set
from .devices import quat_xyzw_to_yaw


def log_params(log: TrialLog, named: RobotParams | None = None) -> RobotParams:
    """The parameter set recorded in the log (its values over the uncalibrated set's, so a field
    added since the log was written takes its default).

    ``named``: a set given by name (``bcfrepl rig analyze --params``): refused with both digests
    (``ValueError``) when the log records another robot; a log that records no set needs it."""
    md = log.metadata.get("trial", {})
    d = md.get("params")
    if not isinstance(d, dict):
        if named is None:
            raise ValueError(
                f"{log.path.name} records no parameter set: give --params NAME (the set of the trial's twin)"
            )
        return named
    known = {k: v for k, v in d.items() if hasattr(UNCALIBRATED, k)}
    stored = UNCALIBRATED.replace(**known)
    if named is not None:
        check_named_set(stored, named, f"trial log {log.path.name}", md.get("params_digest"))
    return stored


def joint_angles(j: dict, servo_feedback: str = "measured") -> tuple[str, str]:
    """Which joint angles a log's ``/servo/joints`` holds: (field, what it is). Servos with no
    read-back (PWM servos on a PCA9685, ``servo_feedback`` 'commanded' in the log's control
    metadata) log only what was commanded; the kinematics then follow the commanded goal, and the
    analysis says so."""
    if "measured_rad" in j and servo_feedback == "measured":
        return "measured_rad", "measured (read back from the servos)"
    if "measured_rad" in j:  # a log that filed the goal of PWM servos under measured_rad
        return "measured_rad", "commanded only: the servos report nothing back (PWM); its measured_rad is the goal sent"
    if "goal_rad" in j:
        return "goal_rad", "commanded only: the servos report nothing back (PWM); kinematics from the goal sent"
    return "command_rad", "commanded only: no angle read back or goal logged; kinematics from the command"


def servo_feedback(log: TrialLog) -> str:
    """'measured' (the servos report their angles) or 'commanded' (PWM: nothing comes back)."""
    return str((log.metadata.get("control") or {}).get("servo_feedback") or "measured")


def start_s(log: TrialLog) -> float:
    return float(log.metadata.get("start", {}).get("start_s", 0.0))


def body_points_xy_m(head_xy_m: np.ndarray, yaw_rad: np.ndarray, joints_rad: np.ndarray, p: RobotParams) -> np.ndarray:
    """Forward kinematics: nose, joints 1..N, fin tip, (T, N + 2, 2), from the head centre,
    its yaw and the joint angles (the model's body plan, bcfrepl.model)."""
    e = lambda th: np.stack([np.cos(th), np.sin(th)], -1)  # noqa: E731
    a = p.head_semi_axes_m[0]
    pts = [head_xy_m + a * e(yaw_rad), head_xy_m - a * e(yaw_rad)]
    th = yaw_rad.copy()
    lengths = [p.joint_spacing_m] * (p.n_joints - 1) + [p.last_link_length_m + p.fin_chord_m]
    for i in range(p.n_joints):
        th = th + joints_rad[:, i]
        pts.append(pts[-1] - lengths[i] * e(th))
    return np.stack(pts, axis=1)


def midline_from_log(
    log: TrialLog,
    params: RobotParams | None = None,
    t_from_s: float = -np.inf,
    t_to_s: float = np.inf,
    smooth_s: float = 0.11,
) -> kin.Midline:
    """The body's midline at the mocap frames (trial clock), from head pose + servo angles.

    ``smooth_s``: a Savitzky-Golay filter (order 2, zero phase) over that window smooths
    head pose and angles first, as mocap pipelines do: raw, the mocap noise and the servos'
    0.3 deg steps add zero crossings that double the tail-beat count (measured). It
    attenuates a 1.6 Hz tail beat by < 1 %. On the mount the head is held: its position is
    the mean of the frames (mocap noise would otherwise set the path direction).
    """
    p = params or log_params(log)
    m = log.arrays("/mocap/head")
    j = log.arrays("/servo/joints")
    t = m["time_s"]
    sel = (t > t_from_s) & (t <= t_to_s) & (t >= j["time_s"][0]) & (t <= j["time_s"][-1])
    t = t[sel]
    xy = np.stack([m["pose.position.x"][sel], m["pose.position.y"][sel]], -1)
    q = np.stack([m[f"pose.orientation.{c}"][sel] for c in "xyzw"], -1)
    yaw = np.unwrap(quat_xyzw_to_yaw(q))
    key, _ = joint_angles(j, servo_feedback(log))
    ang = np.stack([np.interp(t, j["time_s"], j[key][:, i]) for i in range(p.n_joints)], -1)
    if len(t) > 3 and smooth_s > 0:
        from scipy.signal import savgol_filter

        dt = float(np.median(np.diff(t)))
        win = int(round(smooth_s / dt)) | 1
        if win >= 5 and win < len(t):
            xy, yaw, ang = (savgol_filter(x, win, 2, axis=0) for x in (xy, yaw, ang))
    if "/mount/force" in log.topics:
        xy = np.broadcast_to(xy.mean(axis=0), xy.shape).copy()
    pts = body_points_xy_m(xy, yaw, ang, p)
    return kin.Midline(t, pts, np.array(midline_arclength_m(p)), xy)


def summarize(log_or_path, window_cycles: int | None = None, params: RobotParams | None = None) -> dict:
    """The trial's numbers: mount forces (thrust), or speed / yaw rate / wavelengths / CoT, on
    the parameter set the log records (``params``: see :func:`log_params`).

    Analysed window: the last ``window_cycles`` whole tail beats (default: all but the
    first two, which the CPG's amplitude ramp and the start from rest take; at least the last one).
    """
    log = read_log(log_or_path) if not isinstance(log_or_path, TrialLog) else log_or_path
    md = log.metadata.get("trial", {})
    p = log_params(log, params)
    f = float(md.get("freq_hz", 1.0))
    T = 1.0 / f
    t0 = start_s(log)
    t_end = t0 + float(log.metadata.get("end", {}).get("duration_s", md.get("spec", {}).get("seconds", 0.0)))
    ncyc = int(np.floor((t_end - t0) / T + 1e-6))
    nwin = max(min(ncyc, 1), ncyc - 2) if window_cycles is None else min(window_cycles, ncyc)
    if nwin < 1:
        raise ValueError(f"{log.path.name}: trial too short ({t_end - t0:.2f} s) for a whole analysed cycle")
    lo = t_end - nwin * T
    out = {
        "file": log.path.name,
        "kind": md.get("kind"),
        "backend": md.get("backend"),
        "gait": (md.get("gait") or {}).get("name"),
        "freq_hz": f,
        "window_s": [lo, t_end],
        "cycles": nwin,
        "complete": log.complete,
    }
    if "/servo/joints" in log.topics:
        out["servo_angles"] = joint_angles(log.arrays("/servo/joints"), servo_feedback(log))[1]
    if "/mount/force" in log.topics:
        a = log.arrays("/mount/force")
        s = (a["time_s"] > lo) & (a["time_s"] <= t_end)
        Fx, Fy = a["force_N.x"][s], a["force_N.y"][s]
        out["mean_force_N"] = float(np.sqrt(Fx**2 + Fy**2).mean())  # F_a (eq. 10b) / F_c (Sec. 5.2)
        out["mean_thrust_N"] = float(Fx.mean())
        out["mean_lateral_N"] = float(Fy.mean())
    if "/power" in log.topics:
        a = log.arrays("/power")
        s = (a["time_s"] > lo) & (a["time_s"] <= t_end)
        out["power_W"] = float(a["power_W"][s].mean())
    if "/mocap/head" in log.topics and "/servo/joints" in log.topics:
        ml = midline_from_log(log, p, lo, t_end)
        out["tail_beat_hz"] = kin.tail_beat_frequency(ml)
        out["amplitude_cm"] = kin.tail_beat_amplitude_cm(ml)
        if "/mount/force" in log.topics:
            out["body_wavelength_mount_cm"] = kin.body_wavelength(ml, f)["wavelength_cm"]
        else:
            # heading from the mocap yaw (the head's axis): nose minus joint 1
            v = ml.points_xy_m[:, 0] - ml.points_xy_m[:, 1]
            hd = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
            out["speed_cm_s"] = kin.forward_speed_cm_s(ml.head_xy_m, hd, ml.time_s)
            out["yaw_rate_deg_s"] = kin.yaw_rate_deg_s(hd, ml.time_s)
            tw = kin.track_wavelength(ml)
            out["track_wavelength_cm"] = tw["mean_cm"]
            out["body_wavelength_cm"] = kin.body_wavelength(ml, f)["wavelength_cm"]
            if "power_W" in out:
                out["cot_J_per_m"] = en.cost_of_transport_J_per_m(out["power_W"], out["speed_cm_s"])
                out["cotu_J_per_rad"] = en.cost_of_turning_J_per_rad(out["power_W"], out["yaw_rate_deg_s"])
    return out


def force_series(log: TrialLog, seconds: float | None = None) -> dict:
    """Mount force over the trial (time from the start to the stop, not the safe-pose ramp),
    for Fig. 4 / 6c / 7 style plots."""
    a = log.arrays("/mount/force")
    t = a["time_s"] - start_s(log)
    s = (t >= 0) & (t <= float(log.metadata.get("end", {}).get("duration_s", np.inf)) + 1e-9)
    if seconds is not None:
        s &= t <= seconds
    Fx, Fy = a["force_N.x"][s], a["force_N.y"][s]
    return {"time_s": t[s], "Fx_N": Fx, "Fy_N": Fy, "F_N": np.sqrt(Fx**2 + Fy**2)}

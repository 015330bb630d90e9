"""Input power, cost of transport and cost of turning (paper Sec. 6, eq. 11 - 12, Table 1).

The paper's CoT is P_in / v with P_in the robot's electrical power draw. Its Table 1 reads
"x10^2 J/m" while Sec. 6.1 speaks of "0.67 J/m"; read as 67 - 129 J/m it implies 15 - 35 W
in every cell, consistent with CoTu x omega (FACTS.md), i.e. a draw set by the electronics
and the servos' losses, 100 - 1000 x the hydrodynamic power. Our P_in is therefore an
explicit *electrical model*, declared in the parameter set (``bcfrepl.params``):

    P_in = P_electronics + sum_i [ V I_idle + (tau_i / k_t)^2 R + |tau_i omega_i| / eta ]

(electronics at constant draw; per servo: quiescent draw, copper loss of the motor current
that the output torque needs, and the mechanical power through a gearbox of efficiency eta;
negative work is not recovered). ``table1_readings`` reports the paper's value both ways.
"""

from __future__ import annotations

import numpy as np

from ..params import RobotParams


def mechanical_power_W(torque_Nm: np.ndarray, joint_vel_rad_s: np.ndarray) -> np.ndarray:
    """sum_i |tau_i omega_i| over the last axis."""
    return np.abs(torque_Nm * joint_vel_rad_s).sum(axis=-1)


def constant_power_W(p: RobotParams) -> float:
    """The part of :func:`input_power_W` that does not depend on the motion (W): the electronics and
    every servo's idle draw."""
    return p.electronics_power_W + p.n_joints * p.servo_supply_V * p.servo_idle_current_A


def input_power_W(torque_Nm: np.ndarray, joint_vel_rad_s: np.ndarray, p: RobotParams) -> np.ndarray:
    """Electrical input power of the robot at each sample (W); inputs (..., N)."""
    current = np.abs(torque_Nm) / p.servo_torque_constant_Nm_per_A
    per_servo = (
        p.servo_supply_V * p.servo_idle_current_A
        + current**2 * p.servo_winding_resistance_ohm
        + np.abs(torque_Nm * joint_vel_rad_s) / p.servo_gear_efficiency
    )
    return p.electronics_power_W + per_servo.sum(axis=-1)


def cost_of_transport_J_per_m(power_W: float, speed_cm_s: float) -> float:
    """Eq. 11: CoT = P_in / v (J/m); inf when the robot does not move."""
    v = abs(speed_cm_s) / 100.0
    return float(power_W / v) if v > 1e-9 else float("inf")


def cost_of_turning_J_per_rad(power_W: float, yaw_rate_deg_s: float) -> float:
    """Eq. 12: CoTu = P_in / omega (J/rad)."""
    w = abs(np.radians(yaw_rate_deg_s))
    return float(power_W / w) if w > 1e-9 else float("inf")


def table1_readings(value: float) -> dict:
    """Both readings of a Table 1 entry: the label's (x10^2) and the text's (x1)."""
    return {"as_labelled_x100": value * 100.0, "as_in_text_x1": value}

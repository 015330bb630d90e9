"""The BCFbot as an MJCF model generated from a parameter set (paper Sec. 3.4, 4.1, Fig. 2).

One function, :func:`make_mjcf`, writes the XML; :func:`make_model` compiles it. Two
mounts share one body plan:

``thrust``  the head held on a simulated load cell (Sec. 3.4: translation locked). The
            load cell is a pair of stiff position actuators on slide joints ``root_x`` /
            ``root_y``; the force the robot exerts on the mount is minus their force,
            read by ``actuatorfrc`` sensors at every physics step (a MuJoCo ``force``
            sensor on a welded head misses the tail's fluid forces: FACTS.md). Yaw is
            held (no hinge) or free (``mount_yaw``).
``swim``    free planar swimming: ``root_x``, ``root_y``, ``root_yaw`` free.

Body plan, head first along +x: ellipsoid head, then ``n_joints`` yaw joints
``joint1..`` spaced ``joint_spacing_m`` apart, rectangular links between them, a thin
box fin behind the last link. Joints are drawn as cylinders (visual only, as in the
paper's model). Planar: no z, roll or pitch freedom; the robot is neutrally buoyant,
so gravity is switched off. Contacts are off (nothing touches).

Actuators: the ``n_joints`` servos come first, so ``ctrl[:n_joints]`` are the joint
commands alpha_i of eq. 9e; in the thrust mount the two load-cell actuators follow
with set point 0.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco

from .params import RobotParams

MOUNTS = ("thrust", "swim")


def _fmt(*xs: float) -> str:
    return " ".join(f"{x:.9g}" for x in xs)


def midline_site_names(params: RobotParams) -> list[str]:
    """Sites along the body, head to tail: nose, joint1..N, fin tip (the midline's points)."""
    return ["nose"] + [f"j{i + 1}" for i in range(params.n_joints)] + ["fin_tip"]


def midline_arclength_m(params: RobotParams) -> list[float]:
    """Distance of each midline site from the nose along the straight body at rest."""
    a = params.head_semi_axes_m[0]
    s = [0.0, 2 * a]
    for _ in range(params.n_joints - 1):
        s.append(s[-1] + params.joint_spacing_m)
    s.append(s[-1] + params.last_link_length_m + params.fin_chord_m)
    return s


def make_mjcf(params: RobotParams, mount: str = "thrust") -> str:
    """MJCF XML of the BCFbot for ``mount`` ('thrust' or 'swim')."""
    p = params
    if mount not in MOUNTS:
        raise ValueError(f"mount must be one of {MOUNTS}, got {mount!r}")
    a, b, c = p.head_semi_axes_m
    n = p.n_joints
    L, w, h = p.joint_spacing_m, p.link_width_m, p.link_height_m
    rng = p.joint_range_rad
    fin_coef = list(p.fin_fluidcoef)
    if p.foil_lift_coef > 0:  # the foil term (bcfrepl.fluid) replaces the fin's quasi-steady Kutta lift
        fin_coef[3] = 0.0
    hc, lc, fc = (_fmt(*p.head_fluidcoef), _fmt(*p.link_fluidcoef), _fmt(*fin_coef))

    root = ['<joint name="root_x" type="slide" axis="1 0 0"/>', '<joint name="root_y" type="slide" axis="0 1 0"/>']
    if mount == "swim" or p.mount_yaw == "free":
        root.append('<joint name="root_yaw" type="hinge" axis="0 0 1"/>')

    # the servo's torque-speed line: its back-EMF as damping on each servo joint (implicit in the integrator)
    b_emf = p.servo_back_emf_damping_Nms_per_rad
    servo_damping = f' damping="{p.joint_damping_Nms_per_rad + b_emf:.9g}"' if b_emf > 0 else ""
    # links, nested from the tail inwards
    lengths = [L] * (n - 1) + [p.last_link_length_m]
    fin = (
        f'<geom name="fin" type="box" pos="{_fmt(-lengths[-1] - p.fin_chord_m / 2, 0, 0)}" '
        f'size="{_fmt(p.fin_chord_m / 2, p.fin_thickness_m / 2, p.fin_span_m / 2)}" '
        f'density="{p.fin_density_kg_m3:.9g}" fluidcoef="{fc}" rgba="0.15 0.15 0.15 1"/>\n'
        f'<site name="fin_tip" pos="{_fmt(-lengths[-1] - p.fin_chord_m, 0, 0)}" size="0.004"/>'
    )
    inner = fin
    for i in reversed(range(n)):
        li = lengths[i]
        pos = _fmt(-a, 0, 0) if i == 0 else _fmt(-lengths[i - 1], 0, 0)
        inner = f"""<body name="link{i + 1}" pos="{pos}">
  <joint name="joint{i + 1}" type="hinge" axis="0 0 1" range="{_fmt(-rng, rng)}"{servo_damping}/>
  <site name="j{i + 1}" size="0.004"/>
  <geom name="joint{i + 1}_cyl" type="cylinder" size="{_fmt(w * 0.6, h * 0.55)}" contype="0" conaffinity="0"
        mass="0" fluidshape="none" group="1" rgba="0.8 0.8 0.85 1"/>
  <geom name="link{i + 1}" type="box" pos="{_fmt(-li / 2, 0, 0)}" size="{_fmt(li / 2, w / 2, h / 2)}"
        density="{p.body_density_kg_m3:.9g}" fluidcoef="{lc}" rgba="0.95 0.55 0.1 1"/>
  {inner}
</body>"""

    head_mass = p.head_mass_kg
    head_inertial = ""
    if p.head_yaw_inertia_kg_m2 > 0:  # declared yaw inertia; roll/pitch are frozen in the planar model,
        izz = p.head_yaw_inertia_kg_m2  # so theirs only need to keep the inertia physical (A + B >= C)
        ixx, iyy = max(head_mass * (b * b + c * c) / 5, izz), max(head_mass * (a * a + c * c) / 5, izz)
        head_inertial = f'<inertial pos="0 0 0" mass="{head_mass:.9g}" diaginertia="{_fmt(ixx, iyy, izz)}"/>'

    if p.servo_deadband_rad > 0:  # the dead band needs the actuator plugin bcfrepl.servo (fluid/ebt_plugin.c)
        if p.servo_kv_Nms_per_rad != 0:
            raise ValueError(
                "servo_deadband_rad > 0 models the servo without a velocity gain: set servo_kv_Nms_per_rad 0"
            )
        actuators = [
            f'<plugin name="servo{i + 1}" plugin="bcfrepl.servo" joint="joint{i + 1}" ctrlrange="{_fmt(-rng, rng)}" '
            f'forcerange="{_fmt(-p.servo_torque_limit_Nm, p.servo_torque_limit_Nm)}">'
            f'<config key="kp" value="{p.servo_kp_Nm_per_rad:.12g}"/>'
            f'<config key="stall" value="{p.servo_torque_limit_Nm:.12g}"/>'
            f'<config key="deadband" value="{p.servo_deadband_rad:.12g}"/></plugin>'
            for i in range(n)
        ]
    else:
        actuators = [
            f'<position name="servo{i + 1}" joint="joint{i + 1}" kp="{p.servo_kp_Nm_per_rad:.9g}" '
            f'kv="{p.servo_kv_Nms_per_rad:.9g}" ctrlrange="{_fmt(-rng, rng)}" '
            f'forcerange="{_fmt(-p.servo_torque_limit_Nm, p.servo_torque_limit_Nm)}"/>'
            for i in range(n)
        ]
    sensors = []
    if mount == "thrust":
        for ax in "xy":
            actuators.append(
                f'<position name="loadcell_{ax}" joint="root_{ax}" '
                f'kp="{p.mount_stiffness_N_per_m:.9g}" kv="{p.mount_damping_Ns_per_m:.9g}"/>'
            )
            sensors.append(f'<actuatorfrc name="loadcell_{ax}" actuator="loadcell_{ax}"/>')
    sensors += [f'<jointpos name="q{i + 1}" joint="joint{i + 1}"/>' for i in range(n)]
    sensors += [f'<jointvel name="qd{i + 1}" joint="joint{i + 1}"/>' for i in range(n)]
    sensors += [f'<actuatorfrc name="tau{i + 1}" actuator="servo{i + 1}"/>' for i in range(n)]
    sensors += [f'<framepos name="pos_{s}" objtype="site" objname="{s}"/>' for s in midline_site_names(p)]
    sensors.append('<framepos name="pos_head" objtype="site" objname="head"/>')
    sensors.append('<framexaxis name="head_xaxis" objtype="site" objname="head"/>')
    # the ellipsoid model (quasisteady, ebt) is per geom; without fluidshape MuJoCo applies its
    # inertia-box model to each body instead (fluid_model 'inertia')
    geom_fluidshape = "" if p.fluid_model == "inertia" else ' fluidshape="ellipsoid"'
    nl = "\n    "
    xml = f"""<mujoco model="bcfbot_{mount}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{p.timestep_s:.9g}" integrator="{p.integrator}" gravity="0 0 0"
          density="{p.fluid_density_kg_m3:.9g}" viscosity="{p.fluid_viscosity_Pa_s:.9g}">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0"{geom_fluidshape}/>
    <joint armature="{p.joint_armature_kg_m2:.9g}" damping="{p.joint_damping_Nms_per_rad:.9g}"/>
  </default>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="water" type="2d" builtin="checker" rgb1="0.12 0.35 0.55" rgb2="0.14 0.38 0.58"
             width="512" height="512"/>
    <material name="water" texture="water" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="pool_floor" type="plane" size="3 3 0.01" pos="0 0 -0.15" material="water" fluidshape="none"/>
    <camera name="top" pos="-0.15 0 1.0" xyaxes="1 0 0 0 1 0" fovy="35"/>
    <camera name="top_track" mode="trackcom" pos="-0.15 0 1.0" xyaxes="1 0 0 0 1 0" fovy="35"/>
    <body name="head" pos="0 0 0">
      {nl.join(root + ([head_inertial] if head_inertial else []))}
      <geom name="head" type="ellipsoid" size="{_fmt(a, b, c)}" mass="{head_mass:.9g}" fluidcoef="{hc}"
            rgba="0.9 0.9 0.9 1"/>
      <site name="head" size="0.005"/>
      <site name="nose" pos="{_fmt(a, 0, 0)}" size="0.004"/>
      {inner}
    </body>
  </worldbody>
  <actuator>
    {nl.join(actuators)}
  </actuator>
  <sensor>
    {nl.join(sensors)}
  </sensor>
</mujoco>
"""
    from .fluid.ebt import needs_plugin

    if needs_plugin(p):  # reactive forces, surface, foil: bcfrepl.fluid's passive plugin patches the model
        from .fluid import patch_mjcf

        xml = patch_mjcf(xml, p, mount)
    if p.servo_deadband_rad > 0:  # MJCF lists every plugin it uses under <extension>
        from .fluid import load_plugin

        load_plugin()
        ext = '  <extension>\n    <plugin plugin="bcfrepl.servo"/>\n  </extension>\n'
        head, sep, rest = xml.partition("  <default>")
        xml = head + ext + sep + rest
    return xml


@lru_cache(maxsize=64)
def _compile(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


def make_model(params: RobotParams, mount: str = "thrust") -> mujoco.MjModel:
    """Compiled MjModel (cached by XML; a fresh copy is returned so callers may edit it)."""
    import copy

    return copy.copy(_compile(make_mjcf(params, mount)))

"""The Evarobot's URDF (robot_description): frames for viewers, masses from the model's parameters.

Frames (REP 103/105): `base_link` on the floor under the axle centre P, x forward, z up (the odometry's
pose is that frame's in `odom`); `left_wheel_link` and `right_wheel_link` on the axle at +-L/2, turning
about their y axis with the joints of joint_states; a fixed `caster_link`; a fixed `payload_link` at the
payload's centre of mass. Masses, the robot's inertia about its centre of mass and the wheel geometry are
the parameters' (Table II); the body's box, the caster and the payload's box are for display only.
"""

from __future__ import annotations

import math

from evarobot_lowlevel.model.params import PayloadParams, RobotParams

LEFT_WHEEL_LINK, RIGHT_WHEEL_LINK = 'left_wheel_link', 'right_wheel_link'
CASTER_LINK, PAYLOAD_LINK = 'caster_link', 'payload_link'
WHEEL_WIDTH_M = 0.03  # display
BODY_SIZE_M = (0.40, 0.26, 0.15)  # display: length, width, height of the body's box
CASTER_RADIUS_M = 0.03  # display
CASTER_X_M = -0.20  # display: behind the axle
PAYLOAD_BOX_M = 0.15  # display: side of the payload's cube
PAYLOAD_HEIGHT_M = 0.10  # display: payload centre above the body's top


def _f(value: float) -> str:
    return f'{value:.9g}'


def _inertial(mass_kg: float, x_m: float, z_m: float, izz_kg_m2: float) -> str:
    """An <inertial> whose ixx and iyy are izz's (the planar model knows only izz)."""
    i = _f(max(izz_kg_m2, 1e-9))
    return (f'    <inertial>\n      <origin xyz="{_f(x_m)} 0 {_f(z_m)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass_kg)}"/>\n'
            f'      <inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/>\n    </inertial>\n')


def _box(size: tuple[float, float, float], x_m: float, z_m: float) -> str:
    return (f'    <visual>\n      <origin xyz="{_f(x_m)} 0 {_f(z_m)}" rpy="0 0 0"/>\n'
            f'      <geometry><box size="{" ".join(_f(s) for s in size)}"/></geometry>\n    </visual>\n')


def _wheel(name: str, joint: str, y_m: float, radius_m: float) -> str:
    """A wheel link and its continuous joint about y, on the axle at height r."""
    return (f'  <link name="{name}">\n    <visual>\n      <origin xyz="0 0 0" rpy="{_f(math.pi / 2)} 0 0"/>\n'
            f'      <geometry><cylinder radius="{_f(radius_m)}" length="{_f(WHEEL_WIDTH_M)}"/></geometry>\n'
            f'    </visual>\n  </link>\n'
            f'  <joint name="{joint}" type="continuous">\n    <parent link="base_link"/>\n'
            f'    <child link="{name}"/>\n    <origin xyz="0 {_f(y_m)} {_f(radius_m)}" rpy="0 0 0"/>\n'
            f'    <axis xyz="0 1 0"/>\n  </joint>\n')


def robot_urdf(robot: RobotParams | None = None, payload: PayloadParams | None = None,
               joint_names: tuple[str, str] = ('left_wheel_joint', 'right_wheel_joint')) -> str:
    """The URDF of the robot with `payload` (defaults: Table II, no payload); joints named as joint_states'."""
    robot = robot or RobotParams()
    payload = payload or PayloadParams()
    r, half = robot.wheel_radius_m, 0.5 * robot.wheel_separation_m
    height = BODY_SIZE_M[2]
    body_z = r + 0.5 * height - 0.05
    payload_z = body_z + 0.5 * height + PAYLOAD_HEIGHT_M
    parts = [
        '<?xml version="1.0"?>\n',
        '<robot name="evarobot">\n',
        '  <link name="base_link">\n',
        _inertial(robot.mass_kg, robot.com_x_m, body_z, robot.inertia_kg_m2),
        _box(BODY_SIZE_M, 0.0, body_z),
        '  </link>\n',
        _wheel(LEFT_WHEEL_LINK, joint_names[0], half, r),
        _wheel(RIGHT_WHEEL_LINK, joint_names[1], -half, r),
        f'  <link name="{CASTER_LINK}">\n    <visual>\n'
        f'      <geometry><sphere radius="{_f(CASTER_RADIUS_M)}"/></geometry>\n    </visual>\n  </link>\n',
        f'  <joint name="caster_joint" type="fixed">\n    <parent link="base_link"/>\n'
        f'    <child link="{CASTER_LINK}"/>\n'
        f'    <origin xyz="{_f(CASTER_X_M)} 0 {_f(CASTER_RADIUS_M)}" rpy="0 0 0"/>\n  </joint>\n',
        f'  <link name="{PAYLOAD_LINK}">\n',
        _inertial(payload.mass_kg, 0.0, 0.0, payload.inertia_kg_m2) if payload.mass_kg > 0 else '',
        _box((PAYLOAD_BOX_M,) * 3, 0.0, 0.0),
        '  </link>\n',
        f'  <joint name="payload_joint" type="fixed">\n    <parent link="base_link"/>\n'
        f'    <child link="{PAYLOAD_LINK}"/>\n'
        f'    <origin xyz="{_f(payload.com_x_m)} 0 {_f(payload_z)}" rpy="0 0 0"/>\n  </joint>\n',
        '</robot>\n',
    ]
    return ''.join(parts)

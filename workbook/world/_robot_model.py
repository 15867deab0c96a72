"""The PR2 model of this workbook: its kinematics as data, and the URDF made from them.

`data/pr2.urdf` is generated from the tables below (`python -m
workbook.world` writes it; a test checks the committed file is current).
The joint chain follows the original exercise's PR2 (see the reference
figures): a continuous base turn, the torso lift, two 7-joint arms with their
origins, axes and limits, a head, the RGB-D camera fixed to the torso, and a two-finger
parallel gripper on each arm. All geometry is plain boxes and cylinders, for
the visuals and for the collisions.

Units: metres, radians, kilograms; `s` is +1 for the left arm, -1 for the right.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ._catalogue import DATA_DIR
from ..base import atomic_write_text

URDF_PATH = DATA_DIR / "pr2.urdf"
ARMS = ("left", "right")
ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow_flex",
              "forearm_roll", "wrist_flex", "wrist_roll")
BASE_JOINT = "world_joint"
TORSO_JOINT = "torso_lift_joint"
TORSO_LIMITS = (0.01, 0.2)
FINGER_TRAVEL = 0.05          # each finger closes by up to this much, metres
FINGER_OFFSET = 0.06          # each finger's origin from the gripper's centre line, open
FINGER_PAD = (0.05, 0.01, 0.025)   # length (along the approach), thickness, height
PALM_BOX = (0.05, 0.12, 0.04)      # the gripper link's box: along the approach, closing, up
TOOL_OFFSET = 0.075           # tool centre point from gripper_link: the middle of the pads
CAMERA_MOUNT = (0.065, 0.0, 0.4)
CAMERA_PITCH = 0.75
GREY = (0.35, 0.36, 0.40, 1.0)
LIGHT = (0.75, 0.76, 0.78, 1.0)
DARK = (0.15, 0.15, 0.17, 1.0)


@dataclass(frozen=True)
class ArmJoint:
    name: str
    origin: tuple             # from the parent link, metres
    axis: tuple
    lower: float | None       # None: continuous
    upper: float | None
    velocity: float           # rad/s
    effort: float             # N m


def arm_joints(side: str) -> list:
    """The seven joints of one arm, shoulder to wrist, as the reference gives them."""
    s = 1.0 if side == "left" else -1.0
    q = math.pi / 4
    return [
        ArmJoint("shoulder_pan", (0.0, s * 0.188, 0.0), (0, 0, 1), s * q - 1.5, s * q + 1.5, 2.0, 80.0),
        ArmJoint("shoulder_lift", (0.1, 0.0, 0.0), (0, 1, 0), -0.5236, 1.3963, 2.0, 80.0),
        ArmJoint("upper_arm_roll", (0.0, 0.0, 0.0), (1, 0, 0), s * 1.55 - 2.35, s * 1.55 + 2.35, 3.0, 60.0),
        ArmJoint("elbow_flex", (0.4, 0.0, 0.0), (0, 1, 0), -2.3213, 0.0, 3.0, 50.0),
        ArmJoint("forearm_roll", (0.0, 0.0, 0.0), (1, 0, 0), None, None, 3.0, 30.0),
        ArmJoint("wrist_flex", (0.321, 0.0, 0.0), (0, 1, 0), -2.18, 0.0, 3.0, 20.0),
        ArmJoint("wrist_roll", (0.0, 0.0, 0.0), (1, 0, 0), None, None, 3.0, 20.0),
    ]


# Link geometry: (shape, size, centre, colour, mass); boxes sized (x, y, z),
# cylinders (radius, length) along the axis the name gives. The real PR2's
# arms are counterbalanced by springs; here the arm links are light (a few
# kilograms in all) and the motors strong enough to hold them against gravity
# under position control.
_ARM_LINKS = {
    "shoulder_pan": ("cylinder_z", (0.07, 0.22), (0.0, 0.0, -0.02), GREY, 2.0),
    "shoulder_lift": ("box", (0.12, 0.1, 0.1), (0.0, 0.0, 0.0), LIGHT, 1.0),
    "upper_arm_roll": ("box", (0.34, 0.09, 0.09), (0.2, 0.0, 0.0), GREY, 1.5),
    "elbow_flex": ("cylinder_y", (0.05, 0.1), (0.0, 0.0, 0.0), LIGHT, 0.3),
    "forearm_roll": ("box", (0.26, 0.08, 0.07), (0.16, 0.0, 0.0), GREY, 0.8),
    "wrist_flex": ("cylinder_y", (0.035, 0.07), (0.0, 0.0, 0.0), LIGHT, 0.2),
    "wrist_roll": ("cylinder_x", (0.035, 0.04), (0.03, 0.0, 0.0), DARK, 0.1),
}


def _inertia(shape, size, mass):
    if shape == "box":
        x, y, z = size
        return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)
    r, h = size
    axial, radial = mass * r * r / 2, mass * (3 * r * r + h * h) / 12
    axis = shape[-1]
    return tuple(axial if a == axis else radial for a in "xyz")


def _geometry(shape, size):
    if shape == "box":
        return '<box size="{:g} {:g} {:g}"/>'.format(*size), (0.0, 0.0, 0.0)
    r, h = size
    rpy = {"cylinder_x": (0.0, math.pi / 2, 0.0), "cylinder_y": (math.pi / 2, 0.0, 0.0),
           "cylinder_z": (0.0, 0.0, 0.0)}[shape]
    return f'<cylinder radius="{r:g}" length="{h:g}"/>', rpy


def _fmt(v):
    return " ".join(f"{x:.6g}" for x in v)


def _link(name, parts=(), mass=None, collide=True):
    """A link made of `parts`: a list of (shape, size, centre, colour); the
    inertia is that of the first part carrying all of `mass`."""
    out = [f'  <link name="{name}">']
    if parts:
        shape, size, centre, _ = parts[0]
        m = mass if mass is not None else 0.1
        ixx, iyy, izz = _inertia(shape, size, m)
        out.append(f'    <inertial><origin xyz="{_fmt(centre)}"/><mass value="{m:g}"/>'
                   f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>')
        for shape, size, centre, colour in parts:
            geom, rpy = _geometry(shape, size)
            origin = f'<origin xyz="{_fmt(centre)}" rpy="{_fmt(rpy)}"/>'
            out.append(f'    <visual>{origin}<geometry>{geom}</geometry>'
                       f'<material name="c{_fmt(colour).replace(" ", "_")}"><color rgba="{_fmt(colour)}"/></material></visual>')
            if collide:
                out.append(f'    <collision>{origin}<geometry>{geom}</geometry></collision>')
    elif mass is not None:
        out.append(f'    <inertial><mass value="{mass:g}"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>')
    out.append("  </link>")
    return "\n".join(out)


def _joint(name, kind, parent, child, origin=(0, 0, 0), rpy=(0, 0, 0), axis=None, lower=None, upper=None,
           velocity=None, effort=None, damping=None):
    out = [f'  <joint name="{name}" type="{kind}">',
           f'    <parent link="{parent}"/><child link="{child}"/>',
           f'    <origin xyz="{_fmt(origin)}" rpy="{_fmt(rpy)}"/>']
    if axis is not None:
        out.append(f'    <axis xyz="{_fmt(axis)}"/>')
    if kind in ("revolute", "prismatic", "continuous"):
        lim = f'effort="{effort:g}" velocity="{velocity:g}"'
        if lower is not None:
            lim = f'lower="{lower:.6g}" upper="{upper:.6g}" ' + lim
        out.append(f'    <limit {lim}/>')
        out.append(f'    <dynamics damping="{damping if damping is not None else 1.0:g}" friction="0"/>')
    out.append("  </joint>")
    return "\n".join(out)


def make_urdf() -> str:
    """The PR2 URDF text."""
    parts = ['<?xml version="1.0"?>',
             "<!-- Generated by workbook/world/_robot_model.py; edit that file, then run",
             "     python -m workbook.world._robot_model -->",
             '<robot name="pr2_workbook">',
             _link("world"),
             _link("base_footprint", mass=0.01),
             _joint(BASE_JOINT, "continuous", "world", "base_footprint", axis=(0, 0, 1),
                    velocity=1.0, effort=500.0, damping=5.0),
             # The base: 0.65 x 0.65 m, about 0.29 m high above the floor.
             _link("base_link", [("box", (0.65, 0.65, 0.24), (0.0, 0.0, 0.12 + 0.0), DARK)], mass=60.0),
             _joint("base_footprint_joint", "fixed", "base_footprint", "base_link", origin=(0, 0, 0.051)),
             _link("torso_column", [("box", (0.22, 0.3, 0.68), (0.0, 0.0, 0.58), GREY)], mass=10.0),
             _joint("torso_column_joint", "fixed", "base_link", "torso_column", origin=(-0.1, 0, 0)),
             _link("torso_lift_link", [("box", (0.2, 0.42, 0.12), (0.0, 0.0, -0.04), LIGHT),
                                       ("box", (0.12, 0.2, 0.32), (-0.02, 0.0, 0.2), GREY)], mass=8.0),
             _joint(TORSO_JOINT, "prismatic", "base_link", "torso_lift_link", origin=(-0.05, 0, 0.939),
                    axis=(0, 0, -1), lower=TORSO_LIMITS[0], upper=TORSO_LIMITS[1], velocity=0.013,
                    effort=10000.0, damping=100.0),
             # The head pans and tilts; the camera is fixed to the torso where the original's was.
             _link("head_pan_link", [("cylinder_z", (0.05, 0.06), (0.0, 0.0, 0.03), GREY)], mass=1.0),
             _joint("head_pan_joint", "revolute", "torso_lift_link", "head_pan_link", origin=(-0.03, 0, 0.36),
                    axis=(0, 0, 1), lower=-2.9, upper=2.9, velocity=1.0, effort=5.0),
             _link("head_tilt_link", [("box", (0.1, 0.24, 0.1), (-0.02, 0.0, 0.0), LIGHT)], mass=1.0),
             _joint("head_tilt_joint", "revolute", "head_pan_link", "head_tilt_link", origin=(0, 0, 0.08),
                    axis=(0, 1, 0), lower=-0.47, upper=1.4, velocity=1.0, effort=5.0),
             _link("camera_link", [("box", (0.03, 0.2, 0.04), (-0.015, 0.0, 0.0), DARK)], mass=0.1, collide=False),
             _joint("camera_joint", "fixed", "torso_lift_link", "camera_link", origin=CAMERA_MOUNT,
                    rpy=(0, CAMERA_PITCH, 0))]
    for side in ARMS:
        parts += _arm(side)
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def _arm(side: str) -> list:
    """The links and joints of one arm and its gripper, from the torso link."""
    parts = []
    parent = "torso_lift_link"
    for j in arm_joints(side):
        link = f"{side}_{j.name}_link"
        shape, size, centre, colour, mass = _ARM_LINKS[j.name]
        parts.append(_link(link, [(shape, size, centre, colour)], mass=mass))
        kind = "continuous" if j.lower is None else "revolute"
        parts.append(_joint(f"{side}_{j.name}_joint", kind, parent, link, origin=j.origin, axis=j.axis,
                            lower=j.lower, upper=j.upper, velocity=j.velocity, effort=j.effort, damping=0.5))
        parent = link
    palm = f"{side}_gripper_link"
    parts.append(_link(palm, [("box", PALM_BOX, (0.0, 0.0, 0.0), DARK)], mass=0.2))
    parts.append(_joint(f"{side}_gripper_joint", "fixed", parent, palm, origin=(0.075, 0, 0)))
    for finger, sign in (("left", 1.0), ("right", -1.0)):
        link = f"{side}_{finger}_finger_link"
        # The pad lies inside its joint origin: open, the inner faces are
        # 2 * (FINGER_OFFSET - thickness) = 0.1 m apart; fully closed they touch.
        parts.append(_link(link, [("box", FINGER_PAD, (0.0, -sign * FINGER_PAD[1] / 2, 0.0), LIGHT)], mass=0.05))
        parts.append(_joint(f"{side}_{finger}_finger_joint", "prismatic", palm, link,
                            origin=(0.075, sign * FINGER_OFFSET, 0),
                            axis=(0, -sign, 0), lower=0.0, upper=FINGER_TRAVEL, velocity=0.1, effort=20.0,
                            damping=1.0))
    parts.append(_link(f"{side}_tool_link", mass=0.001))
    parts.append(_joint(f"{side}_tool_joint", "fixed", palm, f"{side}_tool_link", origin=(TOOL_OFFSET, 0, 0)))
    return parts


def write_urdf(path: Path = URDF_PATH) -> Path:
    """Write the URDF (atomically) to `path`, by default `data/pr2.urdf`."""
    atomic_write_text(Path(path), make_urdf())
    return Path(path)


if __name__ == "__main__":
    print(write_urdf())

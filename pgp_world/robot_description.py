"""A UR5-with-suction-tool URDF generated from the DH table, with primitive link shapes.

Each URDF joint i+1 sits at DH frame i (origin Trans(a_i, 0, d_i) Rot_x(alpha_i) in the
previous link), so the URDF link frames are the DH frames rotated by their own joint angle,
and the `tool0` link is DH frame 6 exactly. Link shapes follow the real arm's offsets along
the joint axes (the DH table folds them into d4) so that the folded rest pose is collision
free, with masses from the UR5 data sheet.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from pgp_world.kinematics import UR5_DH, DHTable

ARM_JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARM_LINK_NAMES: tuple[str, ...] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
JOINT_LIMITS: tuple[float, ...] = (2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi)
JOINT_VELOCITY_LIMIT = np.pi
JOINT_EFFORTS: tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
TIP_OFFSET = 0.12  # suction tip beyond the flange (DH frame 6), along its z axis
CUP_RADIUS = 0.01
CUP_LENGTH = 0.02
TOOL_RADIUS = 0.02
_HALF_PI = np.pi / 2


@dataclass(frozen=True)
class Cylinder:
    """A cylinder part of a link, in the link frame (its axis is the part's local z)."""

    radius: float
    length: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _link_parts(dh: DHTable) -> dict[str, tuple[float, tuple[Cylinder, ...]]]:
    """Mass and cylinders of every link; the first cylinder also carries the inertia."""
    d1, a2, a3, d4, d5, d6 = dh.d[0], dh.a[1], dh.a[2], dh.d[3], dh.d[4], dh.d[5]
    shoulder_offset, forearm_offset = 0.13585, 0.13585 - 0.1197
    tool_length = TIP_OFFSET - CUP_LENGTH
    return {
        "base_link": (4.0, (Cylinder(0.075, 0.086, (0.0, 0.0, 0.043)),)),
        "shoulder_link": (
            3.7,
            (
                Cylinder(0.06, 0.15, (0.0, -0.06, d1), (_HALF_PI, 0.0, 0.0)),
                Cylinder(0.06, d1, (0.0, 0.0, d1 / 2)),
            ),
        ),
        "upper_arm_link": (
            8.393,
            (
                Cylinder(0.054, -a2, (a2 / 2, 0.0, shoulder_offset), (0.0, _HALF_PI, 0.0)),
                Cylinder(0.06, 0.14, (0.0, 0.0, shoulder_offset - 0.01)),
                Cylinder(0.05, 0.15, (a2, 0.0, (shoulder_offset + forearm_offset) / 2)),
            ),
        ),
        "forearm_link": (
            2.275,
            (Cylinder(0.04, -a3, (a3 / 2, 0.0, forearm_offset), (0.0, _HALF_PI, 0.0)),),
        ),
        "wrist_1_link": (1.219, (Cylinder(0.04, 0.12, (0.0, 0.0, (forearm_offset + d4) / 2)),)),
        "wrist_2_link": (1.219, (Cylinder(0.04, 0.11, (0.0, 0.0, d5 / 2)),)),
        "wrist_3_link": (0.1879, (Cylinder(0.0375, 0.04, (0.0, 0.0, d6 - 0.02)),)),
        "tool0": (
            0.3,
            (Cylinder(TOOL_RADIUS, tool_length, (0.0, 0.0, tool_length / 2)),),
        ),
        "suction_cup": (0.02, (Cylinder(CUP_RADIUS, CUP_LENGTH, (0.0, 0.0, -CUP_LENGTH / 2)),)),
    }


def _fmt(values: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(f"{float(v):.9g}" for v in values)


def _link_xml(name: str, mass: float, parts: tuple[Cylinder, ...]) -> str:
    main = parts[0]
    lateral = mass * (3 * main.radius**2 + main.length**2) / 12
    axial = mass * main.radius**2 / 2
    shapes = "".join(
        f'<{kind}><origin xyz="{_fmt(part.xyz)}" rpy="{_fmt(part.rpy)}"/>'
        f'<geometry><cylinder radius="{part.radius:.9g}" length="{part.length:.9g}"/></geometry>'
        + ('<material name="arm"/>' if kind == "visual" else "")
        + f"</{kind}>"
        for part in parts
        for kind in ("visual", "collision")
    )
    return (
        f'<link name="{name}"><inertial><origin xyz="{_fmt(main.xyz)}" rpy="{_fmt(main.rpy)}"/>'
        f'<mass value="{mass:.9g}"/><inertia ixx="{lateral:.9g}" ixy="0" ixz="0" '
        f'iyy="{lateral:.9g}" iyz="0" izz="{axial:.9g}"/></inertial>{shapes}</link>\n'
    )


def urdf_text(dh: DHTable = UR5_DH) -> str:
    """The whole URDF document of the arm with its suction tool."""
    links = _link_parts(dh)
    body = ['<?xml version="1.0"?>\n<robot name="ur5_suction">\n',
            '<material name="arm"><color rgba="0.7 0.7 0.75 1"/></material>\n']
    body += [_link_xml(name, mass, parts) for name, (mass, parts) in links.items()]
    parents = ("base_link", *ARM_LINK_NAMES[:-1])
    chain = zip(ARM_JOINT_NAMES, parents, ARM_LINK_NAMES, strict=True)
    for i, (joint, parent, child) in enumerate(chain):
        xyz = (0.0, 0.0, 0.0) if i == 0 else (dh.a[i - 1], 0.0, dh.d[i - 1])
        rpy = (0.0, 0.0, 0.0) if i == 0 else (dh.alpha[i - 1], 0.0, 0.0)
        body.append(
            f'<joint name="{joint}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>'
            f'<axis xyz="0 0 1"/><limit lower="{-JOINT_LIMITS[i]:.9g}" '
            f'upper="{JOINT_LIMITS[i]:.9g}" effort="{JOINT_EFFORTS[i]:.9g}" '
            f'velocity="{JOINT_VELOCITY_LIMIT:.9g}"/><dynamics damping="0" friction="0"/></joint>\n'
        )
    body.append(
        '<joint name="flange_joint" type="fixed"><parent link="wrist_3_link"/>'
        f'<child link="tool0"/><origin xyz="{_fmt((dh.a[5], 0.0, dh.d[5]))}" '
        f'rpy="{_fmt((dh.alpha[5], 0.0, 0.0))}"/></joint>\n'
        '<joint name="suction_cup_joint" type="fixed"><parent link="tool0"/>'
        f'<child link="suction_cup"/><origin xyz="0 0 {TIP_OFFSET:.9g}" rpy="0 0 0"/></joint>\n'
        "</robot>\n"
    )
    return "".join(body)


@cache
def urdf_path() -> Path:
    """The URDF written once per process to a temporary folder (PyBullet loads files only)."""
    folder = Path(tempfile.mkdtemp(prefix="pgp_world_"))
    path = folder / "ur5_suction.urdf"
    path.write_text(urdf_text())
    return path

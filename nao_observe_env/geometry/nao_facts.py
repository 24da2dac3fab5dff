"""NAO (V5) numbers used by the camera model and the robot model, in one place.

Sources: the robot's published kinematics (Aldebaran / SoftBank "NAO H25 V5" documentation:
joints, links, masses, video cameras), which agree with the NAO URDF distributed with
qibullet 1.4.6 (``nao.urdf``). They are collected, with their source, in the repository's
``docs/nao_facts.md``.
Torso frame: x forward, y to the robot's left, z up; metres and radians.
This module imports numpy only (no simulator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "BALL_DIAMETER",
    "BOTTOM_CAMERA",
    "HEAD_JOINTS",
    "JOINTS",
    "LEFT_ARM_JOINTS",
    "LINK_MASSES",
    "RIGHT_ARM_JOINTS",
    "RIGHT_SHOULDER",
    "TORSO_HEIGHT",
    "CameraSpec",
    "JointSpec",
    "joint",
]


@dataclass(frozen=True)
class JointSpec:
    """One NAO joint (source: NAO V5 joint table, docs/nao_facts.md "Joints").

    :param name: NAO joint name, e.g. ``"HeadYaw"``.
    :param parent: parent link name.
    :param child: child link name.
    :param xyz: joint origin in the parent link frame (m); all rpy are 0.
    :param axis: rotation axis in the parent frame, ``None`` for a fixed joint.
    :param lower: lower limit (rad).
    :param upper: upper limit (rad).
    :param max_velocity: velocity limit (rad/s).
    :param effort: torque limit (N m).
    """

    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float] | None
    lower: float = 0.0
    upper: float = 0.0
    max_velocity: float = 0.0
    effort: float = 0.0


_X = (1.0, 0.0, 0.0)
_Y = (0.0, 1.0, 0.0)
_Z = (0.0, 0.0, 1.0)

#: Head chain (NAO V5 joint table).
HEAD_JOINTS: tuple[JointSpec, ...] = (
    JointSpec(
        "HeadYaw", "torso", "Neck", (0.0, 0.0, 0.1265), _Z, -2.08567, 2.08567, 8.26797, 1.547
    ),
    JointSpec(
        "HeadPitch", "Neck", "Head", (0.0, 0.0, 0.0), _Y, -0.671952, 0.514872, 7.19407, 1.532
    ),
)

#: Right arm chain; ``RHand`` is the fixed tool point ``r_gripper``.
RIGHT_ARM_JOINTS: tuple[JointSpec, ...] = (
    JointSpec(
        "RShoulderPitch",
        "torso",
        "RShoulder",
        (0.0, -0.098, 0.1),
        _Y,
        -2.08567,
        2.08567,
        8.26797,
        1.329,
    ),
    JointSpec(
        "RShoulderRoll",
        "RShoulder",
        "RBicep",
        (0.0, 0.0, 0.0),
        _Z,
        -1.32645,
        0.314159,
        7.19407,
        1.783,
    ),
    JointSpec(
        "RElbowYaw",
        "RBicep",
        "RElbow",
        (0.105, -0.015, 0.0),
        _X,
        -2.08567,
        2.08567,
        8.26797,
        1.547,
    ),
    JointSpec(
        "RElbowRoll",
        "RElbow",
        "RForeArm",
        (0.0, 0.0, 0.0),
        _Z,
        0.0349066,
        1.54462,
        7.19407,
        1.532,
    ),
    JointSpec(
        "RWristYaw",
        "RForeArm",
        "r_wrist",
        (0.05595, 0.0, 0.0),
        _X,
        -1.82387,
        1.82387,
        24.6229,
        0.4075,
    ),
    JointSpec("RHand", "r_wrist", "r_gripper", (0.05775, 0.0, -0.01213), None),
)

#: Left arm chain; ``LHand`` is the fixed tool point ``l_gripper``.
LEFT_ARM_JOINTS: tuple[JointSpec, ...] = (
    JointSpec(
        "LShoulderPitch",
        "torso",
        "LShoulder",
        (0.0, 0.098, 0.1),
        _Y,
        -2.08567,
        2.08567,
        8.26797,
        1.329,
    ),
    JointSpec(
        "LShoulderRoll",
        "LShoulder",
        "LBicep",
        (0.0, 0.0, 0.0),
        _Z,
        -0.314159,
        1.32645,
        7.19407,
        1.7835,
    ),
    JointSpec(
        "LElbowYaw",
        "LBicep",
        "LElbow",
        (0.105, 0.015, 0.0),
        _X,
        -2.08567,
        2.08567,
        8.26797,
        1.547,
    ),
    JointSpec(
        "LElbowRoll",
        "LElbow",
        "LForeArm",
        (0.0, 0.0, 0.0),
        _Z,
        -1.54462,
        -0.0349066,
        7.19407,
        1.532,
    ),
    JointSpec(
        "LWristYaw",
        "LForeArm",
        "l_wrist",
        (0.05595, 0.0, 0.0),
        _X,
        -1.82387,
        1.82387,
        24.6229,
        0.4075,
    ),
    JointSpec("LHand", "l_wrist", "l_gripper", (0.05775, 0.0, -0.01231), None),
)

#: Every modelled joint, by name.
JOINTS: dict[str, JointSpec] = {
    j.name: j for j in (*HEAD_JOINTS, *RIGHT_ARM_JOINTS, *LEFT_ARM_JOINTS)
}

#: Link masses in kg (NAO V5 masses table; wrist/hand lumped). Legs: 1.207 kg each.
LINK_MASSES: dict[str, float] = {
    "torso": 1.0496,
    "Neck": 0.0784,
    "Head": 0.6053,
    "Shoulder": 0.0930,
    "Bicep": 0.1578,
    "Elbow": 0.0648,
    "ForeArm": 0.0776,
    "Hand": 0.1853,
    "Leg": 1.207,
}

#: Torso origin above the soles in the "Stand" posture (m).
TORSO_HEIGHT: float = 0.3314

#: Right shoulder joint origin in the torso frame (m).
RIGHT_SHOULDER: tuple[float, float, float] = RIGHT_ARM_JOINTS[0].xyz

#: Diameter of the paper's balls (m), paper "Results": "3.8cm-diameter balls".
BALL_DIAMETER: float = 0.038


@dataclass(frozen=True)
class CameraSpec:
    """A NAO video camera on link Head (NAO V5 video camera documentation).

    :param xyz: camera frame origin in the Head frame (m).
    :param pitch: camera frame pitch, positive = looking down (rad).
    :param hfov: horizontal field of view (rad).
    :param vfov: vertical field of view (rad).
    :param resolutions: the 4:3 image sizes the camera delivers (width, height).
    """

    xyz: tuple[float, float, float]
    pitch: float
    hfov: float
    vfov: float
    resolutions: tuple[tuple[int, int], ...]


#: The bottom camera (``CameraBottom``), the one the paper uses. View = frame +x, up = +z.
BOTTOM_CAMERA = CameraSpec(
    xyz=(0.05071, 0.0, 0.01774),
    pitch=0.6929,
    hfov=math.radians(60.9),
    vfov=math.radians(47.6),
    resolutions=((160, 120), (320, 240), (640, 480)),
)


def joint(name: str) -> JointSpec:
    """Return the joint called ``name``; a ``ValueError`` lists the known names otherwise."""
    try:
        return JOINTS[name]
    except KeyError:
        raise ValueError(f"unknown joint {name!r}; known: {sorted(JOINTS)}") from None

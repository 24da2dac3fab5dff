"""An own NAO-like robot built from boxes, cylinders and spheres (URDF generated at runtime).

The head and arm chains, joint limits, velocity and effort limits come from
:mod:`nao_observe_env.geometry.nao_facts`; the legs are one fixed block (the robots stand still). No
meshes: the URDF text is generated from those numbers and written once per process to a
temporary file. The torso link is the URDF root, so a loaded robot's base pose is its torso
pose. Colours are white and dark grey (no saturation), so no part of a robot ever passes the
vision's colour thresholds.
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nao_observe_env.geometry.kinematics import ARM_JOINT_NAMES, BALL_IN_HAND, HAND_LENGTH
from nao_observe_env.geometry.nao_facts import (
    HEAD_JOINTS,
    LEFT_ARM_JOINTS,
    LINK_MASSES,
    RIGHT_ARM_JOINTS,
    TORSO_HEIGHT,
    JointSpec,
)
from nao_observe_env.sim.client import BulletClient

__all__ = ["NAO_COLOURS", "NaoRobot", "nao_urdf", "nao_urdf_path"]

#: RGBA of the robot's materials: NAO's white shell and dark grey joints.
NAO_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "shell": (0.92, 0.92, 0.92, 1.0),
    "joint": (0.3, 0.3, 0.32, 1.0),
}

_HALF_PI = math.pi / 2


@dataclass(frozen=True)
class _Shape:
    """One visual + collision primitive of a link."""

    kind: str  # "box" (size = full extents), "sphere" (size = (r,)), "cylinder" ((r, length))
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    material: str = "shell"

    def geometry(self) -> str:
        if self.kind == "box":
            return '<box size="{:.5f} {:.5f} {:.5f}"/>'.format(*self.size)
        if self.kind == "sphere":
            return f'<sphere radius="{self.size[0]:.5f}"/>'
        return f'<cylinder radius="{self.size[0]:.5f}" length="{self.size[1]:.5f}"/>'

    def inertia(self, mass: float) -> tuple[float, float, float]:
        """Diagonal inertia about the shape's centre, in the shape's own axes."""
        if self.kind == "box":
            x, y, z = self.size
            return (
                mass * (y * y + z * z) / 12,
                mass * (x * x + z * z) / 12,
                mass * (x * x + y * y) / 12,
            )
        if self.kind == "sphere":
            i = 0.4 * mass * self.size[0] ** 2
            return (i, i, i)
        r, h = self.size
        side = mass * (3 * r * r + h * h) / 12
        return (side, side, 0.5 * mass * r * r)


def _origin(xyz: Sequence[float], rpy: Sequence[float]) -> str:
    return '<origin xyz="{:.5f} {:.5f} {:.5f}" rpy="{:.5f} {:.5f} {:.5f}"/>'.format(*xyz, *rpy)


def _link(name: str, mass: float, shapes: Sequence[_Shape]) -> str:
    """URDF text of a link; inertia from its first shape (a lumped, conservative estimate)."""
    if shapes:
        first = shapes[0]
        ixx, iyy, izz = (max(v, 1e-6) for v in first.inertia(mass))
        com = first.xyz
    else:
        ixx = iyy = izz = 1e-6
        com = (0.0, 0.0, 0.0)
    parts = [
        f'<link name="{name}"><inertial>{_origin(com, (0, 0, 0))}<mass value="{mass:.5f}"/>'
        f'<inertia ixx="{ixx:.7f}" ixy="0" ixz="0" iyy="{iyy:.7f}" iyz="0" izz="{izz:.7f}"/>'
        "</inertial>"
    ]
    for s in shapes:
        origin = _origin(s.xyz, s.rpy)
        parts.append(
            f"<visual>{origin}<geometry>{s.geometry()}</geometry>"
            f'<material name="{s.material}"/></visual>'
            f"<collision>{origin}<geometry>{s.geometry()}</geometry></collision>"
        )
    parts.append("</link>")
    return "".join(parts)


def _joint(spec: JointSpec) -> str:
    if spec.axis is None:
        kind, extra = "fixed", ""
    else:
        kind = "revolute"
        extra = (
            '<axis xyz="{:.0f} {:.0f} {:.0f}"/>'.format(*spec.axis)
            + f'<limit lower="{spec.lower}" upper="{spec.upper}" effort="{spec.effort}" '
            f'velocity="{spec.max_velocity}"/>'
        )
    return (
        f'<joint name="{spec.name}" type="{kind}"><parent link="{spec.parent}"/>'
        f'<child link="{spec.child}"/>{_origin(spec.xyz, (0, 0, 0))}{extra}</joint>'
    )


def _along_x(radius: float, start: float, end: float, material: str = "shell") -> _Shape:
    """A cylinder along the link's x axis from ``start`` to ``end``."""
    return _Shape(
        "cylinder",
        (radius, end - start),
        ((start + end) / 2, 0.0, 0.0),
        (0.0, _HALF_PI, 0.0),
        material,
    )


def _arm_shapes() -> dict[str, list[_Shape]]:
    """Shapes of one arm's links by docs/nao_facts.md's link names (same for both arms)."""
    return {
        "Shoulder": [_Shape("sphere", (0.025,), material="joint")],
        "Bicep": [_along_x(0.024, -0.01, 0.105)],
        "Elbow": [_Shape("sphere", (0.02,), material="joint")],
        "ForeArm": [_along_x(0.022, 0.0, 0.056)],
        "wrist": [_Shape("box", (0.08, 0.045, 0.05), (HAND_LENGTH - 0.04, 0.0, 0.0))],
        "gripper": [],
    }


def nao_urdf(name: str = "nao") -> str:
    """URDF text of the NAO-like robot (head, two arms, torso with a fixed leg block)."""
    legs_h = TORSO_HEIGHT - 0.09
    torso = [
        _Shape("box", (0.11, 0.15, 0.22), (0.0, 0.0, 0.02)),
        _Shape(
            "box",
            (0.10, 0.14, legs_h - 0.02),
            (0.0, 0.0, -0.09 - (legs_h - 0.02) / 2),
            material="joint",
        ),
        _Shape("box", (0.12, 0.16, 0.02), (0.01, 0.0, -TORSO_HEIGHT + 0.01)),
    ]
    links = [
        _link("torso", LINK_MASSES["torso"] + 2 * LINK_MASSES["Leg"], torso),
        _link(
            "Neck",
            LINK_MASSES["Neck"],
            [_Shape("cylinder", (0.015, 0.03), (0, 0, -0.01), material="joint")],
        ),
        _link("Head", LINK_MASSES["Head"], [_Shape("sphere", (0.055,), (0.0, 0.0, 0.055))]),
    ]
    shapes = _arm_shapes()
    for chain, prefix in ((RIGHT_ARM_JOINTS, "R"), (LEFT_ARM_JOINTS, "L")):
        for spec in chain:
            child = spec.child  # RShoulder .. RForeArm, then r_wrist, r_gripper
            key = child[1:] if child.startswith(prefix) else child.split("_")[1]
            mass = {"wrist": LINK_MASSES["Hand"], "gripper": 0.001}.get(key) or LINK_MASSES[key]
            links.append(_link(child, mass, shapes[key]))
    joints = [_joint(j) for j in (*HEAD_JOINTS, *RIGHT_ARM_JOINTS, *LEFT_ARM_JOINTS)]
    materials = "".join(
        '<material name="{}"><color rgba="{:.3f} {:.3f} {:.3f} {:.3f}"/></material>'.format(k, *v)
        for k, v in NAO_COLOURS.items()
    )
    return (
        f'<?xml version="1.0"?><robot name="{name}">{materials}{"".join(links)}'
        f"{''.join(joints)}</robot>\n"
    )


_URDF_DIR: Path | None = None


def nao_urdf_path() -> str:
    """Path of the generated URDF (written once per process into a temporary folder)."""
    global _URDF_DIR
    if _URDF_DIR is None or not (_URDF_DIR / "nao.urdf").exists():
        _URDF_DIR = Path(tempfile.mkdtemp(prefix="nao_observe_env_"))
        atexit.register(shutil.rmtree, _URDF_DIR, True)
        (_URDF_DIR / "nao.urdf").write_text(nao_urdf())
    return str(_URDF_DIR / "nao.urdf")


def _quaternion_from_matrix(rot: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) quaternion of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + rot[0, 0] + rot[1, 1] + rot[2, 2])) / 2
    x = math.copysign(
        math.sqrt(max(0.0, 1.0 + rot[0, 0] - rot[1, 1] - rot[2, 2])) / 2, rot[2, 1] - rot[1, 2]
    )
    y = math.copysign(
        math.sqrt(max(0.0, 1.0 - rot[0, 0] + rot[1, 1] - rot[2, 2])) / 2, rot[0, 2] - rot[2, 0]
    )
    z = math.copysign(
        math.sqrt(max(0.0, 1.0 - rot[0, 0] - rot[1, 1] + rot[2, 2])) / 2, rot[1, 0] - rot[0, 1]
    )
    return (x, y, z, w)


#: Arms hanging down along the body (rad), for the joints not driven by a task.
HANG_POSE: dict[str, float] = {
    "RShoulderPitch": 1.45,
    "RShoulderRoll": -0.1,
    "RElbowYaw": 1.2,
    "RElbowRoll": 0.4,
    "LShoulderPitch": 1.45,
    "LShoulderRoll": 0.1,
    "LElbowYaw": -1.2,
    "LElbowRoll": -0.4,
}


class NaoRobot:
    """One NAO-like robot in a :class:`BulletClient`, addressed by joint names.

    :param client: the simulator client.
    :param name: body name in the client.
    :param torso_pose: torso frame -> world (4x4).
    """

    def __init__(self, client: BulletClient, name: str, torso_pose: np.ndarray) -> None:
        self.client = client
        self.name = name
        self.torso_pose = np.asarray(torso_pose, dtype=float)
        self.body_id = client.load_urdf(
            name,
            nao_urdf_path(),
            self.torso_pose[:3, 3],
            _quaternion_from_matrix(self.torso_pose[:3, :3]),
        )
        self.joints = client.joint_indices(name)
        self.links = client.link_indices(name)
        self.head_indices = [self.joints[j.name] for j in HEAD_JOINTS]
        self.arm_indices = [self.joints[n] for n in ARM_JOINT_NAMES]
        self.hand_link = self.links["r_wrist"]
        self.set_joints(HANG_POSE)

    def set_joints(self, values: dict[str, float]) -> None:
        """Set joints by name instantly; unknown names raise a ``ValueError``."""
        unknown = sorted(set(values) - set(self.joints))
        if unknown:
            raise ValueError(f"unknown joints {unknown}; known: {sorted(self.joints)}")
        self.client.reset_joints(
            self.body_id, [self.joints[k] for k in values], list(values.values())
        )

    def set_head(self, yaw: float, pitch: float) -> None:
        """Set HeadYaw / HeadPitch instantly."""
        self.client.reset_joints(self.body_id, self.head_indices, (yaw, pitch))

    def set_arm(self, q: Sequence[float]) -> None:
        """Set the right arm's five joints instantly (ARM_JOINT_NAMES order)."""
        self.client.reset_joints(self.body_id, self.arm_indices, q)

    def drive_arm(self, q: Sequence[float]) -> None:
        """Position-control the right arm towards ``q`` with NAO's effort and speed limits."""
        specs = [j for j in RIGHT_ARM_JOINTS if j.axis is not None]
        self.client.position_control(
            self.body_id,
            self.arm_indices,
            q,
            [s.effort for s in specs],
            [s.max_velocity for s in specs],
        )

    def arm_positions(self) -> np.ndarray:
        """Current right-arm joint angles (5,)."""
        return self.client.joint_positions(self.body_id, self.arm_indices)

    def ball_position(self) -> np.ndarray:
        """World position of the ball held in the right hand (simulator forward kinematics)."""
        pos, rot = self.client.link_pose(self.body_id, self.hand_link)
        return pos + rot @ BALL_IN_HAND

    def link_world_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a named link."""
        try:
            index = self.links[link]
        except KeyError:
            raise ValueError(f"unknown link {link!r}; known: {sorted(self.links)}") from None
        return self.client.link_pose(self.body_id, index)

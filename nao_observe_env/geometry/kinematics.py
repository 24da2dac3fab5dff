"""Forward and inverse kinematics of NAO's right arm (pure numpy; no simulator import).

The chain and its limits come from :mod:`nao_observe_env.geometry.nao_facts`; the same numbers build
the simulated robot, so a joint vector solved here puts the simulated ball where
:func:`ball_positions` says. The presenter holds the ball in front of its hand: the ball
centre is the point :data:`BALL_IN_HAND` of the hand frame (``r_wrist``), just beyond the
fingertips along the hand's +x.

Inverse kinematics is damped least squares on the ball centre (position only), batched over
all targets of an episode at once, with the wrist yaw fixed and a pull towards a rest pose in
the arm's one redundant direction; solutions are clipped to the joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nao_observe_env.geometry.nao_facts import BALL_DIAMETER, RIGHT_ARM_JOINTS

__all__ = [
    "ARM_JOINT_NAMES",
    "ARM_LOWER",
    "ARM_REST",
    "ARM_UPPER",
    "BALL_IN_HAND",
    "IKResult",
    "arm_frames",
    "ball_positions",
    "solve_ik",
]

_REVOLUTE = tuple(j for j in RIGHT_ARM_JOINTS if j.axis is not None)
_TOOL = RIGHT_ARM_JOINTS[-1]
#: Right-arm joint names in chain order.
ARM_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in _REVOLUTE)
#: Lower joint limits (rad), chain order.
ARM_LOWER = np.array([j.lower for j in _REVOLUTE])
#: Upper joint limits (rad), chain order.
ARM_UPPER = np.array([j.upper for j in _REVOLUTE])
#: A comfortable pose holding the hand in front of the chest (rad): forearm forward, palm in.
ARM_REST = np.array([0.2, -0.3, 1.2, 0.9, 0.0])
#: Length of the hand box along the hand's x, from the wrist (m); the ball sits just beyond it.
HAND_LENGTH = 0.075
#: Ball centre in the hand frame ``r_wrist`` (m): its back touches the fingertips' end.
BALL_IN_HAND = np.array([HAND_LENGTH - 0.006 + BALL_DIAMETER / 2, 0.0, _TOOL.xyz[2]])


def _axis_rotations(axis: tuple[float, float, float], angles: np.ndarray) -> np.ndarray:
    """Batched 3x3 rotations (N, 3, 3) about a unit coordinate axis."""
    c, s = np.cos(angles), np.sin(angles)
    rot = np.zeros((*angles.shape, 3, 3))
    i = int(np.argmax(np.abs(axis)))
    j, k = (i + 1) % 3, (i + 2) % 3
    rot[..., i, i] = 1.0
    rot[..., j, j] = c
    rot[..., k, k] = c
    rot[..., j, k] = -s
    rot[..., k, j] = s
    return rot


def arm_frames(q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Frames of the right arm's child links in the torso frame.

    :param q: joint angles (N, 5) in :data:`ARM_JOINT_NAMES` order.
    :return: one ``(R (N, 3, 3), p (N, 3))`` per revolute joint's child link
        (RShoulder, RBicep, RElbow, RForeArm, r_wrist).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != len(_REVOLUTE):
        raise ValueError(f"q must have shape (N, {len(_REVOLUTE)}), got {q.shape}")
    n = q.shape[0]
    rot = np.broadcast_to(np.eye(3), (n, 3, 3))
    pos = np.zeros((n, 3))
    frames = []
    for idx, spec in enumerate(_REVOLUTE):
        assert spec.axis is not None
        pos = pos + rot @ np.asarray(spec.xyz)
        rot = rot @ _axis_rotations(spec.axis, q[:, idx])
        frames.append((rot, pos))
    return frames


def ball_positions(q: np.ndarray, ball_in_hand: np.ndarray = BALL_IN_HAND) -> np.ndarray:
    """Ball centres (N, 3) in the presenter's torso frame for joint angles ``q`` (N, 5)."""
    rot, pos = arm_frames(q)[-1]
    return pos + rot @ np.asarray(ball_in_hand, dtype=float)


@dataclass(frozen=True)
class IKResult:
    """Joint angles from :func:`solve_ik` and how well they reach their targets.

    :param q: joint angles (N, 5), within the joint limits.
    :param error: distance from each reached ball centre to its target (N,), metres.
    """

    q: np.ndarray
    error: np.ndarray

    @property
    def max_error(self) -> float:
        """The largest residual (m)."""
        return float(self.error.max()) if self.error.size else 0.0


def _jacobian(q: np.ndarray, ball_in_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ball positions (N, 3) and their Jacobian (N, 3, 5) w.r.t. the joint angles."""
    frames = arm_frames(q)
    rot_end, pos_end = frames[-1]
    ball = pos_end + rot_end @ ball_in_hand
    jac = np.empty((q.shape[0], 3, len(_REVOLUTE)))
    for idx, (spec, (rot, pos)) in enumerate(zip(_REVOLUTE, frames, strict=True)):
        axis = rot @ np.asarray(spec.axis, dtype=float)
        jac[:, :, idx] = np.cross(axis, ball - pos)
    return ball, jac


def solve_ik(
    targets: np.ndarray,
    *,
    q0: np.ndarray | None = None,
    q_init: np.ndarray | None = None,
    iterations: int = 60,
    damping: float = 1e-3,
    rest_gain: float = 0.05,
    ball_in_hand: np.ndarray = BALL_IN_HAND,
) -> IKResult:
    """Joint angles putting the ball centre at each target (damped least squares, batched).

    The wrist yaw stays at its value in ``q0`` (it barely moves the ball); the other four
    joints are solved with ``dq = J^T (J J^T + damping I)^-1 e`` plus (for the first two thirds
    of the iterations) a null-space pull of ``rest_gain`` towards ``q0``, clipped to the joint
    limits each iteration.

    :param targets: (N, 3) ball centres in the presenter's torso frame (m).
    :param q0: (5,) rest pose (and start pose), :data:`ARM_REST` by default.
    :param q_init: (N, 5) per-target start poses (a warm start, e.g. the solution for nearby
        targets); overrides ``q0`` as the start, ``q0`` stays the rest pose.
    :param iterations: solver iterations (> 0).
    :param damping: DLS damping (m^2, > 0).
    :param rest_gain: null-space gain towards ``q0`` (>= 0).
    :return: an :class:`IKResult`.
    """
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise ValueError(f"targets must have shape (N, 3), got {targets.shape}")
    if not np.isfinite(targets).all():
        raise ValueError("targets must be finite")
    if iterations < 1 or damping <= 0 or rest_gain < 0:
        raise ValueError(
            f"need iterations >= 1, damping > 0, rest_gain >= 0; got {iterations!r}, "
            f"{damping!r}, {rest_gain!r}"
        )
    rest = ARM_REST if q0 is None else np.asarray(q0, dtype=float)
    if rest.shape != (len(_REVOLUTE),):
        raise ValueError(f"q0 must have shape ({len(_REVOLUTE)},), got {rest.shape}")
    active = np.array([1.0, 1.0, 1.0, 1.0, 0.0])  # wrist yaw fixed
    if q_init is None:
        q = np.tile(np.clip(rest, ARM_LOWER, ARM_UPPER), (targets.shape[0], 1))
    else:
        q = np.clip(np.asarray(q_init, dtype=float), ARM_LOWER, ARM_UPPER)
        if q.shape != (targets.shape[0], len(_REVOLUTE)):
            raise ValueError(
                f"q_init must have shape {(targets.shape[0], len(_REVOLUTE))}, got {q.shape}"
            )
    eye3 = np.eye(3)
    for it in range(iterations):
        gain = rest_gain if it < (2 * iterations) // 3 else 0.0  # last third: pure DLS
        ball, jac = _jacobian(q, ball_in_hand)
        jac = jac * active
        err = targets - ball
        jjt = jac @ np.swapaxes(jac, 1, 2) + damping * eye3
        pinv = np.swapaxes(jac, 1, 2) @ np.linalg.inv(jjt)
        dq = (pinv @ err[:, :, None])[:, :, 0]
        null = (rest - q) * active
        dq += gain * (null - (pinv @ (jac @ null[:, :, None]))[:, :, 0])
        q = np.clip(q + dq, ARM_LOWER, ARM_UPPER)
    ball = ball_positions(q, ball_in_hand)
    return IKResult(q, np.linalg.norm(ball - targets, axis=1))

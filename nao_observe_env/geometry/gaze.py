"""A gaze-invariant image frame (pure numpy): the image of a fixed reference head pose.

The env's (u, v) are in the CURRENT image, so they move when the head moves: a turning head
looks like a moving ball. The forward model learns and predicts in the image the observer
would see with its head at the reference pose (the layout's initial head pose, the pose the
pretraining data are recorded with); :func:`to_reference` and :func:`from_reference` map
between the two.

A pixel fixes only a ray, not a point, so a depth is needed: the ray is intersected with the
plane the presenter's curves lie in (x = ``reach.x_reach`` in the presenter's torso frame,
see :class:`~nao_observe_env.geometry.primitives.ReachMapping`), and the point is projected into the
other camera. The ball's true distance from that plane is the presenter noise (a few mm),
and the camera moves only a few cm when the head turns, so the error this leaves is well
below a pixel (tested: <= 0.5 px at 160x120 against a head-still recording).

Coordinates are image units, ``u = x / W`` and ``v = y / H`` (not the per-colour-layer
encoding); heads are ``(yaw, pitch)`` in radians. Both functions broadcast ``uv`` (..., 2)
against ``head`` (..., 2) and return NaN where a ray misses the plane (points behind the
camera, rays parallel to the plane).
"""

from __future__ import annotations

import math

import numpy as np

from nao_observe_env.geometry.layout import DEFAULT_LAYOUT, SceneLayout
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA, HEAD_JOINTS
from nao_observe_env.geometry.primitives import DEFAULT_REACH, ReachMapping

__all__ = [
    "ReferenceFrame",
    "camera_poses",
    "from_reference",
    "project_uv",
    "ray_plane_uv",
    "to_reference",
]

_TAN_H = math.tan(BOTTOM_CAMERA.hfov / 2)
_TAN_V = math.tan(BOTTOM_CAMERA.vfov / 2)


def _rot_z(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def camera_poses(
    head: np.ndarray, layout: SceneLayout = DEFAULT_LAYOUT
) -> tuple[np.ndarray, np.ndarray]:
    """World rotation (..., 3, 3) and position (..., 3) of the bottom camera for heads (..., 2).

    The same chain as :func:`nao_observe_env.geometry.camera.head_camera_pose`, vectorised: torso ->
    HeadYaw (z) -> HeadPitch (y) -> the camera's offset and its fixed downward pitch.
    """
    head = np.asarray(head, dtype=float)
    if head.shape[-1:] != (2,):
        raise ValueError(f"head must have shape (..., 2) = (yaw, pitch), got {head.shape}")
    yaw, pitch = head[..., 0], head[..., 1]
    torso = layout.observer_torso_pose
    r_head = _rot_z(yaw) @ _rot_y(pitch)
    r_cam = r_head @ _rot_y(np.full_like(yaw, BOTTOM_CAMERA.pitch))
    neck = np.asarray(HEAD_JOINTS[0].xyz) + np.asarray(HEAD_JOINTS[1].xyz)
    pos = neck + np.einsum("...ij,j->...i", r_head, np.asarray(BOTTOM_CAMERA.xyz))
    return torso[:3, :3] @ r_cam, pos @ torso[:3, :3].T + torso[:3, 3]


def project_uv(points: np.ndarray, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Image units (..., 2) of world points (..., 3) in cameras (..., 3, 3), (..., 3); NaN
    behind the camera."""
    pc = np.einsum("...ji,...j->...i", rotation, np.asarray(points, float) - position)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(pc[..., 0] > 1e-9, pc[..., 0], np.nan)
        u = 0.5 - 0.5 * pc[..., 1] / depth / _TAN_H
        v = 0.5 - 0.5 * pc[..., 2] / depth / _TAN_V
    return np.stack([u, v], axis=-1)


def ray_plane_uv(
    uv: np.ndarray,
    rotation: np.ndarray,
    position: np.ndarray,
    layout: SceneLayout = DEFAULT_LAYOUT,
    reach: ReachMapping = DEFAULT_REACH,
) -> np.ndarray:
    """World points (..., 3) where the rays through ``uv`` meet the curves' plane (NaN where
    they miss it)."""
    uv = np.asarray(uv, dtype=float)
    if uv.shape[-1:] != (2,):
        raise ValueError(f"uv must have shape (..., 2), got {uv.shape}")
    d_cam = np.stack(
        [
            np.ones(uv.shape[:-1]),
            (0.5 - uv[..., 0]) * 2 * _TAN_H,
            (0.5 - uv[..., 1]) * 2 * _TAN_V,
        ],
        axis=-1,
    )
    d = np.einsum("...ij,...j->...i", rotation, d_cam)
    presenter = layout.presenter_torso_pose
    normal = presenter[:3, 0]
    point = layout.presenter_to_world(np.array([reach.x_reach, 0.0, 0.0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = d @ normal
        s = ((point - position) @ normal) / np.where(np.abs(denom) > 1e-12, denom, np.nan)
        s = np.where(s > 0, s, np.nan)
    return position + d * s[..., None]


def _transfer(
    uv: np.ndarray,
    head_from: np.ndarray,
    head_to: np.ndarray,
    layout: SceneLayout,
    reach: ReachMapping,
) -> np.ndarray:
    uv = np.asarray(uv, dtype=float)
    if uv.shape[-1:] != (2,):
        raise ValueError(f"uv must have shape (..., 2), got {uv.shape}")
    r_from, p_from = camera_poses(head_from, layout)
    r_to, p_to = camera_poses(head_to, layout)
    shape = np.broadcast_shapes(uv.shape[:-1], r_from.shape[:-2], r_to.shape[:-2])
    uv = np.broadcast_to(uv, (*shape, 2))
    r_from, p_from = np.broadcast_to(r_from, (*shape, 3, 3)), np.broadcast_to(p_from, (*shape, 3))
    r_to, p_to = np.broadcast_to(r_to, (*shape, 3, 3)), np.broadcast_to(p_to, (*shape, 3))
    world = ray_plane_uv(uv, r_from, p_from, layout, reach)
    return project_uv(world, r_to, p_to)


def _reference_head(layout: SceneLayout) -> np.ndarray:
    return np.array([layout.initial_head_yaw, layout.initial_head_pitch])


def to_reference(
    uv: np.ndarray,
    head: np.ndarray,
    *,
    layout: SceneLayout = DEFAULT_LAYOUT,
    reach: ReachMapping = DEFAULT_REACH,
) -> np.ndarray:
    """Image units seen with the head at ``head`` -> the reference head pose's image.

    :param uv: (..., 2) coordinates ``(x / W, y / H)`` in the current image.
    :param head: (..., 2) head angles (yaw, pitch) in radians, broadcast against ``uv``.
    :return: (..., 2) coordinates in the reference image (NaN where the ray misses the
        curves' plane).

    Example:
        >>> import numpy as np
        >>> from nao_observe_env.geometry.gaze import from_reference, to_reference
        >>> head = np.array([0.1, -0.4])
        >>> uv = to_reference(np.array([0.5, 0.5]), head)
        >>> np.allclose(from_reference(uv, head), [0.5, 0.5])
        True
    """
    return _transfer(uv, head, _reference_head(layout), layout, reach)


def from_reference(
    uv_ref: np.ndarray,
    head: np.ndarray,
    *,
    layout: SceneLayout = DEFAULT_LAYOUT,
    reach: ReachMapping = DEFAULT_REACH,
) -> np.ndarray:
    """The inverse of :func:`to_reference`: reference image -> the image seen at ``head``."""
    return _transfer(uv_ref, _reference_head(layout), head, layout, reach)


class ReferenceFrame:
    """The two mappings with the reference camera computed once (for per-step use).

    :param layout: the scene layout (its initial head pose is the reference).
    :param reach: the curves' plane.
    """

    def __init__(
        self, layout: SceneLayout = DEFAULT_LAYOUT, reach: ReachMapping = DEFAULT_REACH
    ) -> None:
        self.layout, self.reach = layout, reach
        self.head = _reference_head(layout)
        self.pose = camera_poses(self.head, layout)

    def to_reference(self, uv: np.ndarray, head: np.ndarray) -> np.ndarray:
        """As :func:`to_reference`, for one head (2,) and points (..., 2)."""
        rot, pos = camera_poses(head, self.layout)
        return project_uv(ray_plane_uv(uv, rot, pos, self.layout, self.reach), *self.pose)

    def from_reference(self, uv_ref: np.ndarray, head: np.ndarray) -> np.ndarray:
        """As :func:`from_reference`, for one head (2,) and points (..., 2)."""
        rot, pos = camera_poses(head, self.layout)
        world = ray_plane_uv(uv_ref, *self.pose, self.layout, self.reach)
        return project_uv(world, rot, pos)

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in the reference image (the true projection)."""
        return project_uv(points, *self.pose)

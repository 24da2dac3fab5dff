"""The NAO bottom camera as a pinhole model (pure numpy; no simulator import).

Frames follow NAO's convention: x forward, y left, z up. The camera frame's +x is the view
direction and +z is image up. Pixel coordinates are continuous: pixel column ``i`` covers
``[i, i + 1)``, ``x`` grows to the right, ``y`` downwards, the principal point is
``(W / 2, H / 2)``, so the field-of-view edges map onto the image borders ``0`` and ``W``
(``0`` and ``H``). The encoded coordinates of the paper are ``u = x / W``, ``v = y / H``.

A camera pose is a 4x4 homogeneous transform (camera frame -> world). The simulator renders
with :func:`view_matrix` and :func:`projection_matrix` built from the same numbers, so the
rendered and the analytic paths share one camera model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA, HEAD_JOINTS

__all__ = [
    "DEFAULT_RESOLUTION",
    "Intrinsics",
    "camera_pose",
    "check_resolution",
    "head_camera_pose",
    "in_view_mask",
    "pose_from",
    "project",
    "project_camera_points",
    "projection_matrix",
    "rot_x",
    "rot_y",
    "rot_z",
    "to_camera_frame",
    "translation",
    "view_matrix",
]

#: The default image size (width, height), NAO's smallest 4:3 mode.
DEFAULT_RESOLUTION: tuple[int, int] = (160, 120)

_HEAD_YAW, _HEAD_PITCH = HEAD_JOINTS


def check_resolution(resolution: tuple[int, int]) -> tuple[int, int]:
    """Validate an image size and return it as ``(width, height)`` ints.

    Only 4:3 sizes are accepted: NAO's field of view is fixed at 60.9 x 47.6 deg (4:3), so any
    other aspect ratio would stretch the image.

    :raises ValueError: if ``resolution`` is not two positive integers in the ratio 4:3.
    """
    try:
        values = tuple(resolution)
    except TypeError:
        values = ()
    if (
        isinstance(resolution, str)
        or len(values) != 2
        or not all(isinstance(r, int | np.integer) and not isinstance(r, bool) for r in values)
    ):
        raise ValueError(f"resolution must be a (width, height) pair of ints, got {resolution!r}")
    width, height = (int(r) for r in values)
    if width < 8 or height < 6 or width * 3 != height * 4:
        raise ValueError(
            f"resolution must be 4:3 with width >= 8 (e.g. (160, 120), (320, 240), (640, 480)),"
            f" got {resolution!r}"
        )
    return width, height


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the bottom camera at one resolution.

    ``fx = (W / 2) / tan(hfov / 2)``, ``fy = (H / 2) / tan(vfov / 2)`` with NAO's 60.9 x 47.6
    deg field of view; ``(cx, cy) = (W / 2, H / 2)``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def for_resolution(cls, resolution: tuple[int, int] = DEFAULT_RESOLUTION) -> Intrinsics:
        """Intrinsics at ``resolution`` (4:3 only, see :func:`check_resolution`)."""
        width, height = check_resolution(resolution)
        return cls(
            width=width,
            height=height,
            fx=(width / 2) / math.tan(BOTTOM_CAMERA.hfov / 2),
            fy=(height / 2) / math.tan(BOTTOM_CAMERA.vfov / 2),
            cx=width / 2,
            cy=height / 2,
        )

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)``."""
        return self.width, self.height

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 matrix K acting on ``(-y, -z, x)`` of camera-frame points."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def rot_x(angle: float) -> np.ndarray:
    """3x3 rotation about x by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """3x3 rotation about y by ``angle`` (rad); positive turns +x towards -z (nose down)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """3x3 rotation about z by ``angle`` (rad); positive turns +x towards +y (to the left)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose_from(
    rotation: np.ndarray, position: np.ndarray | tuple[float, float, float]
) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a position."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose


def translation(x: float, y: float, z: float) -> np.ndarray:
    """4x4 pure translation."""
    return pose_from(np.eye(3), (x, y, z))


def head_camera_pose(head_yaw: float, head_pitch: float) -> np.ndarray:
    """Pose of the bottom camera in the observer's TORSO frame for the given head joints.

    Chain (docs/nao_facts.md): torso -> HeadYaw (z axis, at z = 0.1265) -> HeadPitch (y axis, same
    origin) -> camera at (0.05071, 0, 0.01774) in Head, pitched 0.6929 rad down. Angles are
    used as given (clip to the joint limits before calling if needed).

    :param head_yaw: HeadYaw angle (rad), positive = look left.
    :param head_pitch: HeadPitch angle (rad), positive = nose down.
    """
    for name, value in (("head_yaw", head_yaw), ("head_pitch", head_pitch)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    neck = pose_from(rot_z(head_yaw), _HEAD_YAW.xyz)
    head = pose_from(rot_y(head_pitch), _HEAD_PITCH.xyz)
    cam = pose_from(rot_y(BOTTOM_CAMERA.pitch), BOTTOM_CAMERA.xyz)
    return neck @ head @ cam


def camera_pose(head_yaw: float, head_pitch: float, torso_pose: np.ndarray) -> np.ndarray:
    """Pose of the bottom camera in the WORLD, given the observer's torso pose (4x4)."""
    torso_pose = np.asarray(torso_pose, dtype=float)
    if torso_pose.shape != (4, 4):
        raise ValueError(f"torso_pose must be a 4x4 transform, got shape {torso_pose.shape}")
    return torso_pose @ head_camera_pose(head_yaw, head_pitch)


def _as_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
    return pts


def to_camera_frame(points: np.ndarray, cam_pose: np.ndarray) -> np.ndarray:
    """World points (..., 3) expressed in the camera frame (x forward, y left, z up)."""
    pts = _as_points(points)
    rot, pos = cam_pose[:3, :3], cam_pose[:3, 3]
    return (pts - pos) @ rot


def project_camera_points(
    points_camera: np.ndarray, intrinsics: Intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """Project camera-frame points (..., 3) (x forward, y left, z up); see :func:`project`."""
    pc = _as_points(points_camera)
    depth = pc[..., 0]
    safe = np.where(depth > 0, depth, np.nan)  # NaN pixels behind the camera, no warnings
    px = np.empty((*depth.shape, 2))
    px[..., 0] = intrinsics.cx - intrinsics.fx * pc[..., 1] / safe
    px[..., 1] = intrinsics.cy - intrinsics.fy * pc[..., 2] / safe
    return px, depth


def project(
    points: np.ndarray, cam_pose: np.ndarray, intrinsics: Intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """Project world points onto the image.

    ``x = cx + fx * (-y_c / x_c)``, ``y = cy + fy * (-z_c / x_c)`` for camera-frame points
    ``(x_c, y_c, z_c)``.

    :param points: world points, shape (..., 3).
    :param cam_pose: camera pose in the world (4x4), e.g. from :func:`camera_pose`.
    :param intrinsics: the camera's :class:`Intrinsics`.
    :return: ``(px, depth)``: pixel coordinates (..., 2) (x right, y down) and the depth
        ``x_c`` (...,) along the view direction. Points behind the camera (depth <= 0) get
        NaN pixels.
    """
    return project_camera_points(to_camera_frame(points, cam_pose), intrinsics)


def in_view_mask(
    px: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, margin: float = 0.0
) -> np.ndarray:
    """True where a projected point is in front of the camera and inside the image.

    :param px: pixel coordinates (..., 2) from :func:`project`.
    :param depth: depths (...,) from :func:`project`.
    :param margin: required distance to the image border in pixels (may be negative).
    """
    px = np.asarray(px, dtype=float)
    depth = np.asarray(depth, dtype=float)
    x, y = px[..., 0], px[..., 1]
    return (
        (depth > 0)
        & (x >= margin)
        & (x <= intrinsics.width - margin)
        & (y >= margin)
        & (y <= intrinsics.height - margin)
    )


# OpenGL eye frame (x right, y up, looking along -z) from NAO's camera frame.
_GL_FROM_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def view_matrix(cam_pose: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major, 16 floats, as PyBullet's getCameraImage takes it)."""
    cam_pose = np.asarray(cam_pose, dtype=float)
    rot, pos = cam_pose[:3, :3], cam_pose[:3, 3]
    view = np.eye(4)
    view[:3, :3] = _GL_FROM_CAMERA @ rot.T
    view[:3, 3] = -view[:3, :3] @ pos
    return view.T.reshape(-1).tolist()


def projection_matrix(
    intrinsics: Intrinsics,
    near: float = 0.01,
    far: float = 5.0,
    pixel_shift: tuple[float, float] = (0.0, 0.0),
) -> list[float]:
    """OpenGL projection matrix (column-major, 16 floats) with exactly these intrinsics.

    Built from ``fx, fy, cx, cy`` rather than one field-of-view angle so the rendered image
    and :func:`project` agree to the rasteriser's precision.

    :param pixel_shift: (dx, dy) pixels added to the principal point (dy in the image's
        top-down y) for the matrix only, to compensate a rasteriser that samples pixels at
        integer rather than half-integer coordinates.
    """
    if not 0 < near < far:
        raise ValueError(f"need 0 < near < far, got near={near!r}, far={far!r}")
    w, h = intrinsics.width, intrinsics.height
    cx, cy = intrinsics.cx + pixel_shift[0], intrinsics.cy + pixel_shift[1]
    proj = np.zeros((4, 4))
    proj[0, 0] = 2 * intrinsics.fx / w
    proj[1, 1] = 2 * intrinsics.fy / h
    proj[0, 2] = 1 - 2 * cx / w
    proj[1, 2] = 2 * cy / h - 1
    proj[2, 2] = -(far + near) / (far - near)
    proj[2, 3] = -2 * far * near / (far - near)
    proj[3, 2] = -1.0
    return proj.T.reshape(-1).tolist()

"""The PyBullet scene: the box, the presenter, the observer, the ball and the occluder.

One :class:`NaoScene` owns one :class:`~nao_observe_env.sim.client.BulletClient` (DIRECT mode).
Geometry comes from :mod:`nao_observe_env.geometry.layout`, the camera from
:mod:`nao_observe_env.geometry.camera`, so the rendered image and the analytic projection share one
camera model. Scene colours are chosen so that only the ball passes the vision's colour
filters: robots white / dark grey, box grey-blue, floor grey, occluder blue.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from nao_observe_env.geometry.camera import (
    DEFAULT_RESOLUTION,
    Intrinsics,
    in_view_mask,
    project_camera_points,
    projection_matrix,
    to_camera_frame,
    view_matrix,
)
from nao_observe_env.geometry.colours import COLOURS
from nao_observe_env.geometry.episode import OCCLUDER_HALF_EXTENTS
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT, SceneLayout
from nao_observe_env.geometry.nao_facts import HEAD_JOINTS
from nao_observe_env.sim.client import BulletClient
from nao_observe_env.sim.robot import NaoRobot

__all__ = ["SCENE_COLOURS", "BallView", "NaoScene"]

#: RGBA of the non-ball bodies (none passes a colour filter).
SCENE_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "floor": (0.55, 0.55, 0.55, 1.0),
    "wall": (0.55, 0.6, 0.7, 1.0),
    "occluder": (0.2, 0.3, 0.75, 1.0),
}
#: TinyRenderer samples pixel (i, j) at integer window coordinates (origin bottom-left),
#: not at pixel centres; this principal-point shift (pixels; x right, y down) makes its
#: images match :func:`nao_observe_env.geometry.camera.project`'s continuous pixel convention
#: (measured: without it, centroids sit +0.5 px in x and -0.5 px in y).
TINY_RENDERER_PIXEL_SHIFT: tuple[float, float] = (-0.5, 0.5)
_WALL = 0.01  # wall thickness (m)
# Rim directions of the ball's silhouette sampled by the visibility rays (fractions of r).
_RIM = 0.85


@dataclass(frozen=True)
class BallView:
    """Where the ball is in the observer's image and whether it can be seen.

    :param px: projected centre (x, y) in pixels (NaN behind the camera).
    :param uv: the same as ``(x / W, y / H)``.
    :param in_image: the centre projects inside the image (in front of the camera).
    :param occluded: the line of sight to the centre is blocked by another body.
    :param fully_visible: the whole ball is inside the image and no ray is blocked.
    :param camera_point: the ball centre in the camera frame (x forward, y left, z up).
    """

    px: np.ndarray
    uv: np.ndarray
    in_image: bool
    occluded: bool
    fully_visible: bool
    camera_point: np.ndarray

    @property
    def visible(self) -> bool:
        """In the image and not occluded."""
        return self.in_image and not self.occluded


class NaoScene:
    """The paper's scene in PyBullet.

    :param resolution: observer camera image size, 4:3 only.
    :param layout: the scene layout.
    """

    def __init__(
        self,
        resolution: tuple[int, int] = DEFAULT_RESOLUTION,
        layout: SceneLayout = DEFAULT_LAYOUT,
    ) -> None:
        self.intrinsics = Intrinsics.for_resolution(resolution)
        self.layout = layout
        self.client = BulletClient()
        try:
            self._build()
        except Exception:
            self.client.close()
            raise
        self._projection = projection_matrix(
            self.intrinsics, near=0.02, far=3.0, pixel_shift=TINY_RENDERER_PIXEL_SHIFT
        )
        self._light = self._light_direction()
        self.head = (layout.initial_head_yaw, layout.initial_head_pitch)
        self._camera_cache: tuple[tuple[float, float] | None, np.ndarray] = (None, np.eye(4))
        self.observer.set_head(*self.head)
        self._colour: str | None = None
        self.initial_state = self.client.save_state()

    def _build(self) -> None:
        c, lay = self.client, self.layout
        cx, cy = lay.box_centre[:2]
        half_l, half_w = lay.box_length / 2, lay.box_width / 2
        c.create_shape_body(
            "floor",
            "box",
            (half_l + _WALL, half_w + _WALL, 0.005),
            (cx, cy, -0.005),
            SCENE_COLOURS["floor"],
        )
        h = lay.box_wall_height / 2
        for name, size, pos in (
            ("wall_back", (_WALL / 2, half_w, h), (cx - half_l - _WALL / 2, cy, h)),
            ("wall_front", (_WALL / 2, half_w, h), (cx + half_l + _WALL / 2, cy, h)),
            ("wall_left", (half_l, _WALL / 2, h), (cx, cy + half_w + _WALL / 2, h)),
            ("wall_right", (half_l, _WALL / 2, h), (cx, cy - half_w - _WALL / 2, h)),
        ):
            c.create_shape_body(name, "box", size, pos, SCENE_COLOURS["wall"])
        self.presenter = NaoRobot(c, "presenter", lay.presenter_torso_pose)
        self.observer = NaoRobot(c, "observer", lay.observer_torso_pose)
        self.ball_id = c.create_shape_body(
            "ball",
            "sphere",
            lay.ball_radius,
            lay.presenter_to_world([0.18, -0.12, 0.1]),
            COLOURS["yellow"].rgba,
        )
        self.occluder_id = c.create_shape_body(
            "occluder", "box", OCCLUDER_HALF_EXTENTS, (0.0, 1.0, 0.4), SCENE_COLOURS["occluder"]
        )
        # The ball and the screen are placed kinematically: no contact forces on the arm.
        for body in (self.ball_id, self.occluder_id):
            c.disable_collisions(body, self.presenter.body_id)

    def _light_direction(self) -> list[float]:
        """Light from behind and above the observer, so the ball's visible side is lit."""
        cam = self.layout.observer_camera_pose()[:3, 3]
        target = self.layout.presenter_torso_pose[:3, 3]
        d = cam - target + np.array([0.0, 0.0, 0.3])
        return (d / np.linalg.norm(d)).tolist()

    # -- state ---------------------------------------------------------------------------
    def restore(self) -> None:
        """Return to the state right after construction (velocities included)."""
        self.client.restore_state(self.initial_state)
        self._colour = None
        self.head = (self.layout.initial_head_yaw, self.layout.initial_head_pitch)

    def set_head(self, yaw: float, pitch: float, *, sync: bool = True) -> None:
        """Set the observer's head; ``sync=False`` only records it (no simulator call)."""
        self.head = (float(yaw), float(pitch))
        if sync:
            self.observer.set_head(*self.head)

    def set_ball(self, position: Sequence[float]) -> None:
        """Place the ball's centre."""
        self.client.set_base_pose(self.ball_id, position)

    def set_ball_colour(self, colour: str) -> None:
        """Colour the ball (no call when unchanged)."""
        if colour != self._colour:
            self.client.set_colour(self.ball_id, COLOURS[colour].rgba)
            self._colour = colour

    def set_occluder(self, position: Sequence[float]) -> None:
        """Place the occluding screen's centre."""
        self.client.set_base_pose(self.occluder_id, position)

    # -- sensing -------------------------------------------------------------------------
    def camera_pose(self) -> np.ndarray:
        """World pose (4x4) of the observer's bottom camera at the current head (cached)."""
        if self._camera_cache[0] != self.head:
            self._camera_cache = (self.head, self.layout.observer_camera_pose(*self.head))
        return self._camera_cache[1]

    def render(self) -> np.ndarray:
        """The observer's bottom-camera image, uint8 RGB (H, W, 3)."""
        self.observer.set_head(*self.head)
        return self.client.render(
            self.intrinsics.width,
            self.intrinsics.height,
            view_matrix(self.camera_pose()),
            self._projection,
            self._light,
        )

    def render_scene(
        self,
        width: int = 640,
        height: int = 480,
        eye: Sequence[float] = (0.7, -0.75, 0.75),
        target: Sequence[float] = (-0.08, -0.04, 0.32),
    ) -> np.ndarray:
        """A third-person view of the whole scene (uint8 RGB), from ``eye`` towards
        ``target`` (world, m); the default looks at both robots from their side and above."""
        eye_v, target_v = np.asarray(eye, float), np.asarray(target, float)
        forward = target_v - eye_v
        forward /= np.linalg.norm(forward)
        left = np.cross([0.0, 0.0, 1.0], forward)
        left /= np.linalg.norm(left)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([forward, left, np.cross(forward, left)], axis=1)
        pose[:3, 3] = eye_v
        self.observer.set_head(*self.head)
        intr = Intrinsics.for_resolution((width, height))
        return self.client.render(
            width,
            height,
            view_matrix(pose),
            projection_matrix(intr, near=0.05, far=4.0),
            self._light,
        )

    def view_ball(self, ball: np.ndarray) -> BallView:
        """Project the ball centre and ray-test its line of sight (analytic vision path).

        Five rays from the camera: to the centre and to four points offset by 0.85 r along the
        camera's y and z axes (all inside the ball's silhouette); a ray that first hits
        anything but the ball is blocked. ``occluded`` refers to the centre ray.
        """
        cam = self.camera_pose()
        rot, origin = cam[:3, :3], cam[:3, 3]
        ball = np.asarray(ball, dtype=float)
        intr, r = self.intrinsics, self.layout.ball_radius
        pc = to_camera_frame(ball, cam)
        px, depth = project_camera_points(pc, intr)
        radius_px = intr.fx * r / depth if depth > 0 else np.inf
        rel = ball - origin
        offsets = _RIM * r * np.array([np.zeros(3), rot[:, 1], -rot[:, 1], rot[:, 2], -rot[:, 2]])
        dirs = rel + offsets
        lengths = np.sqrt(np.einsum("ij,ij->i", dirs, dirs))
        ends = origin + dirs * ((lengths[0] + r) / lengths)[:, None]
        hits = self.client.ray_test(np.broadcast_to(origin, (5, 3)), ends)
        free = [h.body in ("ball", None) for h in hits]
        in_image = bool(in_view_mask(px, depth, intr))
        whole_in = bool(in_view_mask(px, depth, intr, margin=radius_px + 1))
        return BallView(
            px=px,
            uv=px / np.array([intr.width, intr.height], dtype=float),
            in_image=in_image,
            occluded=not free[0],
            fully_visible=whole_in and all(free),
            camera_point=pc,
        )

    @staticmethod
    def head_limits() -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) limits of (HeadYaw, HeadPitch)."""
        return (np.array([j.lower for j in HEAD_JOINTS]), np.array([j.upper for j in HEAD_JOINTS]))

    def close(self) -> None:
        """Disconnect the simulator."""
        self.client.close()

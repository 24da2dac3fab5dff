"""The scene layout in one place (pure numpy; no simulator import).

Paper "Results": two NAOs "placed face-to-face in a rectangle box of 61.5cm x 19.2cm". A NAO
is ~27 cm wide at the shoulders, so 19.2 cm cannot be the box's width: it is read as the wall
height; the width (not given) is chosen here. World frame: x along the box (presenter at the
-x end facing +x, observer at the +x end facing -x), z up, the floor at z = 0.

Distances ("carefully adjusted so that the observer was able to keep track of movement
trajectories in its visual field"): the torsos stand ``torso_distance`` = 0.48 m apart on the
box's long axis, centred in the box, each 6.75 cm from its end wall. The observer, facing the
presenter, stands offset sideways by ``observer_y`` = -12 cm, in front of the presenter's
RIGHT hand, so that its straight-ahead view (HeadYaw 0) points at the centre of the mapped
curves; the ball is then ~0.26 m from its bottom camera. Its head starts tilted up by
HeadPitch ``initial_head_pitch`` = -0.45 rad, which centres the curves vertically (v from 0.34
to 0.63; u from 0.16 to 0.83 for the widest, the cosine). At that pose every registered curve
(cosine, square, circle) stays inside a 160x120 image with the whole ball plus 5 px of
margin (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nao_observe_env.geometry.camera import camera_pose, pose_from, rot_z
from nao_observe_env.geometry.nao_facts import BALL_DIAMETER, TORSO_HEIGHT
from nao_observe_env.geometry.primitives import DEFAULT_REACH

__all__ = ["DEFAULT_LAYOUT", "SceneLayout"]


@dataclass(frozen=True)
class SceneLayout:
    """Where the box, the two robots and the observer's head start.

    :param box_length: inner length of the box along x (m), the paper's 61.5 cm.
    :param box_wall_height: wall height (m), the paper's 19.2 cm (read as height).
    :param box_width: inner width along y (m), chosen (not in the paper).
    :param torso_distance: distance between the two torso origins along x (m).
    :param observer_y: lateral (world y) position of the observer's torso (m); the
        presenter's torso is at y = 0.
    :param torso_height: torso origin above the floor (m), NAO "Stand" posture.
    :param initial_head_yaw: observer HeadYaw at the start of an episode (rad).
    :param initial_head_pitch: observer HeadPitch at the start (rad); negative = tilted up.
    :param ball_radius: the ball's radius (m), half the paper's 3.8 cm.
    """

    box_length: float = 0.615
    box_wall_height: float = 0.192
    box_width: float = 0.46
    torso_distance: float = 0.48
    observer_y: float = DEFAULT_REACH.centre_reach[0]
    torso_height: float = TORSO_HEIGHT
    initial_head_yaw: float = 0.0
    initial_head_pitch: float = -0.45
    ball_radius: float = BALL_DIAMETER / 2

    @property
    def box_centre(self) -> np.ndarray:
        """Centre of the box floor in the world (m): midway between the robots."""
        return np.array([0.0, self.observer_y / 2, 0.0])

    @property
    def presenter_torso_pose(self) -> np.ndarray:
        """Presenter torso frame -> world (4x4): at x = -torso_distance / 2, facing +x."""
        return pose_from(np.eye(3), (-self.torso_distance / 2, 0.0, self.torso_height))

    @property
    def observer_torso_pose(self) -> np.ndarray:
        """Observer torso frame -> world (4x4): at x = +torso_distance / 2, facing -x."""
        return pose_from(
            rot_z(np.pi), (self.torso_distance / 2, self.observer_y, self.torso_height)
        )

    def presenter_to_world(self, points: np.ndarray) -> np.ndarray:
        """Map (..., 3) points from the presenter's torso frame to the world."""
        pts = np.asarray(points, dtype=float)
        if pts.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
        pose = self.presenter_torso_pose
        return pts @ pose[:3, :3].T + pose[:3, 3]

    def observer_camera_pose(
        self, head_yaw: float | None = None, head_pitch: float | None = None
    ) -> np.ndarray:
        """World pose (4x4) of the observer's bottom camera; defaults to the initial head."""
        yaw = self.initial_head_yaw if head_yaw is None else head_yaw
        pitch = self.initial_head_pitch if head_pitch is None else head_pitch
        return camera_pose(yaw, pitch, self.observer_torso_pose)


#: The layout the simulator and the analytic path use.
DEFAULT_LAYOUT = SceneLayout()

"""Analytic observations: the paper's curves seen through the observer's camera (pure numpy).

This is the simulator-free path the model's paper reproduction uses: motion primitive ->
reach mapping + 3-D presenter noise -> world (scene layout) -> projection in the observer's
bottom camera at its initial head pose. The simulator uses the same modules, so its rendered
observations agree with these (see the tests).
"""

from __future__ import annotations

import numpy as np

from nao_observe_env.geometry.camera import Intrinsics, in_view_mask, project
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT, SceneLayout
from nao_observe_env.geometry.primitives import DEFAULT_REACH, ReachMapping, sample_path

__all__ = ["observe_trajectory"]


def observe_trajectory(
    primitive: str,
    *,
    timing: str = "paper",
    dt: float = 0.2,
    loops: int = 1,
    noise_std: float = 0.003,
    rng: np.random.Generator | None = None,
    resolution: tuple[int, int] = (160, 120),
    speed: float = 1.0,
    t0: float = 0.0,
    layout: SceneLayout = DEFAULT_LAYOUT,
    reach: ReachMapping = DEFAULT_REACH,
) -> tuple[np.ndarray, np.ndarray]:
    """The ball centre of a primitive as the observer's bottom camera sees it.

    :param primitive: a registered primitive name ("cosine", "square", "circle", ...).
    :param timing: "paper" (20 waypoints a loop, 4 s each) or "smooth"; see
        :func:`nao_observe_env.geometry.primitives.sample_path`.
    :param dt: sampling period (s), the paper's 0.2 s.
    :param loops: number of loops of the curve.
    :param noise_std: presenter noise (m) in 3-D on the hand's positions (per waypoint, blended
        smoothly, plus a small per-sample jitter), not noise on the image samples.
    :param rng: random generator for the noise; a fresh unseeded one if ``None``.
    :param resolution: 4:3 image size (width, height).
    :param speed: divides every presenter duration (a faster movement).
    :param t0: time of the first sample (s).
    :param layout: scene layout (robots, initial head pose).
    :param reach: mapping of the paper's coordinates into the arm's reach.
    :return: ``(uv, in_view)``: ``uv`` (T, 2) float64 with ``u = x / W``, ``v = y / H`` of the
        projected ball centre at the initial head pose, and ``in_view`` (T,) bool (in front of
        the camera and inside the image).
    """
    intr = Intrinsics.for_resolution(resolution)
    if noise_std > 0 and rng is None:
        rng = np.random.default_rng()
    positions = sample_path(
        primitive,
        timing=timing,
        dt=dt,
        loops=loops,
        speed=speed,
        t0=t0,
        reach=reach,
        noise_std=noise_std,
        rng=rng,
    )
    px, depth = project(layout.presenter_to_world(positions), layout.observer_camera_pose(), intr)
    in_view = in_view_mask(px, depth, intr)
    uv = px / np.array([intr.width, intr.height], dtype=float)
    return uv, in_view

"""The gaze-invariant frame: round trips, and agreement with a head-still recording."""

from __future__ import annotations

import numpy as np
import pytest

from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.gaze import camera_poses, from_reference, to_reference
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT


def test_camera_poses_match_the_camera_model() -> None:
    heads = np.array([[0.3, -0.2], [0.0, -0.45], [-1.0, 0.4]])
    rot, pos = camera_poses(heads)
    for i, (yaw, pitch) in enumerate(heads):
        pose = DEFAULT_LAYOUT.observer_camera_pose(yaw, pitch)
        np.testing.assert_allclose(rot[i], pose[:3, :3], atol=1e-12)
        np.testing.assert_allclose(pos[i], pose[:3, 3], atol=1e-12)


def test_round_trip_and_broadcasting() -> None:
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 1, (500, 2))
    head = rng.uniform([-0.5, -0.6], [0.5, 0.3], (500, 2))
    back = from_reference(to_reference(uv, head), head)
    ok = np.isfinite(back).all(axis=1)
    assert ok.mean() > 0.95
    np.testing.assert_allclose(back[ok], uv[ok], atol=1e-9)
    one_head = to_reference(uv[:7], head[0])  # (7, 2) against (2,)
    assert one_head.shape == (7, 2)
    np.testing.assert_allclose(one_head[3], to_reference(uv[3], head[0]), atol=1e-12)
    ref = np.array([DEFAULT_LAYOUT.initial_head_yaw, DEFAULT_LAYOUT.initial_head_pitch])
    np.testing.assert_allclose(to_reference(uv, ref), uv, atol=1e-12)  # identity at the pose


def test_rays_that_miss_the_plane_are_nan() -> None:
    # a ray pointing away from the plane (head turned round to the side) never meets it
    out = to_reference(np.array([0.5, 0.5]), np.array([2.0, 0.0]))
    assert np.isnan(out).all()
    with pytest.raises(ValueError, match="uv must have shape"):
        to_reference(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="head must have shape"):
        to_reference(np.zeros(2), np.zeros(3))


@pytest.mark.parametrize("primitive", ["cosine", "square"])
def test_scripted_head_motion_maps_onto_the_head_still_recording(primitive: str) -> None:
    """Same seeded episode, head moving (yaw 0.15 rad sinusoid + pitch wobble) vs still:
    the moving camera's ball coordinates mapped to the reference frame agree to 0.5 px."""
    moving = NaoObserveEnv(vision="analytic")
    still = NaoObserveEnv(vision="analytic")
    moving.reset(seed=3, options={"primitive": primitive})
    still.reset(seed=3, options={"primitive": primitive})
    worst, yaws = 0.0, []
    try:
        for k in range(200):
            t = (k + 1) * moving.dt
            want = np.array([0.15 * np.sin(2 * np.pi * t / 20), -0.45 + 0.1 * np.sin(t)])
            action = np.clip((want - np.array(moving._scene.head)) / moving.dt, -1, 1)
            _, _, _, _, a = moving.step(action.astype(np.float32))
            _, _, _, _, b = still.step(np.zeros(2, np.float32))
            ref = to_reference(a["ball_uv"], a["head"])
            worst = max(worst, float(np.abs((ref - b["ball_uv"]) * [160, 120]).max()))
            yaws.append(a["head"][0])
        assert np.ptp(yaws) > 0.25  # the head did move
    finally:
        moving.close()
        still.close()
    assert worst <= 0.5

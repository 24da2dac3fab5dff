"""The PyBullet scene: robot model, camera mount, occluder and violations."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from nao_observe_env.episode import (
    JUMP_OFF_M,
    OcclusionWindow,
    parse_occlusion,
    plan_episode,
    random_windows,
)
from nao_observe_env.kinematics import ARM_LOWER, ARM_UPPER, ball_positions
from nao_observe_env.layout import DEFAULT_LAYOUT
from nao_observe_env.nao_facts import BOTTOM_CAMERA, JOINTS
from nao_observe_env.robot import nao_urdf
from nao_observe_env.scene import NaoScene


@pytest.fixture(scope="module")
def scene() -> Iterator[NaoScene]:
    sc = NaoScene((160, 120))
    yield sc
    sc.close()


def test_urdf_has_nao_joints_and_limits() -> None:
    text = nao_urdf()
    for name, spec in JOINTS.items():
        assert f'<joint name="{name}"' in text
        if spec.axis is not None:
            assert f'lower="{spec.lower}" upper="{spec.upper}"' in text
    assert "mesh" not in text


def test_simulated_arm_matches_numpy_kinematics(scene: NaoScene) -> None:
    rng = np.random.default_rng(0)
    for q in rng.uniform(ARM_LOWER, ARM_UPPER, (5, 5)):
        scene.presenter.set_arm(q)
        expected = DEFAULT_LAYOUT.presenter_to_world(ball_positions(q[None]))[0]
        assert np.allclose(scene.presenter.ball_position(), expected, atol=1e-6)


def test_camera_mount_matches_camera_model(scene: NaoScene) -> None:
    scene.set_head(0.4, -0.3)
    scene.observer.set_head(0.4, -0.3)
    pos, rot = scene.observer.link_world_pose("Head")
    cam = scene.camera_pose()
    assert np.allclose(pos + rot @ np.array(BOTTOM_CAMERA.xyz), cam[:3, 3], atol=1e-6)
    scene.restore()
    assert scene.head == (DEFAULT_LAYOUT.initial_head_yaw, DEFAULT_LAYOUT.initial_head_pitch)


def _plan(**kw: object):
    return plan_episode(
        "circle",
        0,
        n_colours=2,
        rng=np.random.default_rng(5),
        layout=DEFAULT_LAYOUT,
        timing="smooth",
        **kw,
    )


def test_occluder_hides_the_ball_only_in_its_window(scene: NaoScene) -> None:
    plan = _plan(occlusion=[(4.0, 7.0)])
    hidden, screen_px = [], []
    for k in range(plan.n_steps):
        scene.presenter.set_arm(plan.arm_q[k])
        scene.set_ball(plan.ball[k])
        scene.set_occluder(plan.occluder[k])
        hidden.append(scene.view_ball(plan.ball[k]).occluded)
        if k % 5 == 0:
            hsv = cv2.cvtColor(scene.render(), cv2.COLOR_RGB2HSV)
            blue = (hsv[..., 0] > 100) & (hsv[..., 1] > 150)  # the screen's colour
            screen_px.append((plan.occluder_out[k], int(blue.sum())))
    hidden = np.array(hidden)
    t = plan.times
    assert hidden[(t >= 4.4) & (t <= 6.6)].all()
    assert not hidden[(t <= 3.8) | (t >= 7.2)].any()
    assert plan.occluder_out[t < 4.0].all() and not plan.occluder_out[(t > 4) & (t < 7)].any()
    # The parked screen is out of the initial view; in its window it fills part of the image.
    assert all(n == 0 for out, n in screen_px if out)
    assert any(n > 500 for out, n in screen_px if not out)


def test_violations_while_hidden() -> None:
    base = _plan(occlusion=[(4.0, 7.0)])
    colour = _plan(occlusion=[(4.0, 7.0)], violation="colour")
    step = colour.violation_step
    assert colour.times[step] == pytest.approx(5.6)
    assert (colour.colour_index[:step] == 0).all() and (colour.colour_index[step:] == 1).all()
    jump = _plan(occlusion=[(4.0, 7.0)], violation="jump_curve")
    assert np.allclose(jump.ball[:step], base.ball[:step])
    assert np.linalg.norm(jump.ball[step] - base.ball[step]) > 0.02
    off = _plan(occlusion=[(4.0, 7.0)], violation="jump_off")
    dz = off.ball[step:, 2] - base.ball[step:, 2]
    assert np.allclose(np.abs(dz), JUMP_OFF_M, atol=2e-3)
    with pytest.raises(ValueError, match="occlusion"):
        _plan(violation="colour")
    with pytest.raises(ValueError, match="violation"):
        _plan(occlusion="random", violation="teleport")


def test_occlusion_parsing() -> None:
    rng = np.random.default_rng(0)
    assert parse_occlusion(None, 80.0, rng) == [] and parse_occlusion("none", 80.0, rng) == []
    wins = random_windows(80.0, rng)
    assert len(wins) == 2 and all(2.0 <= w.end_s - w.start_s <= 4.0 for w in wins)
    assert all(0 < w.start_s and w.end_s < 80 for w in wins)
    assert parse_occlusion([(1.0, 3.0)], 10.0, rng)[0].end_s == 3.0
    for bad in ("sometimes", [(3.0, 1.0)], [(1.0, 3.0), (2.0, 4.0)], [("a",)], 5):
        with pytest.raises(ValueError, match="occlusion"):
            parse_occlusion(bad, 10.0, rng)
    with pytest.raises(ValueError, match="occlusion window"):
        OcclusionWindow(-1.0, 2.0)

"""The PyBullet scene: robot model, camera mount, occluder and violations."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from nao_observe_env.geometry.episode import (
    JUMP_OFF_M,
    OCCLUDER_HALF_EXTENTS,
    VIOLATIONS,
    OcclusionWindow,
    parse_occlusion,
    plan_episode,
    random_windows,
    violation_step,
)
from nao_observe_env.geometry.kinematics import ARM_LOWER, ARM_UPPER, ball_positions
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA, JOINTS
from nao_observe_env.sim.robot import nao_urdf
from nao_observe_env.sim.scene import NaoScene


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
    for bad in ("sometimes", [(3.0, 1.0)], [(1.0, 3.0), (2.0, 4.0)], [("a",)], 5, [(8.0, 11.0)]):
        with pytest.raises(ValueError, match="occlusion"):
            parse_occlusion(bad, 10.0, rng)
    with pytest.raises(ValueError, match="occlusion window"):
        OcclusionWindow(-1.0, 2.0)


def _silhouette_behind_screen(plan, k: int) -> bool:
    """Independent geometry: do the rays to 24 points of the ball's silhouette rim (seen from
    the initial camera) all pass through the screen's rectangle?"""
    cam = DEFAULT_LAYOUT.observer_camera_pose()[:3, 3]
    rel = plan.ball[k] - cam
    dist = np.linalg.norm(rel)
    d = rel / dist
    a = np.cross(d, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    alpha = math.asin(DEFAULT_LAYOUT.ball_radius / dist)
    phi = np.linspace(0, 2 * math.pi, 24, endpoint=False)[:, None]
    rays = math.cos(alpha) * d + math.sin(alpha) * (np.cos(phi) * a + np.sin(phi) * b)
    screen = plan.occluder[k]
    hits = cam + rays * ((screen[0] - cam[0]) / rays[:, 0])[:, None]
    half = np.array(OCCLUDER_HALF_EXTENTS[1:])
    return bool((np.abs(hits[:, 1:] - screen[1:]) <= half).all())


@pytest.mark.parametrize("timing", ["smooth", "paper"])
@pytest.mark.parametrize("violation", VIOLATIONS)
def test_screen_hides_the_whole_ball_at_covered_steps(timing: str, violation: str) -> None:
    for primitive, seed, speed in itertools.product(
        ("cosine", "square", "circle"), (1, 2), (1.0, 2.0)
    ):
        plan = plan_episode(
            primitive,
            0,
            n_colours=2,
            rng=np.random.default_rng(seed),
            layout=DEFAULT_LAYOUT,
            timing=timing,
            speed=speed,
            occlusion="random",
            violation=violation,
        )
        for w in plan.windows:
            steps = np.flatnonzero(w.covered(plan.times))
            assert steps.size >= 1
            assert all(_silhouette_behind_screen(plan, k) for k in steps), (primitive, seed, w)
        v = plan.violation_step
        if violation != "none":
            assert plan.windows[0].covered(plan.times)[[v - 1, v]].all()


def test_violation_step_between_covered_steps() -> None:
    times = np.round(0.2 * np.arange(80), 9)
    assert violation_step([OcclusionWindow(4.0, 7.0)], times, "colour") == 28  # 5.6 s
    assert violation_step([OcclusionWindow(4.0, 7.0)], times, "none") == -1
    # Two covered steps (1.2, 1.4 s): the violation is at the second.
    assert violation_step([OcclusionWindow(1.0, 1.6, 0.2)], times, "colour") == 7
    with pytest.raises(ValueError, match="two consecutive"):
        violation_step([OcclusionWindow(1.0, 1.5, 0.5 / 3)], times, "jump_off")
    with pytest.raises(ValueError, match="at no step"):
        violation_step([OcclusionWindow(1.01, 1.19, 0.05)], times, "none")
    with pytest.raises(ValueError, match="needs an occlusion window"):
        violation_step([], times, "colour")


def test_plan_rejects_windows_that_cannot_hide_the_ball() -> None:
    with pytest.raises(ValueError, match=r"does not fit the episode, which lasts 16 s"):
        _plan(occlusion=[(20.0, 25.0)], violation="colour")
    with pytest.raises(ValueError, match="shorter window"):
        plan_episode(
            "cosine",
            0,
            n_colours=2,
            rng=np.random.default_rng(0),
            layout=DEFAULT_LAYOUT,
            timing="smooth",
            occlusion=[(1.0, 12.0)],
        )
    plan = _plan(occlusion=np.array([[4.0, 7.0]]), violation="jump_off")
    assert plan.windows == (OcclusionWindow(4.0, 7.0),)


def test_dropped_client_disconnects() -> None:
    import gc

    import pybullet as p

    from nao_observe_env.sim.client import BulletClient

    client = BulletClient()
    cid = client.id
    assert p.isConnected(physicsClientId=cid)
    del client
    gc.collect()
    assert not p.isConnected(physicsClientId=cid)
    closed = BulletClient()
    closed.close()
    closed.close()  # idempotent
    assert not closed.connected
    with pytest.raises(ValueError, match="time_step"):
        BulletClient(time_step=0.0)

"""The vision pipeline on rendered frames against the analytic projection."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from nao_observe_env.geometry.colours import COLOURS, get_colour
from nao_observe_env.geometry.episode import plan_episode
from nao_observe_env.sim.scene import NaoScene
from nao_observe_env.vision.detector import Detection, detect, draw_detections, encode

FILTERS = list(COLOURS.values())


@pytest.fixture(scope="module")
def scene() -> Iterator[NaoScene]:
    sc = NaoScene((160, 120))
    yield sc
    sc.close()


def _show(scene: NaoScene, q: np.ndarray, ball: np.ndarray, colour: str) -> np.ndarray:
    scene.presenter.set_arm(q)
    scene.set_ball(ball)
    scene.set_ball_colour(colour)
    return scene.render()


@pytest.mark.parametrize("primitive", ["cosine", "square", "circle"])
def test_rendered_centroid_matches_projection(scene: NaoScene, primitive: str) -> None:
    plan = plan_episode(
        primitive,
        0,
        n_colours=2,
        rng=np.random.default_rng(0),
        layout=scene.layout,
        timing="smooth",
    )
    errors = []
    for k in range(0, plan.n_steps, 4):
        for c, name in enumerate(COLOURS):
            img = _show(scene, plan.arm_q[k], plan.ball[k], name)
            view = scene.view_ball(plan.ball[k])
            assert view.fully_visible
            dets = detect(img, FILTERS)
            assert dets[c].found and not dets[1 - c].found
            errors.append(np.hypot(dets[c].x - view.px[0], dets[c].y - view.px[1]))
    assert max(errors) < 1.0, max(errors)


def test_no_other_body_passes_a_filter(scene: NaoScene) -> None:
    scene.set_ball((5.0, 5.0, -5.0))  # far away, out of view
    for yaw, pitch in [(0.0, -0.45), (0.6, 0.0), (-0.6, 0.3), (0.0, -0.67)]:
        scene.set_head(yaw, pitch)
        img = scene.render()
        assert [d.area for d in detect(img, FILTERS, min_area=1)] == [0, 0]
    scene.set_occluder(scene.layout.presenter_to_world([0.25, -0.12, 0.1]))
    scene.set_head(scene.layout.initial_head_yaw, scene.layout.initial_head_pitch)
    assert [d.area for d in detect(scene.render(), FILTERS, min_area=1)] == [0, 0]


def test_encoding_layers() -> None:
    dets = [Detection(False, np.nan, np.nan, 0), Detection(True, 40.0, 30.0, 50)]
    assert np.array_equal(encode(dets, 160, 120), np.array([0, 0, 0.25, 0.25], np.float32))


def test_draw_and_bad_input() -> None:
    img = np.full((120, 160, 3), 255, np.uint8)
    out = draw_detections(img, [Detection(True, 80.0, 60.0, 10)], FILTERS[:1])
    assert out.shape == img.shape and (out != img).any() and (img == 255).all()
    with pytest.raises(ValueError, match="image"):
        detect(img.astype(np.float32), FILTERS)
    with pytest.raises(ValueError, match="known colours"):
        get_colour("red")

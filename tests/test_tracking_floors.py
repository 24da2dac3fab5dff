"""The tracking floors (benchmarks.common.floors): aimed where the plan says, on its twin."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from benchmarks.common.floors import (
    FAMILY_REFERENCES,
    FLOORS,
    AimAt,
    AimAtFilter,
    family_movements,
    floors,
    noise_free_paths,
    recorded_paths,
)
from nao_observe_env.geometry.primitives import DEFAULT_REACH, get_primitive, is_closed
from nao_observe_env.wrappers.pretrained import find_forward_model, read_metadata

ID = "nao_observe_env:NaoObserveTracking-v0"
LONG = "nao_observe_env:NaoObserveTrackingLong-v0"


def test_aiming_one_step_behind_the_plan_sees_the_ball_where_the_env_does() -> None:
    # path[k + 1] = the ball at step k: the aimed observation is the env's true projection of
    # the present ball, in the camera as the head has turned
    env = AimAt(
        gym.make(ID, vision="analytic"),
        lambda e: np.vstack((e.unwrapped.plan.ball[:1], e.unwrapped.plan.ball)),
    )
    try:
        obs, info = env.reset(seed=3)
        for action in ([0.0, 0.0], [0.5, -0.3], [-0.2, 0.4]):
            np.testing.assert_allclose(obs[0:2], info["ball_uv"], atol=1e-9)
            assert obs[4] == 1.0 and obs[5] == 0.0 and not obs[2:4].any()
            obs, *_, info = env.step(np.array(action, dtype=np.float32))
        assert np.any(info["head"] != 0.0)
    finally:
        env.close()


def test_the_noise_free_twin_is_the_same_episode_without_the_noise() -> None:
    noisy, twin = gym.make(ID, vision="analytic"), gym.make(ID, vision="analytic", noise_std=0.0)
    try:
        path = noise_free_paths(twin)
        noisy.reset(seed=11)
        clean = path(noisy)
        stray = np.linalg.norm(noisy.unwrapped.plan.ball - clean, axis=1)
        assert 0 < stray.mean() < 0.01  # millimetres of presenter noise, no other movement
        # a noise-free env is its own twin, step for step
        twin.reset(seed=11)
        np.testing.assert_array_equal(path(twin), twin.unwrapped.plan.ball)
    finally:
        noisy.close(), twin.close()


def test_a_twin_of_another_movement_is_refused() -> None:
    noisy = gym.make(ID, vision="analytic", primitives=("cosine",))
    twin = gym.make(ID, vision="analytic", noise_std=0.0, primitives=("square",))
    try:
        noisy.reset(seed=0)
        with pytest.raises(ValueError, match="the noise-free twin of episode seed 0 is another"):
            noise_free_paths(twin)(noisy)
    finally:
        noisy.close(), twin.close()


def test_the_floors_are_ordered_and_bootstrapped_over_the_episodes() -> None:
    found = floors("NaoObserveTracking-v0", 3, 30_000)
    assert list(found) == list(FLOORS)
    for row in found.values():
        lo, hi = row["ci95"]["hidden_deg"]
        assert lo < hi and lo <= row["iqm"]["hidden_deg"] <= hi  # the episodes differ
    # knowing the noise too can only help; neither loses the ball behind the screen
    assert found["oracle_next"]["hidden_deg"] < 0.5 * found["oracle_curve"]["hidden_deg"]
    assert found["oracle_curve"]["hidden_deg"] < 1.5 and found["oracle_curve"]["anticipation"] == 1


def test_the_family_references_take_the_forward_model_s_own_closed_movements() -> None:
    env = gym.make(LONG, vision="analytic")
    try:
        movements = family_movements(env)
        trained = read_metadata(find_forward_model(env.unwrapped.settings))["env"]["primitives"]
        assert movements == [p for p in trained if is_closed(get_primitive(p))]
        assert len(movements) > 90 and "square" in movements  # the square and 96 members
        assert "cosine" in trained and "cosine" not in movements  # an open curve has no phase
    finally:
        env.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        (ID, {"primitives": ("square",)}),  # closed, but its model knows no family
        (ID, {"primitives": ("square", "circle")}),  # no family members
        (ID, {"speed": 1.5}),  # no shipped model fits
        (LONG, {"timing": "paper", "speed": 1.0}),  # a family model fits, but moves and holds
    ],
)
def test_where_the_family_references_do_not_apply(env_id: str, kwargs: dict) -> None:
    env = gym.make(env_id, vision="analytic", **kwargs)
    try:
        assert family_movements(env) is None
    finally:
        env.close()


def test_the_family_references_learn_from_the_forward_model_s_recordings() -> None:
    env = gym.make(LONG, vision="analytic")
    try:
        settings = env.unwrapped.settings
        path = str(find_forward_model(settings))
        paths = recorded_paths(path, settings)
        meta = read_metadata(path)
        # every closed training movement, as often as it was recorded (3 of the square a
        # colour, 1 of each member a colour); the open cosine has no position per phase
        counts = {m: sum(1 for n, _, _ in paths if n == m) for m, _, _ in paths}
        assert counts["square"] == 6 and "cosine" not in counts
        assert set(counts) == set(family_movements(env.unwrapped))
        assert all(counts[m] == 2 for m in counts if m != "square")
        assert (
            sum(len(p) for _, p, _ in paths)
            == (len(paths) * meta["data"]["steps"]) // (meta["data"]["sequences"])
        )
        # each row's ray, met with the curves' plane, lies on its curve at that row's phase,
        # up to the presenter's 3 mm and the image's resolution
        layout = env.unwrapped.layout
        for movement, phases, world in paths[::25]:
            curve = layout.presenter_to_world(DEFAULT_REACH.apply(get_primitive(movement)(phases)))
            assert np.linalg.norm(world - curve, axis=1).mean() < 0.006
    finally:
        env.close()


class _Spy:
    """A filter that records what it is shown and predicts a fixed point."""

    def __init__(self) -> None:
        self.seen: list[tuple[float, np.ndarray]] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, phase: float, position: np.ndarray) -> None:
        self.seen.append((phase, position))

    def predict(self, phase: float) -> np.ndarray:
        return np.array([0.5, 0.0, 0.45])


def test_the_filter_is_shown_the_visible_ball_at_its_curve_phase() -> None:
    spy = _Spy()
    env = AimAtFilter(gym.make(LONG, vision="analytic", noise_std=0.0), spy)
    try:
        _, info = env.reset(seed=20_100)
        shown = [info["ball_world"]] if info["visible"] else []
        visible = [info["visible"]]
        while True:
            # the head turns, so the image alone would not say where the ball is
            _, _, terminated, truncated, info = env.step(np.array([0.3, -0.2], dtype=np.float32))
            visible.append(info["visible"])
            if info["visible"]:
                shown.append(info["ball_world"])
            if terminated or truncated:
                break
        assert spy.resets == 1 and 0 < len(spy.seen) == sum(visible) < len(visible)
        # without noise the ball lies on the curves' plane: its ray from the observation's
        # (u, v) meets the plane where the ball is (up to the observation's float32)
        np.testing.assert_allclose([p for _, p in spy.seen], shown, atol=2e-6)
        # and the curve at the phase it is given is where the ball is
        plan = env.unwrapped.plan
        curve = get_primitive(plan.primitive)
        for phase, position in spy.seen:
            world = env.unwrapped.layout.presenter_to_world(
                DEFAULT_REACH.apply(curve(np.array([phase])))
            )[0]
            np.testing.assert_allclose(world, position, atol=2e-6)
    finally:
        env.close()


def test_the_family_references_fill_in_between_the_oracle_and_the_memory_policies() -> None:
    found = floors("NaoObserveTrackingLong-v0", 2, 20_100)
    assert list(found) == [*FLOORS, *FAMILY_REFERENCES]
    curve = found["oracle_curve"]["hidden_deg"]
    for name in FAMILY_REFERENCES:
        # each knows less than the noise-free plan, and far more than a memory policy carries
        # (the memory baselines reach 6.5 deg, IQM on the test episodes)
        assert curve < found[name]["hidden_deg"] < 4.0
        assert found[name]["anticipation"] > 0.3

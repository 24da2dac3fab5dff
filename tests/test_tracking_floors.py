"""The tracking floors (benchmarks.common.floors): aimed where the plan says, on its twin."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from benchmarks.common.floors import FLOORS, AimAt, floors, noise_free_paths

ID = "nao_observe_env:NaoObserveTracking-v0"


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

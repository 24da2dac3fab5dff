"""Speed measurement of the env, for ``benchmarks.speed``."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from nao_observe_env.checks import check_int
from nao_observe_env.env import NaoObserveEnv

__all__ = ["env_steps_per_s"]


def env_steps_per_s(vision: str, n_steps: int = 500, **env_kwargs: Any) -> float:
    """Env steps per second in this process (random head actions, resets included).

    The env is built and reset once before the clock starts; resets needed when an episode
    ends during the measurement are timed with the steps.

    :param vision: ``"render"`` or ``"analytic"``.
    :param n_steps: steps to time (>= 1).
    :param env_kwargs: further :class:`~nao_observe_env.env.NaoObserveEnv` keywords
        (``resolution``, ``presenter``, ``obs_mode``, ...).
    """
    n_steps = check_int("n_steps", n_steps)
    env = NaoObserveEnv(vision=vision, **env_kwargs)
    try:
        env.reset(seed=0)
        env.action_space.seed(0)
        actions = np.stack([env.action_space.sample() for _ in range(n_steps)])
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        elapsed = time.perf_counter() - start
    finally:
        env.close()
    return n_steps / elapsed

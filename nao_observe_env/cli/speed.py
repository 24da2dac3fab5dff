"""Speed measurements of the env and of the forward model in its loop, for
``benchmarks.speed`` and ``nao-observe speed``."""

from __future__ import annotations

import os
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

from hpcommon.checks import check_int
from nao_observe_env.envs.env import NaoObserveEnv

__all__ = ["env_steps_per_s", "online_step_ms"]


def env_steps_per_s(
    vision: str,
    n_steps: int = 500,
    *,
    env_id: str | None = None,
    wrapped: bool = False,
    **env_kwargs: Any,
) -> float:
    """Env steps per second in this process (random head actions, resets included).

    The env is built and reset once before the clock starts; resets needed when an episode
    ends during the measurement are timed with the steps.

    :param vision: ``"render"`` or ``"analytic"``.
    :param n_steps: steps to time (>= 1).
    :param env_id: make the env with ``gym.make(env_id)`` (its checker wrappers included)
        instead of constructing :class:`~nao_observe_env.envs.env.NaoObserveEnv` directly.
    :param wrapped: add :class:`~nao_observe_env.wrappers.ForwardModelObservation` with the
        shipped model (needs ``env_id``).
    :param env_kwargs: further env keywords (``resolution``, ``presenter``, ``obs_mode``, ...).
    """
    n_steps = check_int("n_steps", n_steps)
    if env_id is None:
        if wrapped:
            raise ValueError("wrapped=True needs env_id (the wrapper goes on gym.make's env)")
        env: gym.Env = NaoObserveEnv(vision=vision, **env_kwargs)
    else:
        env = gym.make(env_id, vision=vision, **env_kwargs)
        if wrapped:
            from nao_observe_env.wrappers.forward_model import ForwardModelObservation

            env = ForwardModelObservation(env)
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


def online_step_ms(
    n_steps: int = 2000, timing: str = "paper", model: str | os.PathLike | None = None
) -> dict[str, float]:
    """Latency of :meth:`hprnnpb.inference.online.OnlineRecognizer.step` with the shipped forward
    model of ``timing`` (or the checkpoint ``model``, e.g. a family model), on an occluded
    analytic episode (seen and hidden steps): median and 95th percentile in milliseconds."""
    from hprnnpb import load
    from hprnnpb.inference.online import OnlineRecognizer
    from nao_observe_env.wrappers.pretrained import find_forward_model

    env = NaoObserveEnv(vision="analytic", timing=timing, occlusion="random", loops=3)
    ckpt = load(find_forward_model(env.settings) if model is None else model)
    rec = OnlineRecognizer.from_checkpoint(ckpt)
    k = len(env.colours)
    rows: list[np.ndarray | None] = []
    try:
        obs, _ = env.reset(seed=0)
        while len(rows) < n_steps:
            rows.append(obs[: 2 * k].astype(float) if obs[2 * k : 3 * k].any() else None)
            obs, _, _, truncated, _ = env.step(np.zeros(2, np.float32))
            if truncated:
                obs, _ = env.reset()
    finally:
        env.close()
    times = []
    for row in rows:
        t0 = time.perf_counter()
        rec.step(row)
        times.append(time.perf_counter() - t0)
    times_ms = np.array(times[10:]) * 1e3
    return {
        "median": float(statistics.median(times_ms)),
        "p95": float(np.percentile(times_ms, 95)),
        "steps": len(times_ms),
        "hidden_share": float(np.mean([r is None for r in rows])),
    }

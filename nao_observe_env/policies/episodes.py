"""Head policies run over seeded tracking episodes, and the tracking metrics (what
``benchmarks.tracking``, the demo and ``nao-observe train-tracker``'s learning curves
measure)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nao_observe_env.geometry.gaze import camera_poses

__all__ = ["ON_TARGET", "metrics", "run_episode"]

ON_TARGET = 0.1


def _angles(info: dict[str, Any], layout) -> tuple[float, float, float]:
    """(gaze azimuth, ball azimuth, angle between them) in degrees; azimuths in the
    observer's torso frame (0: straight ahead, positive: to its left)."""
    rot, pos = camera_poses(np.asarray(info["head"], dtype=float), layout)
    axis = rot[:, 0]
    to_ball = np.asarray(info["ball_world"], dtype=float) - pos
    to_ball /= np.linalg.norm(to_ball)
    angle = math.degrees(math.acos(float(np.clip(axis @ to_ball, -1.0, 1.0))))
    torso = layout.observer_torso_pose[:3, :3]
    a, b = torso.T @ axis, torso.T @ to_ball
    return math.degrees(math.atan2(a[1], a[0])), math.degrees(math.atan2(b[1], b[0])), angle


def run_episode(policy: Any, env: Any, seed: int, frames: list | None = None) -> dict[str, Any]:
    """One episode; returns the per-step record the metrics and figures use.

    :param policy: anything with SB3's ``predict(obs, state=None, episode_start=None,
        deterministic=True) -> (action, state)``; a recurrent policy gets its state back
        each step (and ``episode_start`` True at the first).
    :param env: a tracking env (one, not vectorised).
    :param seed: the episode's seed.
    :param frames: a list to append ``env.render()`` to at every step, or ``None``.
    :return: per-step arrays ``err``, ``px``, ``hidden``, ``deg``, ``gaze``, ``ball`` and the
        episode's summed ``reward`` (a 0-d array).
    """
    obs, info = env.reset(seed=seed)
    layout = env.unwrapped.layout
    rec: dict[str, list] = {"err": [], "px": [], "hidden": [], "deg": [], "gaze": [], "ball": []}
    state, start, reward = None, np.ones(1, dtype=bool), 0.0
    while True:
        e = (np.asarray(info["ball_uv"]) - 0.5) * 2
        rec["err"].append(float(np.hypot(*e)) if np.all(np.isfinite(e)) else math.inf)
        px = (np.asarray(info["ball_uv"]) - 0.5) * [160, 120]
        rec["px"].append(float(np.hypot(*px)) if np.all(np.isfinite(px)) else math.inf)
        rec["hidden"].append(not info["visible"])
        gaze, ball, angle = _angles(info, layout)
        rec["deg"].append(angle)
        rec["gaze"].append(gaze)
        rec["ball"].append(ball)
        if frames is not None:
            frames.append(env.render())
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, r, terminated, truncated, info = env.step(action)
        reward += float(r)
        if terminated or truncated:
            break
    return {**{k: np.array(v) for k, v in rec.items()}, "reward": np.array(reward)}


def metrics(episodes: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """The tracking metrics over episodes of :func:`run_episode` (see
    :mod:`benchmarks.tracking`): ``visible_px``, ``hidden_deg``, ``hidden_end_deg`` (the
    gaze error at the last hidden step of each occlusion), ``reacquire_steps``,
    ``anticipation`` (the share of reappearances whose first visible step is already on
    target, |e| < 0.1, as infant studies of predictive tracking score it) and
    ``on_target``."""
    visible, hidden, hidden_end, reacquire, anticipated, on = [], [], [], [], [], []
    for ep in episodes:
        h, err = ep["hidden"], ep["err"]
        visible += list(ep["px"][~h])
        hidden += list(ep["deg"][h])
        on += list(err < ON_TARGET)
        ends = np.flatnonzero(h & ~np.append(h[1:], False))  # last step of each occlusion
        hidden_end += list(ep["deg"][ends])
        for t in np.flatnonzero(h[:-1] & ~h[1:]) + 1:  # first visible step after a hidden one
            later = np.flatnonzero(err[t:] < ON_TARGET)
            reacquire.append(int(later[0]) if later.size else len(err) - t)
            anticipated.append(bool(err[t] < ON_TARGET))

    def mean(values: list) -> float:
        return float(np.mean(values)) if values else float("nan")

    return {
        "visible_px": mean([v for v in visible if math.isfinite(v)]),
        "hidden_deg": mean(hidden),
        "hidden_end_deg": mean(hidden_end),
        "reacquire_steps": mean(reacquire),
        "anticipation": mean(anticipated),
        "on_target": float(np.mean(on)),
    }

"""Head policies run over seeded tracking episodes, and the tracking metrics, shared by the
tracking benchmark and the demo."""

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
    """One episode; returns the per-step record the metrics and figures use."""
    obs, info = env.reset(seed=seed)
    layout = env.unwrapped.layout
    rec: dict[str, list] = {"err": [], "px": [], "hidden": [], "deg": [], "gaze": [], "ball": []}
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
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return {k: np.array(v) for k, v in rec.items()}


def metrics(episodes: list[dict[str, np.ndarray]]) -> dict[str, float]:
    visible, hidden, reacquire, on = [], [], [], []
    for ep in episodes:
        h, err = ep["hidden"], ep["err"]
        visible += list(ep["px"][~h])
        hidden += list(ep["deg"][h])
        on += list(err < ON_TARGET)
        for t in np.flatnonzero(h[:-1] & ~h[1:]) + 1:  # first visible step after a hidden one
            later = np.flatnonzero(err[t:] < ON_TARGET)
            reacquire.append(int(later[0]) if later.size else len(err) - t)
    finite = [v for v in visible if math.isfinite(v)]
    return {
        "visible_px": float(np.mean(finite)) if finite else float("nan"),
        "hidden_deg": float(np.mean(hidden)) if hidden else float("nan"),
        "reacquire_steps": float(np.mean(reacquire)) if reacquire else float("nan"),
        "on_target": float(np.mean(on)),
    }

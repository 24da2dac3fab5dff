"""Recorded observation streams in the reference frame, shared by the forward-model
benchmarks: one env episode becomes the rows every method sees (``None`` where the env
reports the ball not visible) and the truth they are scored against."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hpcommon.encoding import decode
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.gaze import ReferenceFrame

__all__ = ["PX", "Stream", "head_sinusoid", "record_stream"]

#: Image units -> pixels at 160 x 120 (every benchmark reports pixels at this size).
PX = np.array([160.0, 120.0])


@dataclass(frozen=True)
class Stream:
    """One episode as the forward models see it.

    :param rows: (T, 2k) observed rows in the reference frame (zeros where hidden).
    :param truth: (T, 2k) the true ball centre in the reference frame, in the layer of the
        ball's colour at that step.
    :param hidden: (T,) the env reported the ball not visible.
    :param head: (T, 2) head angles.
    :param meta: the episode's seed, primitive, colour, windows (the plan's), occlusion (the
        windows asked for in ``options``), violation.
    """

    rows: np.ndarray
    truth: np.ndarray
    hidden: np.ndarray
    head: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def observations(self) -> list[np.ndarray | None]:
        """The rows with ``None`` at hidden steps (what a tracker is given)."""
        return [None if h else r for r, h in zip(self.rows, self.hidden, strict=True)]

    def gaps(self) -> list[tuple[int, int]]:
        """(first hidden step, number of hidden steps) of every run of hidden steps."""
        out, start = [], None
        for t, h in enumerate(self.hidden):
            if h and start is None:
                start = t
            if not h and start is not None:
                out.append((start, t - start))
                start = None
        if start is not None:
            out.append((start, len(self.hidden) - start))
        return out


def head_sinusoid(
    amplitude: float = 0.15, period_s: float = 20.0
) -> Callable[[float, np.ndarray], np.ndarray]:
    """Head targets: yaw ``amplitude * sin(2 pi t / period_s)`` around the start pose."""

    def target(t: float, start: np.ndarray) -> np.ndarray:
        return start + np.array([amplitude * np.sin(2 * np.pi * t / period_s), 0.0])

    return target


def record_stream(
    env: NaoObserveEnv,
    seed: int,
    options: dict[str, Any] | None = None,
    head_target: Callable[[float, np.ndarray], np.ndarray] | None = None,
) -> Stream:
    """Run one episode (head still, or following ``head_target(t, start_head)``)."""
    frame = ReferenceFrame(env.layout)
    k = len(env.colours)
    obs, info = env.reset(seed=seed, options=options)
    start = np.asarray(info["head"], dtype=float)
    rows, truth, hidden, heads = [], [], [], []
    done = False
    while not done:
        head = np.asarray(info["head"], dtype=float)
        row = np.zeros(2 * k)
        seen = obs[2 * k : 3 * k] > 0.5
        visible = bool(info["visible"]) and bool(seen.any())
        if visible:
            layer = int(np.argmax(seen))
            row[2 * layer : 2 * layer + 2] = frame.to_reference(
                obs[2 * layer : 2 * layer + 2], head
            )
            visible = bool(np.isfinite(row).all())
        true = np.zeros(2 * k)
        c = env.colours.index(info["colour"])
        true[2 * c : 2 * c + 2] = frame.project(np.asarray(info["ball_world"]))
        rows.append(np.where(np.isfinite(row), row, 0.0))
        truth.append(true)
        hidden.append(not visible)
        heads.append(head)
        if head_target is None:
            action = np.zeros(2, np.float32)
        else:
            want = head_target(info["t"] + env.dt, start)
            action = np.clip((want - head) / (env.dt * env.max_head_speed), -1, 1)
            action = action.astype(np.float32)
        if info["step"] >= env.plan.n_steps - 1:  # the last observation is recorded
            break
        obs, _, terminated, _, info = env.step(action)
        done = terminated
    meta = {
        "seed": seed,
        "primitive": info["primitive"],
        "colour": env.colours[int(decode(np.asarray(truth[:1]))[1][0])],
        "violation": info["violation"],
        "windows": [(w.start_s, w.end_s) for w in env.plan.windows] if env.plan else [],
        # the occlusion windows asked for (s), which the scoring groups hidden steps by
        "occlusion": list((options or {}).get("occlusion", [])),
    }
    return Stream(np.array(rows), np.array(truth), np.array(hidden), np.array(heads), meta)

"""Scoring a method's fill-in while the screen hides the ball: the evaluation episodes' windows,
and the squared errors of hidden and visible steps, shared by the object-permanence
benchmark and the forward-model sweep."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.common.streams import PX, Stream
from benchmarks.common.trackers import (
    Tracker,
)
from hpcommon.encoding import decode
from hprnnpb.inference.posterior import RECOGNITION_DEFAULTS
from nao_observe_env.envs.env import NaoObserveEnv

__all__ = [
    "EPISODE_LOOPS",
    "EPISODE_SEEDS",
    "FIRST_SEED",
    "VISIBLE_BEFORE_S",
    "WINDOWS_S",
    "Scores",
    "draw_episode",
    "evaluation_windows",
    "fill_in_text",
    "rmse",
    "score",
    "squared_px",
]

#: Loops per evaluation episode (80 s either way).
EPISODE_LOOPS = {"paper": 1, "smooth": 5}
#: The first seed of the evaluation episodes (seeds ``FIRST_SEED + i``, never used in
#: pretraining; the development episodes use 20000 and above).
FIRST_SEED = 10_000
#: Episode seeds per primitive x colour in a full ``benchmarks.occlusion`` run.
EPISODE_SEEDS = 5
#: Window lengths (s) of every evaluation episode.
WINDOWS_S: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)


VISIBLE_BEFORE_S = 8.0


def evaluation_windows(rng: np.random.Generator, duration_s: float) -> list[tuple[float, float]]:
    """The four windows in a random order at random times, each after >= 8 s visible."""
    order = rng.permutation(np.array(WINDOWS_S))
    slack = duration_s - 6.0 - order.sum() - len(order) * VISIBLE_BEFORE_S - 1.0
    parts = rng.dirichlet(np.ones(len(order) + 1)) * slack
    t, windows = 6.0, []
    for length, extra in zip(order, parts[:-1], strict=True):
        t += VISIBLE_BEFORE_S + extra
        windows.append((round(t, 1), round(t + float(length), 1)))
        t += float(length)
    return windows


def draw_episode(env: NaoObserveEnv, seed: int, primitive: str, colour: str) -> dict[str, Any]:
    """Reset options of one evaluation episode: its windows drawn from ``seed`` (again while
    the screen cannot cover one); ``env`` is left reset with them."""
    rng = np.random.default_rng(seed)
    duration = env.settings.schedule.duration_s
    for _ in range(50):
        windows = evaluation_windows(rng, duration)
        options = {"primitive": primitive, "colour": colour, "occlusion": windows}
        try:
            env.reset(seed=seed, options=options)
            return options
        except ValueError:
            continue
    raise RuntimeError(f"no coverable windows for seed {seed}, {primitive}")


@dataclass
class Scores:
    """Squared errors of one method, grouped for the report."""

    hidden: list[float]
    visible: list[float]
    by_window: dict[str, list[float]]
    by_step: dict[int, list[float]]

    @classmethod
    def empty(cls) -> Scores:
        return cls([], [], {f"{w:g}": [] for w in WINDOWS_S}, {})


def rmse(values: list[float]) -> float:
    """Root mean of squared errors (NaN for none)."""
    return float(np.sqrt(np.mean(values))) if values else float("nan")


def _window_of(stream: Stream, start: int, dt: float) -> str | None:
    t = start * dt
    for a, b in stream.meta["occlusion"]:
        if a - dt <= t <= b:
            return f"{b - a:g}"
    return None


def squared_px(estimate: np.ndarray, truth: np.ndarray, layer: int) -> float:
    """The squared error (px at 160x120) of an estimated row against the true one, on colour
    layer ``layer``, the one that shows the ball (the other layers are not scored)."""
    sl = slice(2 * layer, 2 * layer + 2)
    return float((((estimate[sl] - truth[sl]) * PX) ** 2).sum())


def score(tracker: Tracker, stream: Stream, dt: float, scores: Scores) -> np.ndarray:
    """Run ``tracker`` over ``stream`` and add its squared errors; returns its estimates."""
    tracker.reset()
    estimates, prev_next = [], None
    since = 0
    gap_window: str | None = None
    layers = decode(stream.truth)[1]  # the layer that shows the ball, seen or not
    for t, (obs, truth, hidden) in enumerate(
        zip(stream.observations(), stream.truth, stream.hidden, strict=True)
    ):
        step = tracker.step(obs)
        estimates.append(step.estimate)
        if hidden:
            if since == 0:
                gap_window = _window_of(stream, t, dt)
            since += 1
            err = squared_px(step.estimate, truth, layers[t])
            scores.hidden.append(err)
            scores.by_step.setdefault(since, []).append(err)
            if gap_window is not None:
                scores.by_window[gap_window].append(err)
        else:
            since = 0
            if prev_next is not None:
                scores.visible.append(squared_px(prev_next, truth, layers[t]))
        prev_next = step.next
    return np.array(estimates)


def fill_in_text(forward_model: dict[str, Any]) -> str:
    """How the forward model fills in, in words: its checkpoint's recognition settings
    (:func:`hprnnpb.inference.posterior.recognition_of`)."""
    recognition = forward_model.get("recognition") or {}
    tau, hold = recognition.get("mixture"), recognition.get("hold")
    text = (
        "fill-in: the working PB's prediction"
        if tau is None
        else f"fill-in: the PB bank's posterior mean, tau = {tau:g} steps"
    )
    if hold is not None:
        text += f"; weighed against the ball's holding still, tempered by {hold:g} checked step(s)"
    ekf = {
        k: recognition[k]
        for k in ("ekf_noise", "ekf_drift")
        if k in recognition and recognition[k] != RECOGNITION_DEFAULTS[k]
    }
    if ekf:
        text += "; EKF " + ", ".join(f"{k.removeprefix('ekf_')} {v:g}" for k, v in ekf.items())
    return text

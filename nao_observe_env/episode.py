"""Per-episode plans: everything that moves, computed once at reset (pure numpy).

An :class:`EpisodePlan` holds, per env step, the presenter's arm joints (IK of the noisy,
reach-mapped curve), the resulting ball centre, the ball's colour, the occluder's position
and the violation state. The env then only indexes it, which keeps steps cheap and episodes
reproducible: all randomness is drawn here from the env's generator.

Occlusion: a screen slides sideways into the line of sight between the observer's camera (at
its initial head pose) and the ball, stays for the window and slides out again. Violations of
expectation happen at the middle of the first occlusion window, while the ball is hidden:

- ``"colour"``: the ball changes to the other colour;
- ``"jump_curve"``: it reappears elsewhere on its curve (the presenter skips a quarter loop);
- ``"jump_off"``: it reappears off its curve (the rest of the curve is shifted 2.5 cm up or
  down in the presenter's torso frame).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from nao_observe_env.checks import check_choice
from nao_observe_env.kinematics import ball_positions, solve_ik
from nao_observe_env.layout import SceneLayout
from nao_observe_env.primitives import (
    DEFAULT_REACH,
    ReachMapping,
    loop_duration,
    minimum_jerk,
    sample_path,
    sample_times,
)

__all__ = [
    "JUMP_OFF_M",
    "OCCLUDER_HALF_EXTENTS",
    "VIOLATIONS",
    "EpisodePlan",
    "OcclusionWindow",
    "parse_occlusion",
    "plan_episode",
    "random_windows",
]

#: Violation kinds understood by :func:`plan_episode`.
VIOLATIONS: tuple[str, ...] = ("none", "colour", "jump_curve", "jump_off")
#: Size of the off-curve jump (m).
JUMP_OFF_M = 0.025
#: Half extents of the occluding screen (m): 8 mm thick, 7 cm wide, 8 cm tall.
OCCLUDER_HALF_EXTENTS: tuple[float, float, float] = (0.004, 0.035, 0.04)
#: Where the screen stands on the way from the camera to the ball (fraction of the distance).
OCCLUDER_DEPTH_FRACTION = 0.65
#: Lateral distance of the parked screen from its covering position (m).
OCCLUDER_PARK_OFFSET = 0.22


@dataclass(frozen=True)
class OcclusionWindow:
    """The screen hides the ball from ``start_s`` to ``end_s`` (seconds from episode start).

    It slides in during ``[start_s, start_s + slide_s]`` and out during
    ``[end_s - slide_s, end_s]``.
    """

    start_s: float
    end_s: float
    slide_s: float = 0.4

    def __post_init__(self) -> None:
        vals = (self.start_s, self.end_s, self.slide_s)
        if not all(math.isfinite(v) for v in vals) or self.start_s < 0 or self.slide_s < 0:
            raise ValueError(f"occlusion window needs finite times >= 0, got {vals}")
        if self.end_s - self.start_s < 2 * self.slide_s or self.end_s <= self.start_s:
            raise ValueError(
                f"occlusion window ({self.start_s}, {self.end_s}) is shorter than twice its "
                f"slide time {self.slide_s}"
            )

    @property
    def middle_s(self) -> float:
        """The window's middle (when violations happen)."""
        return (self.start_s + self.end_s) / 2


def random_windows(duration_s: float, rng: np.random.Generator) -> list[OcclusionWindow]:
    """Random occlusion windows: one per started 40 s, each 2-4 s long, inside the episode."""
    n = max(1, math.ceil(duration_s / 40.0))
    seg = duration_s / n
    windows = []
    for i in range(n):
        length = min(float(rng.uniform(2.0, 4.0)), 0.5 * seg)
        lo, hi = i * seg + 0.15 * seg, (i + 1) * seg - 0.1 * seg - length
        start = float(rng.uniform(lo, max(lo, hi)))
        windows.append(OcclusionWindow(start, start + length, min(0.4, length / 3)))
    return windows


def parse_occlusion(
    occlusion: object, duration_s: float, rng: np.random.Generator
) -> list[OcclusionWindow]:
    """Turn an ``occlusion`` option into windows.

    :param occlusion: ``None`` / ``"none"`` (no occlusion), ``"random"``
        (:func:`random_windows`), or a sequence of windows given as :class:`OcclusionWindow`
        or ``(start_s, end_s)`` pairs.
    :raises ValueError: naming the bad value.
    """
    if occlusion is None or occlusion == "none":
        return []
    if occlusion == "random":
        return random_windows(duration_s, rng)
    if isinstance(occlusion, str) or not isinstance(occlusion, Sequence):
        raise ValueError(
            f"occlusion must be None, 'none', 'random' or a list of (start_s, end_s) windows,"
            f" got {occlusion!r}"
        )
    windows = []
    for w in occlusion:
        if isinstance(w, OcclusionWindow):
            windows.append(w)
            continue
        try:
            start, end = (float(v) for v in w)
        except (TypeError, ValueError):
            raise ValueError(f"occlusion window must be (start_s, end_s), got {w!r}") from None
        windows.append(OcclusionWindow(start, end, min(0.4, (end - start) / 3)))
    windows.sort(key=lambda w: w.start_s)
    for a, b in itertools.pairwise(windows):
        if b.start_s < a.end_s:
            raise ValueError(f"occlusion windows overlap: {a} and {b}")
    return windows


@dataclass(frozen=True)
class EpisodePlan:
    """What happens at each of the T env steps of one episode (world frame, metres).

    :param times: step times (T,) in seconds (step 0 = reset).
    :param arm_q: presenter right-arm joints (T, 5).
    :param ball: ball centre (T, 3) for those joints (forward kinematics).
    :param colour_index: index into the episode's colour list (T,).
    :param occluder: screen centre (T, 3).
    :param occluder_out: screen parked out of the way (T,) bool.
    :param violation: the violation kind.
    :param violation_step: first step after the violation (-1 for none).
    :param windows: the occlusion windows.
    """

    primitive: str
    times: np.ndarray
    arm_q: np.ndarray
    ball: np.ndarray
    colour_index: np.ndarray
    occluder: np.ndarray
    occluder_out: np.ndarray
    violation: str
    violation_step: int
    windows: tuple[OcclusionWindow, ...]

    @property
    def n_steps(self) -> int:
        """Number of steps T."""
        return int(self.times.size)


@lru_cache(maxsize=32)
def _clean_ik(
    primitive: str, timing: str, dt: float, loops: int, speed: float, reach: ReachMapping
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free targets of ``loops + 1`` loops and their IK, cached (read-only arrays)."""
    targets = sample_path(primitive, timing=timing, dt=dt, loops=loops + 1, speed=speed,
                          reach=reach)
    q = solve_ik(targets, iterations=30).q
    targets.setflags(write=False)
    q.setflags(write=False)
    return targets, q


def _occluder_track(
    times: np.ndarray, ball: np.ndarray, windows: Sequence[OcclusionWindow], layout: SceneLayout
) -> tuple[np.ndarray, np.ndarray]:
    """Screen centre per step and whether it is parked."""
    cam = layout.observer_camera_pose()[:3, 3]
    plane_x = float(cam[0] + OCCLUDER_DEPTH_FRACTION * (np.mean(ball[:, 0]) - cam[0]))
    # Default parking spot: beside the line of sight to the curve's mean position.
    mean_hit = cam + (ball.mean(0) - cam) * (plane_x - cam[0]) / (ball[:, 0].mean() - cam[0])
    park = mean_hit + np.array([0.0, OCCLUDER_PARK_OFFSET, 0.0])
    pos = np.tile(park, (times.size, 1))
    out = np.ones(times.size, dtype=bool)
    for w in windows:
        inside = (times >= w.start_s + w.slide_s) & (times <= w.end_s - w.slide_s)
        span = ball[inside] if inside.any() else ball[[int(np.argmin(np.abs(times - w.middle_s)))]]
        hits = cam + (span - cam) * ((plane_x - cam[0]) / (span[:, 0] - cam[0]))[:, None]
        cover = (hits.min(0) + hits.max(0)) / 2
        active = (times > w.start_s) & (times < w.end_s)
        ramp_in = minimum_jerk((times - w.start_s) / max(w.slide_s, 1e-9))
        ramp_out = minimum_jerk((w.end_s - times) / max(w.slide_s, 1e-9))
        blend = np.minimum(ramp_in, ramp_out)[:, None]
        pos = np.where(active[:, None], park + (cover - park) * blend, pos)
        out &= ~active
    return pos, out


def plan_episode(
    primitive: str,
    colour_index: int,
    *,
    n_colours: int,
    rng: np.random.Generator,
    layout: SceneLayout,
    timing: str = "paper",
    dt: float = 0.2,
    loops: int = 1,
    speed: float = 1.0,
    noise_std: float = 0.003,
    occlusion: object = None,
    violation: str = "none",
    reach: ReachMapping = DEFAULT_REACH,
) -> EpisodePlan:
    """Plan one episode: noisy curve -> IK -> ball, occluder windows, violation.

    :param primitive: a registered primitive.
    :param colour_index: the ball's starting colour (index into the env's colours).
    :param n_colours: number of colours (the colour violation switches to the next one).
    :param rng: the only source of randomness (noise, random windows, jump direction).
    :param occlusion: see :func:`parse_occlusion`.
    :param violation: one of :data:`VIOLATIONS`; all but ``"none"`` need an occlusion window.
    """
    check_choice("violation", violation, VIOLATIONS)
    if violation == "colour" and n_colours < 2:
        raise ValueError(f"violation 'colour' needs at least 2 colours, got n_colours={n_colours}")
    n = sample_times(timing, dt=dt, loops=loops, speed=speed).size
    times = dt * np.arange(n)
    windows = parse_occlusion(occlusion, n * dt, rng)
    if violation != "none" and not windows:
        raise ValueError(f"violation {violation!r} needs an occlusion window (occlusion=...)")
    loop_steps = round(loop_duration(timing, speed=speed) / dt)
    skip = loop_steps // 4 if violation == "jump_curve" else 0
    # One extra loop is always planned (and its noise drawn), so an episode with a violation
    # matches the same seed's episode without one up to the violation.
    clean, q_clean = _clean_ik(primitive, timing, float(dt), loops, float(speed), reach)
    noisy = sample_path(
        primitive, timing=timing, dt=dt, loops=loops + 1, speed=speed,
        reach=reach, noise_std=noise_std, rng=rng,
    ) if noise_std > 0 else clean
    idx = np.arange(n)
    v_step = -1
    if violation != "none":
        v_step = int(np.searchsorted(times, windows[0].middle_s))
        if skip:
            idx = np.where(idx >= v_step, idx + skip, idx)
    targets, q_start = noisy[idx], q_clean[idx]
    if violation == "jump_off" and v_step >= 0:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        targets = targets.copy()
        targets[v_step:, 2] += sign * JUMP_OFF_M
    q = solve_ik(targets, q_init=q_start, iterations=10, rest_gain=0.0).q
    ball = layout.presenter_to_world(ball_positions(q))
    colours = np.full(n, colour_index, dtype=int)
    if violation == "colour":
        colours[v_step:] = (colour_index + 1) % n_colours
    occ, out = _occluder_track(times, ball, windows, layout)
    return EpisodePlan(primitive, times, q, ball, colours, occ, out, violation, v_step,
                       tuple(windows))

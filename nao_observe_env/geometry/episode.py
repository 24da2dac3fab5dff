"""Per-episode plans: everything that moves, computed once at reset (pure numpy).

An :class:`EpisodePlan` holds, per env step, the presenter's arm joints (IK of the noisy,
reach-mapped curve), the resulting ball centre, the ball's colour, the occluder's position
and the violation state. The env then only indexes it, which keeps steps cheap and episodes
reproducible: all randomness is drawn here from the env's generator.

Occlusion: a screen slides sideways into the line of sight between the observer's camera (at
its initial head pose) and the ball, stays for the window and slides out again. Violations of
expectation happen in the middle of the first occlusion window, between two steps at which the
ball is fully hidden (:func:`violation_step`; :func:`plan_episode` checks that the screen hides
the whole ball at every fully covered step):

- ``"colour"``: the ball changes to the other colour;
- ``"jump_curve"``: it reappears elsewhere on its curve (the presenter skips a quarter loop
  ahead, or back where ahead would run into the next loop);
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

from hpcommon.checks import check_choice
from nao_observe_env.geometry.kinematics import ball_positions, solve_ik
from nao_observe_env.geometry.layout import SceneLayout
from nao_observe_env.geometry.primitives import (
    DEFAULT_REACH,
    ReachMapping,
    Schedule,
    minimum_jerk,
    sample_path,
)

__all__ = [
    "DRAWN_OCCLUSIONS",
    "JUMP_OFF_M",
    "LONG_WINDOW_S",
    "OCCLUDER_HALF_EXTENTS",
    "OCCLUSION_MODES",
    "VIOLATIONS",
    "EpisodePlan",
    "OcclusionWindow",
    "episode_times",
    "loop_windows",
    "parse_occlusion",
    "plan_episode",
    "random_windows",
    "resolve_occlusion",
    "violation_step",
]

#: Violation kinds understood by :func:`plan_episode`.
VIOLATIONS: tuple[str, ...] = ("none", "colour", "jump_curve", "jump_off")
#: Named occlusion settings (besides explicit windows): none, one 2-4 s window per started
#: 40 s (:func:`random_windows`), one window of 20-35 % of a loop in every loop
#: (:func:`loop_windows`), or one 2-4 s window in every loop (``"per_loop_long"``, the same
#: function with ``length_s=LONG_WINDOW_S``).
OCCLUSION_MODES: tuple[str, ...] = ("none", "random", "per_loop", "per_loop_long")
#: The modes whose windows are drawn (and shortened where the screen cannot hide the ball).
DRAWN_OCCLUSIONS: tuple[str, ...] = ("random", "per_loop", "per_loop_long")
#: Window length range (s) of ``"per_loop_long"``.
LONG_WINDOW_S: tuple[float, float] = (2.0, 4.0)
#: Size of the off-curve jump (m).
JUMP_OFF_M = 0.025
#: Half extents of the occluding screen (m): 8 mm thick, 10 cm wide, 9 cm tall. Wide enough
#: that a 2-4 s window plus a quarter-loop jump fits behind it (:func:`plan_episode` checks).
OCCLUDER_HALF_EXTENTS: tuple[float, float, float] = (0.004, 0.05, 0.045)
#: Where the screen stands on the way from the camera to the ball (fraction of the distance).
OCCLUDER_DEPTH_FRACTION = 0.65
#: Lateral distance of the parked screen from its covering position (m).
OCCLUDER_PARK_OFFSET = 0.22
#: Free border (m, on the screen) kept around the ball's silhouette while it is hidden; it also
#: absorbs the camera's shift when the head turns a little away from its initial pose.
OCCLUDER_MARGIN_M = 0.004
_EPS = 1e-9


@dataclass(frozen=True)
class OcclusionWindow:
    """The screen hides the ball from ``start_s`` to ``end_s`` (seconds from episode start).

    It slides in during ``[start_s, start_s + slide_s]`` and out during
    ``[end_s - slide_s, end_s]``; the steps in between are fully covered (:meth:`covered`).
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
        """The window's middle (violations happen at the first covered step from here)."""
        return (self.start_s + self.end_s) / 2

    def covered(self, times: np.ndarray) -> np.ndarray:
        """Mask of the ``times`` at which the screen is fully in (not sliding)."""
        return (times >= self.start_s + self.slide_s - _EPS) & (
            times <= self.end_s - self.slide_s + _EPS
        )

    def __str__(self) -> str:
        return f"({self.start_s:g}, {self.end_s:g}) s"


def episode_times(
    timing: str = "paper", *, dt: float = 0.2, loops: int = 1, speed: float = 1.0
) -> np.ndarray:
    """The step times ``k * dt`` of an episode (k = 0..T-1), rounded to the step grid."""
    return Schedule(timing, dt, loops, speed).times()


def random_windows(
    duration_s: float, rng: np.random.Generator, *, dt: float = 0.2
) -> list[OcclusionWindow]:
    """Random occlusion windows: one per started 40 s, each 2-4 s long, inside the episode.

    A window is made long enough to cover at least 3 steps of ``dt`` fully (so a violation
    can happen between two hidden steps), but at most half of its 40 s segment.
    """
    n = max(1, math.ceil(duration_s / 40.0))
    seg = duration_s / n
    windows = []
    for i in range(n):
        length = float(rng.uniform(2.0, 4.0))
        length = min(max(length, 2 * min(0.4, length / 3) + 3 * dt), 0.5 * seg)
        lo, hi = i * seg + 0.15 * seg, (i + 1) * seg - 0.1 * seg - length
        start = float(rng.uniform(lo, max(lo, hi)))
        windows.append(OcclusionWindow(start, start + length, min(0.4, length / 3)))
    return windows


def loop_windows(
    duration_s: float,
    loop_s: float,
    rng: np.random.Generator,
    *,
    dt: float = 0.2,
    length_s: tuple[float, float] | None = None,
) -> list[OcclusionWindow]:
    """One occlusion window in every loop (the ``"per_loop"`` and ``"per_loop_long"`` settings).

    Each lasts 20-35 % of a loop, or a uniform ``length_s`` = (lo, hi) seconds
    (``"per_loop_long"``: :data:`LONG_WINDOW_S`), at least 3 fully covered steps of ``dt`` and
    at most 80 % of a loop. It starts at a uniform time between 10 % into its loop and the
    latest start that ends it 5 % before the loop's end. :func:`plan_episode` may shorten a
    window further where the ball would sweep out from behind the screen.
    """
    n = max(1, round(duration_s / loop_s))
    windows = []
    for i in range(n):
        if length_s is None:
            length = float(rng.uniform(0.2, 0.35)) * loop_s
        else:
            length = float(rng.uniform(*length_s))
        slide = min(0.4, length / 3)
        length = min(max(length, 2 * slide + 3 * dt), 0.8 * loop_s)
        lo, hi = i * loop_s + 0.1 * loop_s, (i + 1) * loop_s - 0.05 * loop_s - length
        start = float(rng.uniform(lo, max(lo, hi)))
        end = min(start + length, duration_s)
        windows.append(OcclusionWindow(start, end, min(slide, (end - start) / 3)))
    return windows


def parse_occlusion(
    occlusion: object,
    duration_s: float,
    rng: np.random.Generator,
    *,
    dt: float = 0.2,
    loop_s: float | None = None,
) -> list[OcclusionWindow]:
    """Turn an ``occlusion`` option into windows that fit an episode of ``duration_s``.

    :param occlusion: ``None`` / ``"none"`` (no occlusion), ``"random"``
        (:func:`random_windows`), ``"per_loop"`` or ``"per_loop_long"`` (:func:`loop_windows`,
        need ``loop_s``), or
        a sequence (or an (N, 2) array) of windows given as :class:`OcclusionWindow` or
        ``(start_s, end_s)`` pairs.
    :param duration_s: the episode's length (number of steps x ``dt``); every window must end
        by then.
    :param dt: the step (for the random windows' minimum length).
    :param loop_s: seconds per loop (for ``"per_loop"``).
    :raises ValueError: naming the bad value.
    """
    if occlusion is None or (isinstance(occlusion, str) and occlusion == "none"):
        return []
    if isinstance(occlusion, str) and occlusion == "random":
        return random_windows(duration_s, rng, dt=dt)
    if isinstance(occlusion, str) and occlusion in ("per_loop", "per_loop_long"):
        if loop_s is None:
            raise ValueError(f"occlusion={occlusion!r} needs the loop duration (loop_s)")
        length = LONG_WINDOW_S if occlusion == "per_loop_long" else None
        return loop_windows(duration_s, loop_s, rng, dt=dt, length_s=length)
    if isinstance(occlusion, np.ndarray):
        occlusion = occlusion.tolist()
    if isinstance(occlusion, str) or not isinstance(occlusion, Sequence):
        raise ValueError(
            f"occlusion must be None, one of {OCCLUSION_MODES} or a list of (start_s, end_s) "
            f"windows, got {occlusion!r}"
        )
    windows = []
    for w in occlusion:
        if isinstance(w, OcclusionWindow):
            windows.append(w)
            continue
        try:
            start, end = (float(v) for v in w)
        except (TypeError, ValueError):
            hint = ""
            if all(isinstance(v, int | float) for v in occlusion):
                hint = f" (one window is a list of one pair: [{tuple(occlusion)!r}])"
            raise ValueError(
                f"occlusion must be a list of (start_s, end_s) windows, e.g. [(30, 33)]; its "
                f"item {w!r} is not a (start_s, end_s) pair{hint}"
            ) from None
        windows.append(OcclusionWindow(start, end, min(0.4, (end - start) / 3)))
    windows.sort(key=lambda w: w.start_s)
    for a, b in itertools.pairwise(windows):
        if b.start_s < a.end_s:
            raise ValueError(f"occlusion windows overlap: {a} and {b}")
    for w in windows:
        if w.end_s > duration_s + _EPS:
            raise ValueError(
                f"occlusion window {w} does not fit the episode, which lasts {duration_s:g} s"
            )
    return windows


def violation_step(windows: Sequence[OcclusionWindow], times: np.ndarray, violation: str) -> int:
    """Check the windows against the step times and place the violation.

    Every window must fully cover at least one step. A violation happens in the FIRST window,
    at its first step ``k`` from the middle on such that steps ``k - 1`` and ``k`` are both
    fully covered (the ball is hidden just before and just after the change).

    :return: the violation step ``k`` (-1 for ``violation="none"``).
    :raises ValueError: naming the window that cannot do its job.
    """
    check_choice("violation", violation, VIOLATIONS)
    for w in windows:
        if not w.covered(times).any():
            raise ValueError(
                f"occlusion window {w} fully hides the ball at no step (steps every "
                f"{times[1] - times[0] if times.size > 1 else 0:g} s, the screen slides in "
                f"and out in {w.slide_s:g} s each): make it longer"
            )
    if violation == "none":
        return -1
    if not windows:
        raise ValueError(f"violation {violation!r} needs an occlusion window (occlusion=...)")
    first = windows[0]
    cov = first.covered(times)
    candidates = np.flatnonzero(cov[1:] & cov[:-1]) + 1
    if candidates.size == 0:
        raise ValueError(
            f"violation {violation!r} needs two consecutive fully hidden steps in the first "
            f"occlusion window {first}; it has {int(cov.sum())}: make it longer"
        )
    i = int(np.searchsorted(times[candidates], first.middle_s - _EPS))
    return int(candidates[min(i, candidates.size - 1)])


def resolve_occlusion(
    occlusion: object,
    violation: str,
    schedule: Schedule,
    rng: np.random.Generator,
    n_colours: int,
) -> tuple[list[OcclusionWindow], int]:
    """Every check of an occlusion + violation setting, in one place: the windows (drawn
    from ``rng`` for the named modes) and the violation step.

    :raises ValueError: for an unknown violation, a violation without an occlusion, a
        colour violation with one colour, windows that do not fit the episode or hide the
        ball at no step, or a first window too short for the violation.
    """
    check_choice("violation", violation, VIOLATIONS)
    windows = parse_occlusion(
        occlusion, schedule.duration_s, rng, dt=schedule.dt, loop_s=schedule.loop_s
    )
    if violation != "none" and not windows:
        raise ValueError(
            f"violation={violation!r} happens while the ball is hidden: it needs occlusion "
            f"({OCCLUSION_MODES[1:]} or windows), got occlusion={occlusion!r}"
        )
    if violation == "colour" and n_colours < 2:
        raise ValueError(
            f"violation='colour' switches to another colour: it needs at least 2 colours, got "
            f"{n_colours}"
        )
    return windows, violation_step(windows, schedule.times(), violation)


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
    :param windows: the occlusion windows (random ones as shortened by :func:`plan_episode`
        to keep the ball behind the screen).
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
    targets = sample_path(
        primitive, timing=timing, dt=dt, loops=loops + 1, speed=speed, reach=reach
    )
    q = solve_ik(targets, iterations=30).q
    targets.setflags(write=False)
    q.setflags(write=False)
    return targets, q


def _screen_cover(
    ball: np.ndarray, cam: np.ndarray, plane_x: float, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Screen centre that hides the balls ``ball`` (N, 3) from ``cam``, and the (y, z) extent
    of their silhouettes (plus :data:`OCCLUDER_MARGIN_M` each side) on the plane ``x = plane_x``.

    Each silhouette is bounded by a circle of ``radius * f / cos(theta)`` around the centre's
    line-of-sight hit (``f``: the plane's share of the depth, ``theta``: the ray's angle to x).
    """
    rel = ball - cam
    f = (plane_x - cam[0]) / rel[:, 0]
    hits = cam + rel * f[:, None]
    r_plane = 1.05 * radius * f * np.linalg.norm(rel, axis=1) / np.abs(rel[:, 0])
    lo = (hits[:, 1:] - r_plane[:, None]).min(0) - OCCLUDER_MARGIN_M
    hi = (hits[:, 1:] + r_plane[:, None]).max(0) + OCCLUDER_MARGIN_M
    centre = np.array([plane_x, *((lo + hi) / 2)])
    return centre, hi - lo


def _fit_window(
    w: OcclusionWindow,
    times: np.ndarray,
    ball: np.ndarray,
    cam: np.ndarray,
    plane_x: float,
    radius: float,
    *,
    shrink: bool,
    keep: tuple[int, ...] = (),
) -> tuple[OcclusionWindow, np.ndarray]:
    """The window (shrunk if allowed and needed) and the screen centre hiding its covered steps.

    :param shrink: drop covered steps from the ends until the ball fits behind the screen
        (random windows); otherwise a window that cannot be covered raises.
    :param keep: steps that must stay covered (around the violation).
    :raises ValueError: if the ball moves too far behind the screen.
    """
    size = 2 * np.array(OCCLUDER_HALF_EXTENTS[1:])
    steps = np.flatnonzero(w.covered(times))
    lo, hi = 0, steps.size  # covered steps kept: steps[lo:hi]
    mid = float(np.mean(keep)) if keep else float(steps.mean()) if steps.size else 0.0
    while True:
        centre, extent = _screen_cover(ball[steps[lo:hi]], cam, plane_x, radius)
        if (extent <= size).all():
            break
        can_lo = hi - lo > 1 and steps[lo] not in keep
        can_hi = hi - lo > 1 and steps[hi - 1] not in keep
        if not shrink or not (can_lo or can_hi):
            raise ValueError(
                f"occlusion window {w}: the ball's silhouette sweeps {100 * extent[0]:.1f} x "
                f"{100 * extent[1]:.1f} cm (width x height) of the screen plane while it should"
                f" be hidden, but the screen is {100 * size[0]:g} x {100 * size[1]:g} cm: use a"
                f" shorter window"
            )
        if can_lo and (not can_hi or mid - steps[lo] > steps[hi - 1] - mid):
            lo += 1
        else:
            hi -= 1
    if (lo, hi) != (0, steps.size):
        w = OcclusionWindow(
            float(times[steps[lo]]) - w.slide_s,
            float(times[steps[hi - 1]]) + w.slide_s,
            w.slide_s,
        )
    return w, centre


def _occluder_track(
    times: np.ndarray,
    ball: np.ndarray,
    windows: Sequence[OcclusionWindow],
    layout: SceneLayout,
    *,
    shrink: bool = False,
    keep: tuple[int, ...] = (),
) -> tuple[np.ndarray, np.ndarray, list[OcclusionWindow]]:
    """Screen centre per step, whether it is parked, and the windows (shrunk if ``shrink``).

    In each window the screen stands still at one spot that hides the ball at every fully
    covered step (checked from the camera at its initial head pose, see :func:`_fit_window`).
    """
    cam = layout.observer_camera_pose()[:3, 3]
    plane_x = float(cam[0] + OCCLUDER_DEPTH_FRACTION * (np.mean(ball[:, 0]) - cam[0]))
    # Default parking spot: beside the line of sight to the curve's mean position.
    mean_hit = cam + (ball.mean(0) - cam) * (plane_x - cam[0]) / (ball[:, 0].mean() - cam[0])
    park = mean_hit + np.array([0.0, OCCLUDER_PARK_OFFSET, 0.0])
    pos = np.tile(park, (times.size, 1))
    out = np.ones(times.size, dtype=bool)
    fitted = []
    for i, w0 in enumerate(windows):
        w, cover = _fit_window(
            w0,
            times,
            ball,
            cam,
            plane_x,
            layout.ball_radius,
            shrink=shrink,
            keep=keep if i == 0 else (),
        )
        fitted.append(w)
        active = (times > w.start_s) & (times < w.end_s)
        ramp_in = minimum_jerk((times - w.start_s) / max(w.slide_s, 1e-9))
        ramp_out = minimum_jerk((w.end_s - times) / max(w.slide_s, 1e-9))
        blend = np.minimum(ramp_in, ramp_out)[:, None]
        pos = np.where(active[:, None], park + (cover - park) * blend, pos)
        out &= ~active
    return pos, out, fitted


def plan_episode(
    primitive: str,
    colour_index: int,
    *,
    n_colours: int,
    rng: np.random.Generator,
    layout: SceneLayout,
    schedule: Schedule | None = None,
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

    Guarantees (from the camera at its initial head pose): at every fully covered step of
    every window the whole ball is behind the screen, and a violation happens between two
    such steps (:func:`violation_step`). Drawn windows (:data:`DRAWN_OCCLUSIONS`) are
    shortened where the ball would sweep out from behind the screen; given windows that
    cannot hide it raise.

    :param primitive: a registered primitive.
    :param colour_index: the ball's starting colour (index into the env's colours).
    :param n_colours: number of colours (the colour violation switches to the next one).
    :param rng: the only source of randomness (noise, random windows, jump direction).
    :param schedule: the episode's timing as one value; when ``None`` it is made from
        ``timing``, ``dt``, ``loops`` and ``speed``.
    :param occlusion: see :func:`parse_occlusion`.
    :param violation: one of :data:`VIOLATIONS`; all but ``"none"`` need an occlusion window.
    :raises ValueError: naming the bad argument or the window that cannot hide the ball.
    """
    if schedule is None:
        schedule = Schedule(timing, dt, loops, speed)
    times = schedule.times()
    n = times.size
    windows, v_step = resolve_occlusion(occlusion, violation, schedule, rng, n_colours)
    loop_steps = schedule.loop_steps
    skip = loop_steps // 4 if violation == "jump_curve" else 0
    # One extra loop is always planned (and its noise drawn), so an episode with a violation
    # matches the same seed's episode without one up to the violation.
    s = schedule
    clean, q_clean = _clean_ik(primitive, s.timing, float(s.dt), s.loops, float(s.speed), reach)
    noisy = (
        schedule.with_loops(s.loops + 1).path(primitive, reach=reach, noise_std=noise_std, rng=rng)
        if noise_std > 0
        else clean
    )
    idx = np.arange(n)
    if skip:
        # Ahead by a quarter loop, or back by one where ahead would leave the current loop
        # (an open curve's next loop starts at its other end): the jump stays on this loop.
        ahead = v_step % loop_steps + skip < loop_steps
        idx = np.where(idx >= v_step, idx + (skip if ahead else -skip), idx)
    targets, q_start = noisy[idx], q_clean[idx]
    if violation == "jump_off":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        targets = targets.copy()
        targets[v_step:, 2] += sign * JUMP_OFF_M
    q = solve_ik(targets, q_init=q_start, iterations=10, rest_gain=0.0).q
    ball = layout.presenter_to_world(ball_positions(q))
    colours = np.full(n, colour_index, dtype=int)
    if violation == "colour":
        colours[v_step:] = (colour_index + 1) % n_colours
    keep = (v_step - 1, v_step) if v_step >= 0 else ()
    shrink = isinstance(occlusion, str) and occlusion in DRAWN_OCCLUSIONS
    occ, out, windows = _occluder_track(times, ball, windows, layout, shrink=shrink, keep=keep)
    return EpisodePlan(
        primitive, times, q, ball, colours, occ, out, violation, v_step, tuple(windows)
    )

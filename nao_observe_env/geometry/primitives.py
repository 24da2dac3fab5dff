"""The paper's motion primitives, their mapping into NAO's arm reach, and timing presets.

Pure numpy (no simulator import). A primitive is a curve of the loop parameter
``t in (-pi, pi]`` giving the BALL position in the presenter's torso frame (x forward, y left,
z up), in METRES (the paper writes centimetres; paper "Results", Eqs. cos, square, circle).

Errata (see docs/design.md):

1. As printed, the square's first z segment ``16/pi t + 20`` is discontinuous; the code uses
   ``16/pi t + 26``, which closes the square with corners (y, z) = (0, 14) (8, 14) (8, 6)
   (0, 6) cm.
2. The offsets ``+ 0.04`` and ``+ 0.10`` in the cosine and circle curves are metres inside
   centimetre formulas; they are read as +4 cm and +10 cm. The circle (radius 4 cm around
   (y, z) = (4, 10) cm) then sits inside the square and the cosine shares the square's z band
   6..14 cm.

The paper's coordinates are not all reachable by NAO's right arm (docs/nao_facts.md, "Right-hand
reach"), so the presenter and the analytic path map them with :class:`ReachMapping`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hpcommon.checks import check_choice, check_int, check_non_negative, check_positive

__all__ = [
    "DEFAULT_REACH",
    "PRIMITIVES",
    "SMOOTH_LOOP_S",
    "TIMINGS",
    "Primitive",
    "ReachMapping",
    "Schedule",
    "circle",
    "cosine",
    "curve_parameter",
    "get_primitive",
    "is_closed",
    "loop_duration",
    "minimum_jerk",
    "register_primitive",
    "sample_path",
    "sample_times",
    "square",
    "waypoints",
]

_CM = 0.01
#: Timing presets understood by :func:`sample_path`.
TIMINGS: tuple[str, ...] = ("paper", "smooth")
#: Loop duration (s) of the "smooth" preset at speed 1 (80 samples at dt 0.2).
SMOOTH_LOOP_S: float = 16.0


def _as_t(t: np.ndarray | float) -> np.ndarray:
    return np.atleast_1d(np.asarray(t, dtype=float))


def _stack(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1) * _CM


def cosine(t: np.ndarray | float) -> np.ndarray:
    """Paper Eq. cos (erratum 2 applied): x = 12, y = -4 t + 4, z = 4 cos(2t) + 10 (cm).

    :param t: loop parameter(s) in (-pi, pi].
    :return: (N, 3) positions in metres, presenter torso frame.
    """
    t = _as_t(t)
    return _stack(np.full_like(t, 12.0), 8.0 * (-t / 2) + 4.0, 4.0 * np.cos(2 * t) + 10.0)


def square(t: np.ndarray | float) -> np.ndarray:
    """Paper Eq. square (erratum 1 applied: first z segment ``16/pi t + 26``), x = 12 cm.

    Starts at (y, z) = (0, 10) cm, goes up to (0, 14), right to (8, 14), down to (8, 6), left
    to (0, 6) and back up to (0, 10): closed and continuous.

    :param t: loop parameter(s) in (-pi, pi].
    :return: (N, 3) positions in metres, presenter torso frame.
    """
    t = _as_t(t)
    k = 16.0 / math.pi
    q1, q2, q3 = -3 * math.pi / 4, -math.pi / 4, math.pi / 4
    q4 = 3 * math.pi / 4
    bands = [t <= q1, (t > q1) & (t <= q2), (t > q2) & (t <= q3), (t > q3) & (t <= q4), t > q4]
    y = np.select(bands, [0.0 * t, k * t + 12, 8.0 + 0.0 * t, -k * t + 12, 0.0 * t])
    z = np.select(bands, [k * t + 26, 14.0 + 0.0 * t, -k * t + 10, 6.0 + 0.0 * t, k * t - 6])
    return _stack(np.full_like(t, 12.0), y, z)


def circle(t: np.ndarray | float) -> np.ndarray:
    """Paper Eq. circle (erratum 2 applied): x = 12, y = 4 sin(2t) + 4, z = 4 cos(2t) + 10 (cm).

    :param t: loop parameter(s) in (-pi, pi].
    :return: (N, 3) positions in metres, presenter torso frame.
    """
    t = _as_t(t)
    return _stack(np.full_like(t, 12.0), 4.0 * np.sin(2 * t) + 4.0, 4.0 * np.cos(2 * t) + 10.0)


@dataclass(frozen=True)
class Primitive:
    """A named motion primitive: ``fn(t) -> (N, 3)`` metres, presenter torso frame."""

    name: str
    fn: Callable[[np.ndarray], np.ndarray]

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Evaluate the curve at loop parameter(s) ``t``; returns (N, 3)."""
        t = _as_t(t)
        out = np.asarray(self.fn(t), dtype=float)
        if out.shape != (t.size, 3):
            raise ValueError(
                f"primitive {self.name!r} returned shape {out.shape}, expected {(t.size, 3)}"
            )
        return out


#: Registry of motion primitives by name; extend with :func:`register_primitive`.
PRIMITIVES: dict[str, Primitive] = {}


def register_primitive(
    name: str, fn: Callable[[np.ndarray], np.ndarray], *, overwrite: bool = False
) -> Primitive:
    """Register a new motion primitive.

    :param name: a non-empty name without commas (dataset labels are "primitive,colour").
    :param fn: maps an array of loop parameters ``t`` (N,) in (-pi, pi] to (N, 3) ball
        positions in metres in the presenter's torso frame, in the paper's coordinates (they
        go through :class:`ReachMapping` like the built-in curves).
    :param overwrite: allow replacing an existing entry.
    :raises ValueError: for a bad or already registered name, or a non-callable ``fn``.
    """
    if not isinstance(name, str) or not name or "," in name:
        raise ValueError(f"primitive name must be a non-empty string without ',', got {name!r}")
    if not callable(fn):
        raise ValueError(f"fn for primitive {name!r} must be callable, got {fn!r}")
    if name in PRIMITIVES and not overwrite:
        raise ValueError(f"primitive {name!r} is already registered (pass overwrite=True)")
    prim = Primitive(name, fn)
    PRIMITIVES[name] = prim
    return prim


def get_primitive(name: str) -> Primitive:
    """Look up a primitive; a ``ValueError`` lists the known names if ``name`` is unknown.

    A member of a movement family (``"mixed-7"``, :mod:`nao_observe_env.geometry.family`)
    is made and registered the first time it is asked for.
    """
    try:
        return PRIMITIVES[name]
    except (KeyError, TypeError):
        from nao_observe_env.geometry.family import member, parse_member  # family uses this module

        parsed = parse_member(name)
        if parsed is not None:
            return register_primitive(name, member(*parsed))
        raise ValueError(
            f"unknown primitive {name!r}; known primitives: {sorted(PRIMITIVES)} and the "
            "members of a movement family, such as 'mixed-0' (nao_observe_env.geometry.family)"
        ) from None


for _fn in (cosine, square, circle):
    register_primitive(_fn.__name__, _fn)


def waypoints(name: str, n: int = 20) -> np.ndarray:
    """The paper's ``n`` waypoints of one loop: ``t_i = -pi + 2 pi (i + 1) / n``, i = 0..n-1.

    The last waypoint is ``t = pi``, the loop's start and end point. Paper coordinates
    (not mapped into reach).

    :return: (n, 3) positions in metres.
    """
    n = check_int("n", n, 2)
    t = -math.pi + 2 * math.pi * (np.arange(n) + 1) / n
    return get_primitive(name)(t)


@dataclass(frozen=True)
class ReachMapping:
    """Map the paper's curves into the right arm's reach (docs/nao_facts.md, "Right-hand reach").

    ``x -> x_reach``; ``(y, z) -> centre_reach + scale * ((y, z) - centre_paper)``.

    The curves give the BALL centre, which the presenter holds ~3 cm beyond its tool point
    ``r_gripper`` (see :mod:`nao_observe_env.geometry.kinematics`), so the ball's reach is the tool
    point's shell pushed out: 0.162..0.250 m from the shoulder instead of 0.138..0.220 m. At
    x = 18 cm the whole band y in [-24, 0] cm, z in [0, 20] cm is reachable except two corners
    (checked with the IK solver); at x = 14 cm it is not.

    Defaults: the paper's curves (x = 12 cm; y -8.6..16.6 cm, z 6..14 cm after erratum 2) are
    centred at (y, z) = (4, 10) cm. They move to x = 18 cm and centre (-12, 10) cm (in front of
    the right shoulder at y = -9.8 cm) and shrink by 0.8 (the cosine is 25 cm wide, wider than
    the reachable band): mapped y spans -22..-2 cm and z 6.8..13.2 cm. A uniform scale keeps
    the circle round and the square square.
    """

    x_reach: float = 0.18
    centre_paper: tuple[float, float] = (0.04, 0.10)
    centre_reach: tuple[float, float] = (-0.12, 0.10)
    scale: float = 0.8

    def __post_init__(self) -> None:
        check_positive("scale", self.scale)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map (..., 3) paper-frame points (m) to reachable (..., 3) torso-frame points (m)."""
        pts = np.asarray(points, dtype=float)
        if pts.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
        out = np.empty_like(pts)
        out[..., 0] = self.x_reach
        out[..., 1:] = np.asarray(self.centre_reach) + self.scale * (
            pts[..., 1:] - np.asarray(self.centre_paper)
        )
        return out


#: The mapping used by the simulated presenter and the analytic path.
DEFAULT_REACH = ReachMapping()


def is_closed(primitive: Primitive, tol: float = 1e-4) -> bool:
    """Whether a curve ends where it starts (within ``tol`` metres): ``fn(-pi) == fn(pi)``."""
    ends = primitive(np.array([-math.pi, math.pi]))
    return bool(np.linalg.norm(ends[1] - ends[0]) <= tol)


def _loop_phase(loops_done: np.ndarray, closed: bool) -> np.ndarray:
    """Phase in [0, 1] along the curve after ``loops_done`` loops (a float per sample).

    Closed curves wrap (``loops_done % 1``); open ones go back and forth (a triangle wave),
    so the position stays continuous at every loop boundary.
    """
    if closed:
        return loops_done % 1.0
    return 1.0 - np.abs(loops_done % 2.0 - 1.0)


def curve_parameter(times: np.ndarray | float, loop_s: float, *, closed: bool = True) -> np.ndarray:
    """The curve parameter ``t`` in [-pi, pi] that the smooth timing puts the ball at, at
    ``times`` (s) into an episode with loops of ``loop_s`` seconds (:func:`sample_path`):
    ``-pi + 2 pi`` times the phase along the curve, which wraps for a closed curve and sweeps
    back on every second loop for an open one.

    >>> curve_parameter(np.array([0.0, 4.0, 8.0]), 16.0).tolist()
    [-3.141592653589793, -1.5707963267948966, 0.0]
    """
    loop_s = check_positive("loop_s", loop_s)
    loops_done = np.asarray(times, dtype=float) / loop_s
    return -math.pi + 2 * math.pi * _loop_phase(loops_done, closed)


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` of a phase clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def loop_duration(
    timing: str = "paper",
    *,
    speed: float = 1.0,
    n_waypoints: int = 20,
    period_s: float = 4.0,
    smooth_loop_s: float = SMOOTH_LOOP_S,
) -> float:
    """Seconds per loop: ``n_waypoints * period_s / speed`` ("paper") or
    ``smooth_loop_s / speed`` ("smooth")."""
    check_choice("timing", timing, TIMINGS)
    speed = check_positive("speed", speed)
    if timing == "paper":
        n_waypoints = check_int("n_waypoints", n_waypoints, 2)
        return n_waypoints * check_positive("period_s", period_s) / speed
    return check_positive("smooth_loop_s", smooth_loop_s) / speed


def sample_times(
    timing: str = "paper",
    *,
    dt: float = 0.2,
    loops: int = 1,
    speed: float = 1.0,
    n_waypoints: int = 20,
    period_s: float = 4.0,
    smooth_loop_s: float = SMOOTH_LOOP_S,
    t0: float = 0.0,
) -> np.ndarray:
    """The sampling instants ``t0 + n dt`` for ``n < round(loops * loop_duration / dt)``."""
    dt = check_positive("dt", dt)
    loops = check_int("loops", loops, 1)
    t0 = check_non_negative("t0", t0)
    duration = loops * loop_duration(
        timing,
        speed=speed,
        n_waypoints=n_waypoints,
        period_s=period_s,
        smooth_loop_s=smooth_loop_s,
    )
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"dt={dt!r} is longer than the whole path ({duration} s)")
    return t0 + dt * np.arange(n)


def sample_path(
    name: str,
    *,
    timing: str = "paper",
    dt: float = 0.2,
    loops: int = 1,
    speed: float = 1.0,
    n_waypoints: int = 20,
    period_s: float = 4.0,
    move_s: float = 1.0,
    t0: float = 0.0,
    smooth_loop_s: float = SMOOTH_LOOP_S,
    reach: ReachMapping | None = DEFAULT_REACH,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Ball positions of a primitive over time, sampled at ``t0 + n dt``.

    Timing presets (``speed`` divides every duration):

    - ``"paper"``: ``n_waypoints`` waypoints a loop (:func:`waypoints`); each period of
      ``period_s`` is a minimum-jerk move of ``move_s`` from the previous waypoint, then a hold
      ("4s sleeping time between every two data points"). At time 0 the ball is at the curve's
      start ``t = -pi``; later loops start from the previous loop's last waypoint ``t = pi``
      (the same point for the closed square and circle; the cosine sweeps back). One loop =
      ``n_waypoints * period_s`` (80 s = 400 samples at dt 0.2 by default).
    - ``"smooth"``: ``t`` advances uniformly from -pi over ``smooth_loop_s`` (16 s = 80
      samples at dt 0.2 by default) and follows the exact curve. A closed curve (square,
      circle) starts its next loop where the last one ended; an open one (the cosine, see
      :func:`is_closed`) sweeps back along itself on every second loop (``t`` runs from pi
      back to -pi) instead of jumping from its end to its start.

    Presenter noise (3-D, metres, the paper's "noisy position control"): each waypoint visit
    ("paper"), or each of ``n_waypoints`` equally spaced knots a loop ("smooth"), gets an
    offset ~ N(0, noise_std^2) per axis, blended between knots with the same minimum-jerk
    profile, plus a per-sample jitter of std ``0.1 * noise_std``.

    :param name: a registered primitive.
    :param reach: mapping into the arm's reach; ``None`` keeps the paper's coordinates.
    :param noise_std: presenter noise std (m), >= 0; ``rng`` required when > 0.
    :return: (T, 3) positions in metres in the presenter's torso frame,
        ``T = round(loops * loop_duration / dt)``.
    """
    prim = get_primitive(name)
    check_choice("timing", timing, TIMINGS)
    n_waypoints = check_int("n_waypoints", n_waypoints, 2)
    speed = check_positive("speed", speed)
    period = check_positive("period_s", period_s) / speed
    move = check_positive("move_s", move_s) / speed
    if move > period:
        raise ValueError(f"move_s ({move_s!r}) must not exceed period_s ({period_s!r})")
    noise_std = check_non_negative("noise_std", noise_std)
    if noise_std > 0 and rng is None:
        raise ValueError("rng (a numpy Generator) is required when noise_std > 0")
    times = sample_times(
        timing,
        dt=dt,
        loops=loops,
        speed=speed,
        n_waypoints=n_waypoints,
        period_s=period_s,
        smooth_loop_s=smooth_loop_s,
        t0=t0,
    )
    if timing == "paper":
        k = np.floor(times / period).astype(int)
        blend = minimum_jerk((times - k * period) / move)[:, None]
        # Row 0: the curve's start t = -pi (where the first move starts); rows 1..n: waypoints.
        wps = np.vstack((prim(-math.pi), waypoints(name, n_waypoints)))
        prev = wps[np.where(k == 0, 0, (k - 1) % n_waypoints + 1)]
        pos = prev + (wps[k % n_waypoints + 1] - prev) * blend
    else:
        loop_s = check_positive("smooth_loop_s", smooth_loop_s) / speed
        knot_s = loop_s / n_waypoints
        k = np.floor(times / knot_s).astype(int)
        blend = minimum_jerk((times - k * knot_s) / knot_s)[:, None]
        pos = prim(curve_parameter(times, loop_s, closed=is_closed(prim)))
    if reach is not None:
        pos = reach.apply(pos)
    if noise_std > 0:
        assert rng is not None
        offsets = rng.normal(0.0, noise_std, size=(int(k.max()) + 2, 3))
        pos = pos + offsets[k] + (offsets[k + 1] - offsets[k]) * blend
        pos = pos + rng.normal(0.0, 0.1 * noise_std, size=pos.shape)
    return pos


MAX_EPISODE_STEPS = 1_000_000
"""The most steps an episode may have: a :class:`Schedule` plans every step up front, so a tiny
``dt`` or ``speed`` would otherwise ask for arrays larger than the machine's memory."""


@dataclass(frozen=True)
class Schedule:
    """When the presenter is where: the timing keywords of an episode as one value.

    :param timing: the timing preset, one of :data:`TIMINGS`.
    :param dt: the sampling period = env step (s).
    :param loops: loops of the curve.
    :param speed: divides every presenter duration.
    :raises ValueError: naming a bad value, a ``dt`` that leaves fewer than 2 steps, or
        settings that give more than :data:`MAX_EPISODE_STEPS`.

    >>> Schedule("smooth", dt=0.2, loops=2).n_steps
    160
    """

    timing: str = "paper"
    dt: float = 0.2
    loops: int = 1
    speed: float = 1.0

    def __post_init__(self) -> None:
        check_choice("timing", self.timing, TIMINGS)
        object.__setattr__(self, "dt", check_positive("dt", self.dt))
        object.__setattr__(self, "loops", check_int("loops", self.loops))
        object.__setattr__(self, "speed", check_positive("speed", self.speed))
        steps = self.loops * self.loop_s / self.dt  # a float first: inf where speed underflows
        if not math.isfinite(steps) or steps > MAX_EPISODE_STEPS:
            raise ValueError(
                f"dt={self.dt!r}, loops={self.loops!r} and speed={self.speed!r} give "
                f"{steps:.3g} steps an episode (timing={self.timing!r}), over the "
                f"{MAX_EPISODE_STEPS:,} an episode may have (its arrays are made up front): "
                "use a larger dt or speed, or fewer loops"
            )
        if self.n_steps < 2:
            raise ValueError(
                f"dt={self.dt!r} leaves no step after the first in an episode of "
                f"{self.loops * self.loop_s:g} s (timing={self.timing!r}, loops={self.loops!r}, "
                f"speed={self.speed!r}): use a smaller dt"
            )

    @property
    def loop_s(self) -> float:
        """Seconds per loop (:func:`loop_duration`)."""
        return loop_duration(self.timing, speed=self.speed)

    @property
    def loop_steps(self) -> int:
        """Steps per loop (rounded)."""
        return round(self.loop_s / self.dt)

    @property
    def n_steps(self) -> int:
        """Steps (observations) per episode: ``round(loops * loop_s / dt)``."""
        return round(self.loops * self.loop_s / self.dt)

    @property
    def duration_s(self) -> float:
        """The episode's length: ``n_steps * dt``."""
        return self.n_steps * self.dt

    def times(self) -> np.ndarray:
        """The step times ``k * dt`` (k = 0..n_steps - 1), rounded to the step grid."""
        return np.round(self.dt * np.arange(self.n_steps), 9)

    def with_loops(self, loops: int) -> Schedule:
        """The same schedule with another number of loops."""
        return Schedule(self.timing, self.dt, loops, self.speed)

    def path(
        self,
        name: str,
        *,
        reach: ReachMapping | None = DEFAULT_REACH,
        noise_std: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """:func:`sample_path` of primitive ``name`` on this schedule: (n_steps, 3) metres."""
        return sample_path(
            name,
            timing=self.timing,
            dt=self.dt,
            loops=self.loops,
            speed=self.speed,
            reach=reach,
            noise_std=noise_std,
            rng=rng,
        )

"""Families of movements for pretraining a forward model that generalises.

A *family* is a seeded, deterministic generator of closed movements in the paper's workspace
band. Member ``seed`` of family ``name`` is the primitive named ``"<name>-<seed>"`` (for
example ``"mixed-7"``); :func:`nao_observe_env.geometry.primitives.get_primitive` makes and
registers a member the first time its name is asked for, so every process (a recorder, an
env, a wrapper) sees the same curve without registering anything.

=========== ===============================================================================
family      member ``seed``
=========== ===============================================================================
lissajous   ``y = cy + ay sin(p t + phi)``, ``z = cz + az cos(q t)``, p, q in {1, 2}
spline      a random closed curve: 3 Fourier harmonics, coefficients ~ N(0, 1/k^2), scaled
            to the extents
polygon     3 to 5 corners on an ellipse, sides run at constant speed, once a loop
mixed       ``("lissajous", "spline", "polygon")[seed % 3]`` with that seed
=========== ===============================================================================

Every member lies in the band ``y in [-6, 14]``, ``z in [6, 14]`` cm at ``x = 12`` cm (the
paper's coordinates; the cosine spans y -8.6..16.6 cm and z 6..14 cm), with half-extents of
2.5..7 cm in y and 2..4 cm in z, and goes through :class:`~nao_observe_env.geometry.
primitives.ReachMapping` like the paper's curves. It is closed (its end is its start), so
loops follow one another without a jump.

Seed ranges (:data:`SEED_RANGES`): training members are seeds ``0..N-1``, development
members (for choosing a recipe) start at 1000, held-out test members at 2000. A seed range
that chose anything is no longer a test.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np

from hpcommon.checks import check_choice, check_int

__all__ = [
    "BAND_CM",
    "FAMILIES",
    "HELD_OUT_SHAPES",
    "SEED_RANGES",
    "figure_eight",
    "is_member_name",
    "member",
    "member_kind",
    "member_names",
    "parse_member",
    "triangle",
]

#: The family names.
FAMILIES: tuple[str, ...] = ("lissajous", "spline", "polygon", "mixed")
#: First seed of each use: training, development (recipe choice), held-out test members.
SEED_RANGES: dict[str, int] = {"train": 0, "dev": 1000, "test": 2000}
#: The band every member stays in, paper coordinates (cm): (y_min, y_max), (z_min, z_max).
BAND_CM: tuple[tuple[float, float], tuple[float, float]] = ((-6.0, 14.0), (6.0, 14.0))
_HALF_Y, _HALF_Z = (2.5, 7.0), (2.0, 4.0)
_X_CM = 12.0
_NAME = re.compile(r"^(?P<family>[a-z]+)-(?P<seed>\d+)$")


def _extents(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Centre (cy, cz) and half-extents (ay, az) in cm, inside :data:`BAND_CM`."""
    (y0, y1), (z0, z1) = BAND_CM
    ay, az = rng.uniform(*_HALF_Y), rng.uniform(*_HALF_Z)
    return rng.uniform(y0 + ay, y1 - ay), rng.uniform(z0 + az, z1 - az), ay, az


def _curve(y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([np.full_like(y, _X_CM), y, z], axis=-1) * 0.01


def _lissajous(rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
    cy, cz, ay, az = _extents(rng)
    p, q = (int(v) for v in rng.integers(1, 3, size=2))
    phi = rng.uniform(-math.pi, math.pi)
    direction = rng.choice([-1.0, 1.0])

    def fn(t: np.ndarray) -> np.ndarray:
        return _curve(cy + ay * np.sin(direction * p * t + phi), cz + az * np.cos(q * t))

    return fn


def _spline(rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
    cy, cz, ay, az = _extents(rng)
    k = np.arange(1, 4)
    coef = rng.normal(0.0, 1.0, size=(2, 2, 3)) / k**2  # (axis, cos/sin, harmonic)
    grid = np.linspace(-math.pi, math.pi, 721)

    def raw(t: np.ndarray) -> np.ndarray:
        kt = np.multiply.outer(t, k)
        return np.cos(kt) @ coef[:, 0].T + np.sin(kt) @ coef[:, 1].T  # (N, 2)

    ref = raw(grid)
    mid = (ref.max(0) + ref.min(0)) / 2
    half = np.maximum((ref.max(0) - ref.min(0)) / 2, 1e-9)

    def fn(t: np.ndarray) -> np.ndarray:
        yz = (raw(t) - mid) / half
        return _curve(cy + ay * yz[:, 0], cz + az * yz[:, 1])

    return fn


def _polygon(rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
    cy, cz, ay, az = _extents(rng)
    n = int(rng.integers(3, 6))
    while True:  # corners spread round the ellipse: no side shorter than a tenth of a turn
        angles = np.sort(rng.uniform(0.0, 2 * math.pi, n))
        if np.diff(np.r_[angles, angles[0] + 2 * math.pi]).min() > 0.2 * math.pi:
            break
    if rng.random() < 0.5:
        angles = angles[::-1]
    radius = rng.uniform(0.7, 1.0, n)
    corners = np.stack([radius * np.cos(angles), radius * np.sin(angles)], -1)
    corners = np.vstack([corners, corners[:1]])
    lo, hi = corners.min(0), corners.max(0)
    corners = (corners - (lo + hi) / 2) / np.maximum((hi - lo) / 2, 1e-9)
    corners = np.array([cy, cz]) + corners * np.array([ay, az])
    cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(corners, axis=0), axis=1))]

    def fn(t: np.ndarray) -> np.ndarray:
        s = (np.asarray(t) + math.pi) / (2 * math.pi) * cum[-1]  # arc length, constant speed
        y = np.interp(s, cum, corners[:, 0])
        z = np.interp(s, cum, corners[:, 1])
        return _curve(y, z)

    return fn


_MAKERS = {"lissajous": _lissajous, "spline": _spline, "polygon": _polygon}


def member(family: str, seed: int) -> Callable[[np.ndarray], np.ndarray]:
    """Member ``seed`` of ``family``: ``fn(t)`` -> (N, 3) ball positions in metres, the
    paper's coordinates (the same curve for the same arguments, in any process).

    :raises ValueError: for an unknown family or a negative seed.
    """
    check_choice("family", family, FAMILIES)
    seed = check_int("seed", seed, 0)
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    return _MAKERS[_kind(family, seed)](rng)


def member_names(family: str, n: int, *, use: str = "train") -> tuple[str, ...]:
    """The names of ``n`` members of ``family`` from the seed range ``use`` ("train", "dev"
    or "test"; :data:`SEED_RANGES`)."""
    check_choice("family", family, FAMILIES)
    check_choice("use", use, tuple(SEED_RANGES))
    first = SEED_RANGES[use]
    return tuple(f"{family}-{first + i}" for i in range(check_int("n", n, 1)))


def parse_member(name: str) -> tuple[str, int] | None:
    """``"mixed-7"`` -> ``("mixed", 7)``; ``None`` for a name that is no family member."""
    match = _NAME.match(name) if isinstance(name, str) else None
    if match is None or match["family"] not in FAMILIES:
        return None
    return match["family"], int(match["seed"])


def member_kind(name: str) -> str | None:
    """The kind of curve a member is (``"lissajous"``, ``"spline"`` or ``"polygon"``; a
    ``mixed`` member's kind is its seed's, see the module's table); ``None`` for a name that
    is no family member.

    >>> member_kind("mixed-7"), member_kind("polygon-2"), member_kind("square")
    ('spline', 'polygon', None)
    """
    parsed = parse_member(name)
    return None if parsed is None else _kind(*parsed)


def _kind(family: str, seed: int) -> str:
    return ("lissajous", "spline", "polygon")[seed % 3] if family == "mixed" else family


def is_member_name(name: str) -> bool:
    """Whether ``name`` names a family member (registered yet or not)."""
    return parse_member(name) is not None


# -- two shapes of our own, in no family's training set ------------------------------------
def figure_eight(t: np.ndarray) -> np.ndarray:
    """A lemniscate of Gerono in the paper's frame: y = 4 + 6 sin t, z = 10 + 3 sin 2t (cm)."""
    return (
        np.stack([np.full_like(t, 12.0), 4.0 + 6.0 * np.sin(t), 10.0 + 3.0 * np.sin(2 * t)], -1)
        * 0.01
    )


def triangle(t: np.ndarray) -> np.ndarray:
    """A triangle with corners (y, z) = (-2, 6), (10, 6), (4, 14) cm, run once a loop."""
    corners = np.array([[-2.0, 6.0], [10.0, 6.0], [4.0, 14.0], [-2.0, 6.0]])
    s = (np.asarray(t) + math.pi) / (2 * math.pi) * 3  # 0..3 along the three edges
    i = np.clip(np.floor(s).astype(int), 0, 2)
    f = (s - i)[..., None]
    yz = corners[i] + (corners[i + 1] - corners[i]) * f
    return np.concatenate([np.full((*yz.shape[:-1], 1), 12.0), yz], -1) * 0.01


#: Shapes of our own that no model trains on (not registered: the benchmarks that use them,
#: ``benchmarks.paper.novel`` and the novel parts, register them).
HELD_OUT_SHAPES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "figure_eight": figure_eight,
    "triangle": triangle,
}

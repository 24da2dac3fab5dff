"""Motion primitives, the registry, the reach mapping and the timing presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nao_observe_env.geometry.primitives import (
    DEFAULT_REACH,
    PRIMITIVES,
    ReachMapping,
    get_primitive,
    is_closed,
    minimum_jerk,
    register_primitive,
    sample_path,
    square,
    waypoints,
)


def test_square_closes_with_erratum_and_hits_corners() -> None:
    t = np.linspace(-math.pi, math.pi, 4001)
    yz = square(t)[:, 1:] * 100
    assert np.allclose(yz[0], yz[-1])  # closed: (0, 10) cm at both ends
    assert np.allclose(yz[0], [0.0, 10.0])
    assert np.abs(np.diff(yz, axis=0)).max() < 0.05  # continuous (erratum 1)
    corners = square(np.array([-3, -1, 1, 3]) * math.pi / 4)[:, 1:] * 100
    assert np.allclose(corners, [[0, 14], [8, 14], [8, 6], [0, 6]])


def test_curves_use_centimetre_offsets() -> None:
    t = np.linspace(-math.pi, math.pi, 2001)
    cos_z = get_primitive("cosine")(t)[:, 2] * 100
    circ = get_primitive("circle")(t)[:, 1:] * 100
    assert cos_z.min() == pytest.approx(6.0) and cos_z.max() == pytest.approx(14.0)
    assert np.allclose(np.hypot(circ[:, 0] - 4, circ[:, 1] - 10), 4.0)  # erratum 2
    for name in ("cosine", "square", "circle"):
        assert np.allclose(PRIMITIVES[name](t)[:, 0], 0.12)


def test_waypoints_grid() -> None:
    wp = waypoints("circle", n=20)
    assert wp.shape == (20, 3)
    assert np.allclose(wp[-1], get_primitive("circle")(math.pi)[0])
    assert np.allclose(wp[0], get_primitive("circle")(-math.pi + 2 * math.pi / 20)[0])


def test_registry_errors_and_extension() -> None:
    with pytest.raises(ValueError, match=r"known primitives: .*cosine"):
        get_primitive("no_such_curve")
    with pytest.raises(ValueError, match="already registered"):
        register_primitive("square", square)
    with pytest.raises(ValueError, match="callable"):
        register_primitive("line", 3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="name"):
        register_primitive("a,b", square)
    register_primitive("line_test", lambda t: np.stack([0.12 + 0 * t, t / 100, 0.1 + 0 * t], 1))
    try:
        assert sample_path("line_test", timing="smooth").shape == (80, 3)
    finally:
        del PRIMITIVES["line_test"]


@pytest.mark.parametrize(
    ("timing", "kwargs", "length"),
    [
        ("paper", {}, 400),
        ("smooth", {}, 80),
        ("paper", {"loops": 2}, 800),
        ("paper", {"speed": 2.0}, 200),
        ("smooth", {"dt": 0.1}, 160),
    ],
)
def test_timing_lengths(timing: str, kwargs: dict, length: int) -> None:
    assert sample_path("cosine", timing=timing, **kwargs).shape == (length, 3)


def test_paper_timing_holds_each_waypoint() -> None:
    path = sample_path("square", timing="paper", reach=None)
    wp = waypoints("square")
    # Samples 5..19 of the first 4 s period hold waypoint 0 (move 1 s = 5 samples).
    assert np.allclose(path[5:20], wp[0])
    assert np.allclose(path[0], square(-math.pi)[0])
    assert np.allclose(path[20 * 19 + 5 :], wp[19])


def test_minimum_jerk_profile() -> None:
    s = minimum_jerk(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]))
    assert np.allclose(s, [0.0, 0.0, 0.5, 1.0, 1.0])


def test_reach_mapping_lands_in_checked_box() -> None:
    for name in ("cosine", "square", "circle"):
        pts = sample_path(name, timing="smooth", dt=0.05)
        assert np.allclose(pts[:, 0], 0.18)
        assert pts[:, 1].min() >= -0.24 and pts[:, 1].max() <= 0.0
        assert pts[:, 2].min() >= 0.0 and pts[:, 2].max() <= 0.20
    assert np.allclose(DEFAULT_REACH.apply(np.array([0.12, 0.04, 0.10])), [0.18, -0.12, 0.10])
    with pytest.raises(ValueError, match="scale"):
        ReachMapping(scale=0.0)


def test_noise_is_seeded_and_small() -> None:
    a = sample_path("circle", noise_std=0.003, rng=np.random.default_rng(1))
    b = sample_path("circle", noise_std=0.003, rng=np.random.default_rng(1))
    clean = sample_path("circle")
    assert np.array_equal(a, b)
    assert 0.0005 < np.abs(a - clean).std() < 0.01
    # Smooth: sample-to-sample changes are dominated by the curve, not by white noise.
    assert np.abs(np.diff(a - clean, axis=0)).mean() < 0.003


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"timing": "fast"}, "timing"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"loops": 0}, "loops"),
        ({"loops": 1.5}, "loops"),
        ({"speed": -1.0}, "speed"),
        ({"move_s": 5.0}, "move_s"),
        ({"n_waypoints": 1}, "n_waypoints"),
        ({"t0": -1.0}, "t0"),
        ({"noise_std": 0.01}, "rng"),
        ({"noise_std": -0.01}, "noise_std"),
        ({"dt": 1000.0}, "dt"),
    ],
)
def test_sample_path_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        sample_path("cosine", **kwargs)


def test_open_curves_sweep_back_instead_of_wrapping() -> None:
    assert not is_closed(get_primitive("cosine"))
    assert is_closed(get_primitive("square")) and is_closed(get_primitive("circle"))
    for name in ("cosine", "square", "circle"):
        path = sample_path(name, timing="smooth", loops=3)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert steps.max() < 0.01, (name, steps.max(), steps.argmax())  # was 19.9 cm at step 80
    cos = sample_path("cosine", timing="smooth", loops=2)
    assert np.allclose(cos[80:], cos[80:0:-1])  # the second loop retraces the first backwards

"""The linear-Gaussian model of a movement family (benchmarks.common.family_gaussian)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.common.family_gaussian import (
    FamilyFilter,
    FamilyGaussian,
    FamilyMixture,
    fourier_rows,
)
from nao_observe_env.geometry.family import member_kind, member_names
from nao_observe_env.geometry.layout import SceneLayout
from nao_observe_env.geometry.primitives import DEFAULT_REACH, curve_parameter, get_primitive

LAYOUT = SceneLayout()


def test_fourier_rows_are_the_literal_series() -> None:
    rows = fourier_rows(np.array([0.0, math.pi / 2]), 2)
    np.testing.assert_allclose(
        rows, [[1, 1, 1, 0, 0], [1, 0, -1, 1, 0]], atol=1e-12
    )  # 1, cos phi, cos 2 phi, sin phi, sin 2 phi
    # the phase of a closed curve as sample_path draws it: -pi at the start of every loop
    np.testing.assert_allclose(
        curve_parameter(np.array([0.0, 1.0, 4.0, 6.0]), 4.0),
        [-math.pi, -math.pi / 2, -math.pi, 0.0],
    )


def test_the_filter_is_gaussian_conditioning_on_what_was_seen() -> None:
    prior = FamilyGaussian.fit(member_names("mixed", 12), LAYOUT, harmonics=2)
    f = prior.filter(sigma=0.004)
    rng = np.random.default_rng(0)
    phases = rng.uniform(-math.pi, math.pi, 5)
    ys = [rng.normal(0.0, 0.05, 3) + prior.design(p) @ prior.mean for p in phases]
    for p, y in zip(phases, ys, strict=True):
        f.update(p, y)
    # the batch formula: mu + S B^T (B S B^T + sigma^2 I)^-1 (y - B mu), every look at once
    design = np.vstack([prior.design(p) for p in phases])
    gain = (
        prior.cov @ design.T @ np.linalg.inv(design @ prior.cov @ design.T + 0.004**2 * np.eye(15))
    )
    expected = prior.mean + gain @ (np.concatenate(ys) - design @ prior.mean)
    np.testing.assert_allclose(f.coefficients, expected, rtol=1e-6, atol=1e-9)
    f.reset()
    np.testing.assert_array_equal(f.coefficients, prior.mean)


def test_seeing_a_member_s_whole_loop_predicts_it_where_it_was_not_seen() -> None:
    # a spline member is three harmonics, so six per axis hold it exactly
    name = "mixed-4000"  # seed % 3 == 1: a spline, none of the prior's members
    truth = get_primitive(name)
    prior = FamilyGaussian.fit(member_names("mixed", 90), LAYOUT, harmonics=6)
    f = prior.filter(sigma=1e-4)
    for phase in np.linspace(-math.pi, math.pi, 40, endpoint=False):
        f.update(phase, LAYOUT.presenter_to_world(DEFAULT_REACH.apply(truth(np.array([phase])))[0]))
    unseen = np.linspace(-math.pi, math.pi, 40, endpoint=False) + math.pi / 40
    want = LAYOUT.presenter_to_world(DEFAULT_REACH.apply(truth(unseen)))
    got = np.array([f.predict(p) for p in unseen])
    assert np.abs(got - want).max() < 5e-4  # half a millimetre
    # with nothing seen it predicts the family's mean curve, centimetres off
    f.reset()
    assert np.abs(np.array([f.predict(p) for p in unseen]) - want).max() > 0.01


def test_open_movements_and_single_movements_are_refused() -> None:
    with pytest.raises(ValueError, match="'cosine' is not closed"):
        FamilyGaussian.fit(["square", "cosine"], LAYOUT)
    with pytest.raises(ValueError, match="at least 2 movements"):
        FamilyGaussian.fit(["square"], LAYOUT)
    with pytest.raises(ValueError, match="sigma"):
        FamilyGaussian.fit(["square", "circle"], LAYOUT).filter(0.0)
    with pytest.raises(ValueError, match=r"these have fewer: \{'polygon': \['mixed-2'\]\}"):
        FamilyMixture.fit(member_names("mixed", 5), member_kind, LAYOUT)
    with pytest.raises(ValueError, match="needs movements, got none"):
        FamilyMixture.fit([], member_kind, LAYOUT)


def test_the_likelihood_is_the_posterior_predictive_density() -> None:
    prior = FamilyGaussian.fit(member_names("mixed", 12), LAYOUT, harmonics=1)
    f = prior.filter(sigma=0.01)
    rng = np.random.default_rng(1)
    seen = [(p, prior.design(p) @ prior.mean + rng.normal(0, 0.02, 3)) for p in (-2.0, 0.5, 2.5)]
    for phase, y in seen:
        f.update(phase, y)
    # the batch posterior of the coefficients after those three looks, then its predictive
    design = np.vstack([prior.design(p) for p, _ in seen])
    inner = design @ prior.cov @ design.T + 0.01**2 * np.eye(9)
    gain = prior.cov @ design.T @ np.linalg.inv(inner)
    mean = prior.mean + gain @ (np.concatenate([y for _, y in seen]) - design @ prior.mean)
    cov = prior.cov - gain @ design @ prior.cov
    b = prior.design(0.3)
    y = b @ mean + np.array([0.0, 0.02, -0.01])
    pred_cov = b @ cov @ b.T + 0.01**2 * np.eye(3)
    r = y - b @ mean
    want = -0.5 * (
        r @ np.linalg.solve(pred_cov, r)
        + np.linalg.slogdet(pred_cov)[1]
        + 3 * math.log(2 * math.pi)
    )
    assert f.log_likelihood(0.3, y) == pytest.approx(want, rel=1e-6)


def test_the_mixture_finds_the_kind_of_curve_it_is_shown() -> None:
    movements = member_names("mixed", 60)
    mixture = FamilyMixture.fit(movements, member_kind, LAYOUT, harmonics=6)
    assert mixture.kinds == ("lissajous", "polygon", "spline")
    np.testing.assert_allclose(mixture.weights, [1 / 3] * 3)
    f = mixture.filter(sigma=0.003)
    np.testing.assert_allclose(f.posterior, mixture.weights)
    for name in ("mixed-4002", "mixed-4003"):  # a polygon, a Lissajous curve: neither in the fit
        f.reset()
        curve = get_primitive(name)
        for phase in np.linspace(-math.pi, 0.0, 30):  # half a loop
            f.update(
                phase, LAYOUT.presenter_to_world(DEFAULT_REACH.apply(curve(np.array([phase]))))[0]
            )
        assert mixture.kinds[int(np.argmax(f.posterior))] == member_kind(name)
        assert f.posterior.max() > 0.9


def _world(name: str, phases: np.ndarray) -> np.ndarray:
    return LAYOUT.presenter_to_world(DEFAULT_REACH.apply(get_primitive(name)(phases)))


def test_without_the_clock_the_bank_finds_where_in_its_loop_the_movement_is() -> None:
    # a prior that knows the curve and where it starts: only the offset is left to find
    name, start = "mixed-4000", 1.3  # the movement was 1.3 rad into its loop at phase 0
    curve = FamilyGaussian.fit([name, name], LAYOUT, harmonics=6).mean
    prior = FamilyGaussian(curve, 1e-6 * np.eye(curve.size), harmonics=6, movements=1)
    seen = np.linspace(-math.pi, -2.0, 12)  # a sixth of the loop, on the filter's own clock
    unseen = np.linspace(0.1, math.pi, 20)
    clockless = prior.filter(sigma=0.003, phase_offsets=64)
    assert clockless.weights.shape == (64,)
    np.testing.assert_allclose(clockless.offset, 2 * math.pi * (np.arange(64) + 0.5) / 64)
    told_wrong = prior.filter(sigma=0.003)  # takes the filter's clock for the movement's
    for f in (clockless, told_wrong):
        for phase, y in zip(seen, _world(name, seen + start), strict=True):
            f.update(phase, y)
    # the two offsets either side of the true one carry the posterior
    top = clockless.offset[np.argsort(clockless.weights)[-2:]]
    assert np.abs(top - start).max() < 2 * math.pi / 64
    assert np.sort(clockless.weights)[-2:].sum() > 0.9
    want = _world(name, unseen + start)
    got = np.array([clockless.predict(p) for p in unseen])
    wrong = np.array([told_wrong.predict(p) for p in unseen])
    assert np.abs(got - want).max() < 0.004  # within the offsets' spacing, behind the screen
    assert np.abs(wrong - want).max() > 0.03


def test_on_a_real_family_not_knowing_the_clock_costs_nothing() -> None:
    # the family's prior fits a movement at any shift, so the offsets find one that predicts
    # the unseen quarter as well as the true clock does
    prior = FamilyGaussian.fit(member_names("mixed", 90), LAYOUT, harmonics=6)
    seen = np.linspace(-math.pi, math.pi / 2, 60)
    unseen = np.linspace(math.pi / 2 + 0.05, math.pi, 10)
    for name in ("mixed-4000", "mixed-4001", "mixed-4003"):  # none of the prior's members
        for start in (1.3, -2.2):
            told = prior.filter(sigma=1e-3)  # given the movement's own phase
            bank = prior.filter(sigma=1e-3, phase_offsets=64)
            for p, y in zip(seen, _world(name, seen + start), strict=True):
                told.update(p + start, y)
                bank.update(p, y)
            want = _world(name, unseen + start)
            err_told = np.abs(np.array([told.predict(p + start) for p in unseen]) - want).max()
            err_bank = np.abs(np.array([bank.predict(p) for p in unseen]) - want).max()
            assert err_bank <= err_told + 1e-3


def test_offsets_share_the_prior_and_the_likelihood_is_the_bank_s() -> None:
    mixture = FamilyMixture.fit(member_names("mixed", 30), member_kind, LAYOUT, harmonics=2)
    f = mixture.filter(sigma=0.003, phase_offsets=8)
    np.testing.assert_array_equal(f.component, np.repeat([0, 1, 2], 8))
    np.testing.assert_allclose(f.posterior, mixture.weights)
    np.testing.assert_allclose(f.weights, np.repeat(mixture.weights / 8, 8))
    # a brute-force bank: one filter per component and offset, each told its own phase
    each = [c.filter(0.003) for c in mixture.components for _ in range(8)]
    log_w = np.log(np.repeat(mixture.weights / 8, 8))
    phases = (-2.0, -0.4, 0.7, 1.9, 2.6)
    for phase in (*phases, 0.4):
        y = _world("mixed-4003", np.array([phase + 0.3]))[0]
        ll = np.array([g.log_likelihood(phase + d, y) for g, d in zip(each, f.offset, strict=True)])
        # the bank's predictive density is the weighted sum of its filters', after updates too
        want = np.log(np.sum(np.exp(log_w + ll)))
        assert f.log_likelihood(phase, y) == pytest.approx(want, rel=1e-9)
        if phase not in phases:
            break
        f.update(phase, y)
        for g, d in zip(each, f.offset, strict=True):
            g.update(phase + d, y)
        log_w = log_w + ll
        log_w -= np.log(np.exp(log_w).sum())
    np.testing.assert_allclose(f.weights, np.exp(log_w), rtol=1e-9)
    brute = sum(
        w * g.predict(0.5 + d) for w, g, d in zip(np.exp(log_w), each, f.offset, strict=True)
    )
    np.testing.assert_allclose(f.predict(0.5), brute, rtol=1e-9)


def test_bad_banks_are_refused() -> None:
    g = FamilyGaussian.fit(member_names("mixed", 12), LAYOUT, harmonics=2)
    h = FamilyGaussian.fit(member_names("mixed", 12), LAYOUT, harmonics=3)
    with pytest.raises(ValueError, match="phase_offsets"):
        g.filter(0.003, phase_offsets=0)
    with pytest.raises(
        ValueError, match="share their harmonics and axes, got \\[\\(2, 3\\), \\(3, 3\\)\\]"
    ):
        FamilyFilter([g, h], np.array([0.5, 0.5]), 0.003)
    with pytest.raises(ValueError, match="2 positive probabilities summing to 1"):
        FamilyFilter([g, g], np.array([0.5, 0.6]), 0.003)
    with pytest.raises(ValueError, match="positive probabilities"):
        FamilyFilter([g, g], np.array([1.0, 0.0]), 0.003)
    with pytest.raises(ValueError, match="at least one component"):
        FamilyFilter([], np.ones(0), 0.003)


def test_a_mixture_of_sampled_paths_is_the_mixture_of_their_movements() -> None:
    names = member_names("mixed", 12)
    fitted = FamilyMixture.fit(names, member_kind, LAYOUT, harmonics=3)
    grid = np.linspace(-math.pi, math.pi, 360, endpoint=False)  # the grid fit samples on
    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for name in names:
        groups.setdefault(str(member_kind(name)), []).append((grid, _world(name, grid)))
    sampled = FamilyMixture.from_paths(groups, harmonics=3)
    assert sampled.kinds == fitted.kinds
    np.testing.assert_allclose(sampled.weights, fitted.weights)
    for a, b in zip(sampled.components, fitted.components, strict=True):
        np.testing.assert_allclose(a.mean, b.mean, atol=1e-12)
        np.testing.assert_allclose(a.cov, b.cov, atol=1e-12)
    with pytest.raises(ValueError, match="these have fewer"):
        FamilyMixture.from_paths({"polygon": groups["polygon"][:1]})

"""A linear-Gaussian model of a movement family: what the visible history says about the rest.

Every closed movement of the project runs through its curve at a constant rate, from the
curve's start at ``t = 0`` (:func:`nao_observe_env.geometry.primitives.sample_path`, smooth
timing), so the ball's world position at loop phase ``phi`` is a periodic function of
``phi``. Written as a Fourier series of ``H`` harmonics per axis,

    p(phi) = B(phi) c,    B(phi) = I_3 (x) [1, cos phi, ..., cos H phi, sin phi, ..., sin H phi],

one movement is one coefficient vector ``c`` (3 (2H + 1) numbers). :class:`FamilyGaussian`
fits ``c`` to each of a set of movements (noise-free, through the same reach mapping and
scene layout as the env) and keeps their mean ``mu`` and covariance ``S``: the family's
second-order statistics. :class:`GaussianFilter` is then the Bayes filter of that prior
under independent Gaussian observation noise of std ``sigma`` (information form): each
observation ``y`` at phase ``phi`` adds

    Lambda += B^T B / sigma^2,    eta += B^T y / sigma^2,    c_hat = Lambda^-1 eta,

from ``Lambda = S^-1``, ``eta = S^-1 mu``, and predicts ``B(phi) c_hat`` for any phase, seen
or not. Under that (assumed white) noise it is the linear least-mean-squares estimator of a
movement of the family from what was seen of it: the best linear predictor from the family's
mean and covariance. The presenter's real noise is correlated over a knot of the movement, so
on the env it is a strong linear predictor rather than the best one.

A family made of several kinds of curve (the ``mixed`` family's Lissajous curves, splines
and polygons) is closer to a mixture of such Gaussians than to one. :class:`FamilyMixture`
keeps one per kind, weighted by how many movements each has, and :class:`MixtureFilter`
runs one filter per kind, reweighting them by each one's predictive likelihood of every
observation (``N(y; B c_hat, B Lambda^-1 B^T + sigma^2 I)``, before the update) and predicting
their weighted mean.

:mod:`benchmarks.common.floors` uses it as a reference on a tracking id whose movements are
held-out members of a family: what the visible history allows a forward model trained on the
same members to predict behind the screen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hpcommon.checks import check_int, check_positive
from nao_observe_env.geometry.layout import SceneLayout
from nao_observe_env.geometry.primitives import (
    DEFAULT_REACH,
    ReachMapping,
    get_primitive,
    is_closed,
)

__all__ = [
    "FamilyFilter",
    "FamilyGaussian",
    "FamilyMixture",
    "GaussianFilter",
    "MixtureFilter",
    "fourier_rows",
]

#: Phases per loop at which each movement is sampled for its least-squares coefficients.
_GRID = 360


def fourier_rows(phase: np.ndarray | float, harmonics: int) -> np.ndarray:
    """``[1, cos k phi (k = 1..H), sin k phi (k = 1..H)]`` for each phase: (N, 2H + 1)."""
    k = np.arange(1, check_int("harmonics", harmonics, 0) + 1)
    kt = np.multiply.outer(np.atleast_1d(np.asarray(phase, dtype=float)), k)
    return np.concatenate([np.ones((kt.shape[0], 1)), np.cos(kt), np.sin(kt)], axis=1)


class FamilyFilter(Protocol):
    """What :class:`GaussianFilter` and :class:`MixtureFilter` both do."""

    def reset(self) -> None: ...
    def update(self, phase: float, position: np.ndarray) -> None: ...
    def predict(self, phase: float) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class FamilyGaussian:
    """A Gaussian over the Fourier coefficients of a family's movements (world frame, m).

    :param mean: (3 (2H + 1),) coefficient mean, axis-major (x's rows, then y's, then z's).
    :param cov: its covariance.
    :param harmonics: ``H``.
    :param movements: how many movements the statistics come from.
    """

    mean: np.ndarray
    cov: np.ndarray
    harmonics: int
    movements: int

    @classmethod
    def fit(
        cls,
        primitives: Sequence[str],
        layout: SceneLayout,
        *,
        harmonics: int = 6,
        reach: ReachMapping = DEFAULT_REACH,
        jitter: float = 1e-10,
    ) -> FamilyGaussian:
        """The statistics of ``primitives`` (registered, closed movements) as the env shows
        them: through ``reach`` into the presenter's torso frame, then ``layout`` into the
        world.

        :param jitter: added to the covariance's diagonal (m^2), so that a family with fewer
            movements than coefficients still has an invertible prior. So small a variance
            (against a noise of millimetres) keeps such a prior in the span of its movements.
        :raises ValueError: for fewer than two movements or an open one (an open curve sweeps
            back on every second loop, so its position is not a function of the phase).
        """
        names = list(primitives)
        if len(names) < 2:
            raise ValueError(f"a family's statistics need at least 2 movements, got {names!r}")
        check_positive("jitter", jitter)
        grid = np.linspace(-math.pi, math.pi, _GRID, endpoint=False)
        rows = fourier_rows(grid, harmonics)
        coefficients = []
        for name in names:
            curve = get_primitive(name)
            if not is_closed(curve):
                raise ValueError(
                    f"movement {name!r} is not closed: its position is not a function of the "
                    "loop phase, so it has no place in a family's Fourier statistics"
                )
            world = layout.presenter_to_world(reach.apply(curve(grid)))
            c, *_ = np.linalg.lstsq(rows, world, rcond=None)  # (2H + 1, 3)
            coefficients.append(c.T.ravel())
        stack = np.array(coefficients)
        cov = np.cov(stack.T) + jitter * np.eye(stack.shape[1])
        return cls(stack.mean(axis=0), cov, harmonics, len(names))

    def design(self, phase: float) -> np.ndarray:
        """``B(phi)``: the (3, 3 (2H + 1)) map from coefficients to a world position."""
        return np.kron(np.eye(3), fourier_rows(phase, self.harmonics))

    def filter(self, sigma: float) -> GaussianFilter:
        """A :class:`GaussianFilter` of this prior with observation noise std ``sigma`` (m)."""
        return GaussianFilter(self, check_positive("sigma", sigma))


class GaussianFilter:
    """The posterior over one movement's coefficients given what was seen of it (see the
    module's docstring).

    >>> import numpy as np
    >>> g = FamilyGaussian(np.zeros(3), np.eye(3), harmonics=0, movements=2)
    >>> f = g.filter(sigma=1.0)
    >>> f.update(0.0, np.array([2.0, 0.0, -2.0]))  # one unit-noise look at a unit prior
    >>> f.predict(1.0).round(6).tolist()
    [1.0, 0.0, -1.0]
    """

    def __init__(self, prior: FamilyGaussian, sigma: float) -> None:
        self.prior = prior
        self.sigma = check_positive("sigma", sigma)
        self._prior_precision = np.linalg.inv(prior.cov)
        self.reset()

    def reset(self) -> None:
        """Forget every observation: back to the family's mean."""
        self._precision = self._prior_precision.copy()
        self._eta = self._prior_precision @ self.prior.mean
        self.coefficients = self.prior.mean.copy()

    def update(self, phase: float, position: np.ndarray) -> None:
        """Take in one observed world position (3,) at loop phase ``phase``."""
        design = self.prior.design(phase)
        self._precision += design.T @ design / self.sigma**2
        self._eta += design.T @ np.asarray(position, dtype=float) / self.sigma**2
        self.coefficients = np.linalg.solve(self._precision, self._eta)

    def predict(self, phase: float) -> np.ndarray:
        """The posterior mean world position (3,) at loop phase ``phase``."""
        return self.prior.design(phase) @ self.coefficients

    def log_likelihood(self, phase: float, position: np.ndarray) -> float:
        """``log N(position; B c_hat, B Lambda^-1 B^T + sigma^2 I)``: how well the posterior
        so far predicted an observation at ``phase`` (before :meth:`update` takes it in)."""
        design = self.prior.design(phase)
        cov = design @ np.linalg.solve(self._precision, design.T) + self.sigma**2 * np.eye(3)
        residual = np.asarray(position, dtype=float) - design @ self.coefficients
        _, logdet = np.linalg.slogdet(cov)
        mahalanobis = float(residual @ np.linalg.solve(cov, residual))
        return -0.5 * (mahalanobis + logdet + 3 * math.log(2 * math.pi))


@dataclass(frozen=True, eq=False)
class FamilyMixture:
    """One :class:`FamilyGaussian` per kind of curve, with prior weights.

    :param kinds: the kinds' names.
    :param components: their Gaussians.
    :param weights: their prior probabilities (the share of movements of each kind).
    """

    kinds: tuple[str, ...]
    components: tuple[FamilyGaussian, ...]
    weights: np.ndarray

    @classmethod
    def fit(
        cls,
        primitives: Sequence[str],
        kind_of: Callable[[str], str],
        layout: SceneLayout,
        **kwargs: Any,
    ) -> FamilyMixture:
        """:meth:`FamilyGaussian.fit` on the movements of each kind (``kind_of(name)``).

        :param kwargs: go to :meth:`FamilyGaussian.fit` for each kind.
        :raises ValueError: for no movements, or a kind with fewer than two.
        """
        groups: dict[str, list[str]] = {}
        for name in primitives:
            groups.setdefault(kind_of(name), []).append(name)
        if not groups:
            raise ValueError("a family mixture needs movements, got none")
        small = {k: v for k, v in groups.items() if len(v) < 2}
        if small:
            raise ValueError(f"every kind needs at least 2 movements; these have fewer: {small!r}")
        kinds = tuple(sorted(groups))
        components = tuple(FamilyGaussian.fit(groups[k], layout, **kwargs) for k in kinds)
        counts = np.array([len(groups[k]) for k in kinds], dtype=float)
        return cls(kinds, components, counts / counts.sum())

    def filter(self, sigma: float) -> MixtureFilter:
        """A :class:`MixtureFilter` of these kinds with observation noise std ``sigma`` (m)."""
        return MixtureFilter(self, check_positive("sigma", sigma))


class MixtureFilter:
    """The posterior over the kind of curve and its coefficients (see the module's docstring).

    :attr posterior: the kinds' posterior probabilities.
    """

    def __init__(self, prior: FamilyMixture, sigma: float) -> None:
        self.prior = prior
        self._filters = [c.filter(check_positive("sigma", sigma)) for c in prior.components]
        self.reset()

    def reset(self) -> None:
        """Forget every observation: back to the prior weights and each kind's mean."""
        for f in self._filters:
            f.reset()
        self._log_weights = np.log(self.prior.weights)
        self.posterior = self.prior.weights.copy()

    def update(self, phase: float, position: np.ndarray) -> None:
        """Reweight the kinds by how well each predicted ``position``, then update each."""
        for i, f in enumerate(self._filters):
            self._log_weights[i] += f.log_likelihood(phase, position)
            f.update(phase, position)
        self._log_weights -= self._log_weights.max()
        weights = np.exp(self._log_weights)
        self.posterior = weights / weights.sum()

    def predict(self, phase: float) -> np.ndarray:
        """The posterior mean world position (3,) at ``phase``: the kinds' predictions,
        weighted by their posterior probabilities."""
        return sum(w * f.predict(phase) for w, f in zip(self.posterior, self._filters, strict=True))

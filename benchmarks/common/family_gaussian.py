"""A linear-Gaussian model of a movement family: what the visible history says about the rest.

Every closed movement of the project runs through its curve at a constant rate, from the
curve's start at ``t = 0`` (:func:`nao_observe_env.geometry.primitives.sample_path`, smooth
timing), so the ball's world position at loop phase ``phi`` is a periodic function of
``phi``. Written as a Fourier series of ``H`` harmonics per axis,

    p(phi) = B(phi) c,    B(phi) = I_3 (x) [1, cos phi, ..., cos H phi, sin phi, ..., sin H phi],

one movement is one coefficient vector ``c`` (3 (2H + 1) numbers). :class:`FamilyGaussian`
fits ``c`` to each of a set of movements (noise-free, through the same reach mapping and
scene layout as the env) and keeps their mean ``mu`` and covariance ``S``: the family's
second-order statistics. :class:`FamilyFilter` is then the Bayes filter of that prior under
independent Gaussian observation noise of std ``sigma``, a Kalman filter on ``c``: each
observation ``y`` at phase ``phi`` conditions the Gaussian over ``c`` on ``y = B(phi) c +
noise``, so after the looks ``Y`` (stacked, with the stacked ``B``) the posterior mean is

    c_hat = mu + S B^T (B S B^T + sigma^2 I)^-1 (Y - B mu),

and it predicts ``B(phi) c_hat`` for any phase, seen or not. Under that (assumed white)
noise it is the linear least-mean-squares estimator of a movement of the family from what
was seen of it: the best linear predictor from the family's mean and covariance. The
presenter's real noise is correlated over a knot of the movement, so on the env it is a
strong linear predictor rather than the best one.

A family made of several kinds of curve (the ``mixed`` family's Lissajous curves, splines
and polygons) is closer to a mixture of such Gaussians than to one. :class:`FamilyMixture`
keeps one per kind, weighted by how many movements each has; its filter runs one Kalman
filter per kind, reweights them by each one's predictive likelihood of every observation
(``N(y; B c_hat, B P B^T + sigma^2 I)``, before the update, with ``P`` the filter's
covariance) and predicts their weighted mean.

**Without the clock.** Where the phase is known only up to a constant (where in its loop
the movement was when the looks began), the filter runs each component at a grid of phase
offsets, weighted in the same way (``phase_offsets``): the likelihood finds the offset along
with the curve.

:mod:`benchmarks.common.floors` uses it as a reference on a tracking id whose movements are
held-out members of a family: what the visible history allows a forward model trained on the
same members to predict behind the screen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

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
    "fourier_fit",
    "fourier_rows",
]

#: Phases per loop at which each movement is sampled for its least-squares coefficients.
_GRID = 360


def fourier_rows(phase: np.ndarray | float, harmonics: int) -> np.ndarray:
    """``[1, cos k phi (k = 1..H), sin k phi (k = 1..H)]`` for each phase: (N, 2H + 1)."""
    k = np.arange(1, check_int("harmonics", harmonics, 0) + 1)
    kt = np.multiply.outer(np.atleast_1d(np.asarray(phase, dtype=float)), k)
    return np.concatenate([np.ones((kt.shape[0], 1)), np.cos(kt), np.sin(kt)], axis=1)


def fourier_fit(
    phases: np.ndarray, values: np.ndarray, harmonics: int
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares Fourier coefficients of one path: ``values`` (N, A) at ``phases`` (N,)
    -> (the coefficients (A (2H + 1),), axis-major as :meth:`FamilyGaussian.design` reads
    them, and the residuals (N, A))."""
    rows = fourier_rows(phases, harmonics)
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or len(values) != len(rows):
        raise ValueError(f"values must be ({len(rows)}, axes), one per phase, got {values.shape}")
    if len(rows) < rows.shape[1]:
        raise ValueError(
            f"{len(rows)} samples cannot fix {rows.shape[1]} coefficients per axis "
            f"({harmonics} harmonics)"
        )
    c, *_ = np.linalg.lstsq(rows, values, rcond=None)  # (2H + 1, A)
    return c.T.ravel(), values - rows @ c


@dataclass(frozen=True, eq=False)
class FamilyGaussian:
    """A Gaussian over the Fourier coefficients of a family's movements (world frame, m, or
    any other: image units for :meth:`from_paths` of image rows).

    :param mean: (A (2H + 1),) coefficient mean, axis-major (x's rows, then y's, then z's),
        for paths of ``A`` axes (3 in the world).
    :param cov: its covariance.
    :param harmonics: ``H``.
    :param movements: how many movements the statistics come from.
    :param scatter: the root mean square of the paths' residuals about their own series
        (:meth:`from_paths`; NaN where not known).
    """

    mean: np.ndarray
    cov: np.ndarray
    harmonics: int
    movements: int
    scatter: float = float("nan")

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
        grid = np.linspace(-math.pi, math.pi, _GRID, endpoint=False)
        paths = []
        for name in names:
            curve = get_primitive(name)
            if not is_closed(curve):
                raise ValueError(
                    f"movement {name!r} is not closed: its position is not a function of the "
                    "loop phase, so it has no place in a family's Fourier statistics"
                )
            paths.append((grid, layout.presenter_to_world(reach.apply(curve(grid)))))
        return cls.from_paths(paths, harmonics=harmonics, jitter=jitter)

    @classmethod
    def from_paths(
        cls,
        paths: Sequence[tuple[np.ndarray, np.ndarray]],
        *,
        harmonics: int = 6,
        jitter: float = 1e-10,
    ) -> FamilyGaussian:
        """The statistics of sampled paths: ``(phases (N,), values (N, A))`` each, every one
        with the same ``A`` axes (:func:`fourier_fit`).

        :param jitter: added to the covariance's diagonal (see :meth:`fit`).
        :raises ValueError: for fewer than two paths or paths of different axes.
        """
        if len(paths) < 2:
            raise ValueError(f"a family's statistics need at least 2 paths, got {len(paths)}")
        check_positive("jitter", jitter)
        fits = [fourier_fit(p, v, harmonics) for p, v in paths]
        stack = np.array([c for c, _ in fits])
        cov = np.cov(stack.T) + jitter * np.eye(stack.shape[1])
        scatter = float(np.sqrt(np.mean(np.concatenate([r for _, r in fits]) ** 2)))
        return cls(stack.mean(axis=0), cov, harmonics, len(paths), scatter)

    @property
    def axes(self) -> int:
        """``A``: the dimensions of a position (3 in the world)."""
        return self.mean.size // (2 * self.harmonics + 1)

    def design(self, phase: float) -> np.ndarray:
        """``B(phi)``: the (A, A (2H + 1)) map from coefficients to a position."""
        return np.kron(np.eye(self.axes), fourier_rows(phase, self.harmonics))

    def filter(self, sigma: float, *, phase_offsets: int | None = None) -> FamilyFilter:
        """A :class:`FamilyFilter` of this prior with observation noise std ``sigma`` (in the
        paths' units: m in the world); ``phase_offsets``: see :class:`FamilyFilter`."""
        return FamilyFilter([self], np.ones(1), sigma, phase_offsets=phase_offsets)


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
        return cls._of_groups(groups, lambda names: FamilyGaussian.fit(names, layout, **kwargs))

    @classmethod
    def from_paths(
        cls, paths: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]], **kwargs: Any
    ) -> FamilyMixture:
        """:meth:`FamilyGaussian.from_paths` on the sampled paths of each kind
        (``{kind: [(phases, values), ...]}``).

        :param kwargs: go to :meth:`FamilyGaussian.from_paths` for each kind.
        :raises ValueError: for no paths, or a kind with fewer than two.
        """
        return cls._of_groups(paths, lambda group: FamilyGaussian.from_paths(group, **kwargs))

    @classmethod
    def _of_groups(
        cls, groups: Mapping[str, Sequence[Any]], fit: Callable[[Sequence[Any]], FamilyGaussian]
    ) -> FamilyMixture:
        """One Gaussian per kind, ``fit`` to its group, weighted by the group's size."""
        if not groups:
            raise ValueError("a family mixture needs movements, got none")
        small = {k: v for k, v in groups.items() if len(v) < 2}
        if small:
            raise ValueError(f"every kind needs at least 2 movements; these have fewer: {small!r}")
        kinds = tuple(sorted(groups))
        components = tuple(fit(groups[k]) for k in kinds)
        counts = np.array([len(groups[k]) for k in kinds], dtype=float)
        return cls(kinds, components, counts / counts.sum())

    def filter(self, sigma: float, *, phase_offsets: int | None = None) -> FamilyFilter:
        """A :class:`FamilyFilter` of these kinds, weighted by :attr:`weights`, with
        observation noise std ``sigma`` (the paths' units); ``phase_offsets``: see
        :class:`FamilyFilter`."""
        return FamilyFilter(self.components, self.weights, sigma, phase_offsets=phase_offsets)


class FamilyFilter:
    """The posterior over a movement of the family given what was seen of it (see the
    module's docstring): a bank of Gaussian filters over the coefficients, one per component
    (a kind of curve, or the one Gaussian) and phase offset, weighted by how well each
    predicted every observation. It predicts their weighted mean.

    Each filter is a Kalman filter on the coefficients ``c`` (covariance form: the prior's
    covariance is never inverted), all of them batched in NumPy. An observation ``y`` at
    phase ``phi`` gives filter ``n`` (offset ``d_n``, ``B = B(phi + d_n)``) the innovation
    ``r = y - B c_n``, its covariance ``S = B P_n B^T + sigma^2 I`` and the update

        K = P_n B^T S^-1,    c_n += K r,    P_n -= K S K^T,

    and reweights it by ``N(r; 0, S)``, the filter's predictive likelihood of ``y``.

    :param components: the Gaussians (equal harmonics).
    :param weights: their prior probabilities.
    :param sigma: the observation noise std, in the paths' units (m in the world).
    :param phase_offsets: ``None`` when the phases given to :meth:`update` and
        :meth:`predict` are the movement's own (the clock is known). An integer ``M`` when
        they are known only up to a constant: each component then runs at ``M`` offsets
        ``2 pi (j + 1/2) / M`` (``j < M``), equally likely a priori, and the posterior over
        them finds where in its loop the movement is.
    :raises ValueError: for no components, weights that are not a distribution over them,
        components with different harmonics, a non-positive ``sigma`` or fewer than one
        offset.

    >>> import numpy as np
    >>> g = FamilyGaussian(np.zeros(3), np.eye(3), harmonics=0, movements=2)
    >>> f = g.filter(sigma=1.0)
    >>> f.update(0.0, np.array([2.0, 0.0, -2.0]))  # one unit-noise look at a unit prior
    >>> f.predict(1.0).round(6).tolist()
    [1.0, 0.0, -1.0]
    """

    def __init__(
        self,
        components: Sequence[FamilyGaussian],
        weights: np.ndarray,
        sigma: float,
        *,
        phase_offsets: int | None = None,
    ) -> None:
        components = list(components)
        weights = np.asarray(weights, dtype=float)
        if not components:
            raise ValueError("a family filter needs at least one component, got none")
        if (
            weights.shape != (len(components),)
            or (weights <= 0).any()
            or not np.isclose(weights.sum(), 1.0)
        ):
            raise ValueError(
                f"weights must be {len(components)} positive probabilities summing to 1, got "
                f"{weights!r}"
            )
        shapes = {(c.harmonics, c.axes) for c in components}
        if len(shapes) != 1:
            raise ValueError(
                f"the components must share their harmonics and axes, got {sorted(shapes)}"
            )
        self.harmonics, self.axes = shapes.pop()
        self.sigma = check_positive("sigma", sigma)
        if phase_offsets is None:
            offsets = np.zeros(1)
        else:
            m = check_int("phase_offsets", phase_offsets, 1)
            offsets = 2 * math.pi * (np.arange(m) + 0.5) / m
        n_c, n_o = len(components), len(offsets)
        #: component index and phase offset of each of the bank's filters
        self.component = np.repeat(np.arange(n_c), n_o)
        self.offset = np.tile(offsets, n_c)
        self._prior_mean = np.repeat(np.array([c.mean for c in components]), n_o, axis=0)
        self._prior_cov = np.repeat(np.array([c.cov for c in components]), n_o, axis=0)
        self._prior_log_weights = np.log(np.repeat(weights / n_o, n_o))
        self._n_components = n_c
        self.reset()

    def reset(self) -> None:
        """Forget every observation: back to the prior's weights and each component's mean."""
        self._mean = self._prior_mean.copy()
        self._cov = self._prior_cov.copy()
        self._log_weights = self._prior_log_weights.copy()

    @property
    def weights(self) -> np.ndarray:
        """Each filter's posterior probability."""
        return np.exp(self._log_weights)

    @property
    def coefficients(self) -> np.ndarray:
        """The bank's posterior mean coefficients (meaningful with a known clock, where
        every filter's coefficients are of the same phase)."""
        return self.weights @ self._mean

    @property
    def posterior(self) -> np.ndarray:
        """The components' posterior probabilities (summed over the offsets)."""
        return np.bincount(self.component, self.weights, minlength=self._n_components)

    def _rows(self, phase: float) -> np.ndarray:
        """(N, 2H + 1) Fourier rows of every filter at ``phase`` plus its offset."""
        return fourier_rows(float(phase) + self.offset, self.harmonics)

    def _innovation(self, phase: float, position: np.ndarray) -> tuple[np.ndarray, ...]:
        """Each filter's residual (N, A), ``P B^T`` (N, D, A) and innovation covariance
        (N, A, A) for an observation at ``phase``."""
        f = self._rows(phase)
        n, width = f.shape
        a = self.axes
        mean = self._mean.reshape(n, a, width)
        residual = np.asarray(position, dtype=float) - np.einsum("nf,naf->na", f, mean)
        # B = I_A (x) f^T: P B^T sums each axis block of P's columns against f
        pbt = np.einsum("nibg,ng->nib", self._cov.reshape(n, a * width, a, width), f)
        s = np.einsum("nf,nafb->nab", f, pbt.reshape(n, a, width, a)) + self.sigma**2 * np.eye(a)
        return residual, pbt, s

    def log_likelihood(self, phase: float, position: np.ndarray) -> float:
        """``log sum_n w_n N(position; B_n c_n, S_n)``: how well the bank predicted an
        observation at ``phase`` (before :meth:`update` takes it in)."""
        residual, _, s = self._innovation(phase, position)
        return float(np.logaddexp.reduce(self._log_weights + _log_normal(residual, s)))

    def update(self, phase: float, position: np.ndarray) -> None:
        """Reweight the filters by how well each predicted ``position`` (A,), seen at
        ``phase``, then take it into each."""
        residual, pbt, s = self._innovation(phase, position)
        self._log_weights = self._log_weights + _log_normal(residual, s)
        self._log_weights -= np.logaddexp.reduce(self._log_weights)  # log probabilities again
        gain = np.linalg.solve(s, pbt.transpose(0, 2, 1)).transpose(0, 2, 1)  # P B^T S^-1
        self._mean += np.einsum("nib,nb->ni", gain, residual)
        self._cov -= np.einsum("nib,njb->nij", gain, pbt)  # K S K^T = K (P B^T)^T
        self._cov = 0.5 * (self._cov + self._cov.transpose(0, 2, 1))

    def predict(self, phase: float) -> np.ndarray:
        """The posterior mean position (A,) at ``phase``: the filters' predictions,
        weighted by their posterior probabilities."""
        f = self._rows(phase)
        n, width = f.shape
        each = np.einsum("nf,naf->na", f, self._mean.reshape(n, self.axes, width))
        return self.weights @ each


def _log_normal(residual: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``log N(r_n; 0, S_n)`` for residuals (N, A) and covariances (N, A, A)."""
    solved = np.linalg.solve(cov, residual[..., None])[..., 0]
    sign, logdet = np.linalg.slogdet(cov)
    if (sign <= 0).any():
        raise FloatingPointError("an innovation covariance is not positive definite")
    k = residual.shape[-1]
    return -0.5 * (np.einsum("na,na->n", residual, solved) + logdet + k * math.log(2 * math.pi))

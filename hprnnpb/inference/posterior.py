"""The bank's posterior: how much each PB hypothesis of the online recogniser is believed, and
the recognition settings a checkpoint records for its model.

:class:`~hprnnpb.inference.online.OnlineRecognizer` runs a bank of PB hypotheses beside its
working PB, each with a forgetting sum of its squared prediction errors. While the object is
hidden it can fill in with the posterior mean of their predictions instead of the working
row's alone (``mixture``). On a movement the model has seen, one hypothesis explains the
history and the mean is its prediction. On a new one, no hypothesis does, each is wrong in
its own way, and their mean errs less than any one of them (the minimum-mean-squared-error
estimate under the posterior). Why it is on for some shipped models and not others, measured
on development episodes: ``docs/results/design_notes.md`` ("The bank's posterior mean").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hpcommon.checks import ArgumentTypeError, check_non_negative, check_positive

__all__ = [
    "RECOGNITION_DEFAULTS",
    "RECOGNITION_KEY",
    "bank_weights",
    "check_mixture",
    "check_recognition",
    "recognition_of",
]

#: The checkpoint metadata key of the recogniser keywords chosen for the model.
RECOGNITION_KEY = "recognition"
#: The recogniser keywords a checkpoint may record, with the recogniser's defaults (which
#: :class:`~hprnnpb.inference.online.OnlineRecognizer`'s signature takes from here).
RECOGNITION_DEFAULTS: dict[str, Any] = {
    "mixture": None,
    "hold": None,
    "ekf_noise": 0.01,
    "ekf_drift": 0.002,
}
#: The smallest per-step error variance the weights assume (image units squared).
_MIN_VARIANCE = 1e-12


def bank_weights(scores: np.ndarray, n_eff: float, tau: float) -> np.ndarray:
    """Posterior weights of the hypotheses from their error scores (not in the paper, whose
    recognition keeps one PB).

    Each hypothesis i has the forgetting sum S_i of its squared prediction errors over the
    ``n_eff`` steps that were scored (the forgetting's effective count). Under Gaussian
    errors of one unknown variance, estimated from the best hypothesis as
    sigma^2 = min_j S_j / n_eff, the log-likelihood of i is -S_i / (2 sigma^2). Errors along
    a trajectory are correlated, so the history holds fewer independent observations than
    steps: the likelihood is tempered by ``tau``, the errors' correlation length in steps:

        w_i = exp(-(S_i - min_j S_j) / (2 tau sigma^2)) / sum_m (same).

    :param scores: (K,) error sums, each >= 0.
    :param n_eff: the effective number of scored steps (> 0).
    :param tau: the tempering, in steps (> 0); larger: flatter weights.
    :returns: (K,) weights that sum to 1.
    """
    s = np.asarray(scores, dtype=np.float64)
    best = float(s.min())
    variance = max(best / n_eff, _MIN_VARIANCE)
    w = np.exp(-(s - best) / (2.0 * tau * variance))
    return w / w.sum()


def recognition_of(metadata: Mapping[str, Any] | None, *, complete: bool = False) -> dict[str, Any]:
    """The recogniser keywords a checkpoint's metadata records for its model
    (``metadata["recognition"]``, written by ``nao-observe set-recognition``); ``{}`` when it
    records none, so every keyword keeps its default.

    :param complete: also give the defaults of those it does not record
        (:data:`RECOGNITION_DEFAULTS`): everything a recogniser built from the checkpoint uses.

    :raises ValueError: for a key that is not one of :data:`RECOGNITION_DEFAULTS`, or a
        value the recogniser would refuse.
    """
    found = (metadata or {}).get(RECOGNITION_KEY)
    base = dict(RECOGNITION_DEFAULTS) if complete else {}
    if found is None:
        return base
    if not isinstance(found, Mapping):
        raise ArgumentTypeError(
            f"metadata[{RECOGNITION_KEY!r}] must be a mapping, got {type(found).__name__}"
        )
    unknown = sorted(set(found) - set(RECOGNITION_DEFAULTS))
    if unknown:
        raise ValueError(
            f"metadata[{RECOGNITION_KEY!r}] has unknown keys {unknown}; known: "
            f"{list(RECOGNITION_DEFAULTS)}"
        )
    out = base | dict(found)
    return {key: check_recognition(key, value) for key, value in out.items()}


def check_recognition(key: str, value: Any) -> Any:
    """``value`` checked as the recogniser setting ``key`` of :data:`RECOGNITION_DEFAULTS`:
    ``mixture`` and ``hold`` by :func:`check_mixture`, ``ekf_noise`` a positive and
    ``ekf_drift`` a non-negative finite number (as float).

    :raises ValueError: for an unknown key or a bad value (``TypeError`` for a non-number).
    """
    if key in ("mixture", "hold"):
        return check_mixture(value, key)
    if key == "ekf_noise":
        return check_positive(key, value)
    if key == "ekf_drift":
        return check_non_negative(key, value)
    raise ValueError(f"unknown recognition setting {key!r}; known: {list(RECOGNITION_DEFAULTS)}")


def check_mixture(value: Any, name: str = "mixture") -> float | None:
    """``value`` as a ``mixture`` (or ``hold``) setting: ``None`` (off) or a positive, finite
    number of steps."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ArgumentTypeError(f"{name} must be a number or None, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive, finite number of steps, got {value!r}")
    return float(value)

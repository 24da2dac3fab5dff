"""Numbers taken from the paper, in one place.

Source: Zhong, Cangelosi, Wermter, "Toward a self-organizing pre-symbolic neural model
representing sensorimotor primitives" (HP-RNNPB), Table "Network parameters"
(``tab:parameter``) and Table "Prediction error" (``tab:predict``) of
Frontiers in Behavioral Neuroscience 8:22 (2014).
"""

from __future__ import annotations

__all__ = [
    "ETA_DORSAL",
    "ETA_MAX",
    "ETA_MIN",
    "ETA_VENTRAL",
    "FEATURES",
    "LECUN_A",
    "LECUN_B",
    "M_GAMMA",
    "N_DORSAL",
    "N_PB_1",
    "N_PB_2",
    "N_VENTRAL",
    "PREDICTION_ERROR",
    "PREDICTION_ERROR_MAX",
    "TRAINING_SAMPLING_S",
    "XI_MINUS",
    "XI_PLUS",
]

#: Scaled hyperbolic tangent of LeCun et al. (1998), Eqs. hidden and PB-trans:
#: ``f(y) = LECUN_A * tanh(LECUN_B * y)``.
LECUN_A: float = 1.7159
LECUN_B: float = 2.0 / 3.0

# Table "Network parameters".
ETA_VENTRAL: float = 1.0e-5
"""Initial learning rate of every ventral-stream weight."""
ETA_DORSAL: float = 1.0e-3
"""Initial learning rate of every dorsal-stream weight."""
ETA_MAX: float = 1.0e-1
ETA_MIN: float = 1.0e-7
M_GAMMA: float = 1.0e-2
"""Proportionality constant of the PB units' adaptive updating rate (Eq. PB-error)."""
N_PB_1: int = 1
N_PB_2: int = 1
N_VENTRAL: int = 50
N_DORSAL: int = 50
XI_MINUS: float = 0.999999
XI_PLUS: float = 1.000001

# Experimental protocol ("Results").
TRAINING_SAMPLING_S: float = 0.2
"""The observer sampled the ball centroid every 0.2 s."""
FEATURES: tuple[str, ...] = ("yellow", "green")
"""Colour filters in input-layer order: yellow in the first layer, green in the second."""

#: Table "Prediction error": per output unit MSE of closed-loop generation.
PREDICTION_ERROR: dict[str, tuple[float, float, float, float]] = {
    "cosine,yellow": (2.28e-4, 8.09e-5, 7.29e-4, 8.63e-4),
    "cosine,green": (8.34e-4, 7.04e-4, 1.50e-4, 2.01e-4),
    "square,yellow": (3.91e-4, 9.64e-5, 1.74e-3, 3.23e-4),
    "square,green": (1.40e-3, 3.27e-4, 3.54e-4, 2.60e-4),
}
PREDICTION_ERROR_MAX: float = max(max(v) for v in PREDICTION_ERROR.values())

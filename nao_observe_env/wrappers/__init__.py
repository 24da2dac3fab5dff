"""The forward model in the env's loop, and the shipped forward models: the one run-time
bridge to hprnnpb. May import: nao_observe_env.geometry, .envs, hprnnpb, hpcommon."""

from nao_observe_env.wrappers.forward_model import (
    PREDICTION_BOUNDS,
    SURPRISE_SCALE,
    ForwardModelObservation,
)

__all__ = ["PREDICTION_BOUNDS", "SURPRISE_SCALE", "ForwardModelObservation"]

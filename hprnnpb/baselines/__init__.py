"""Learned baselines (an Elman RNN and a GRU without PB), trained on the same data with the
same budget as the HP-RNNPB and streamed like it. May import: hprnnpb.nn, .data, .inference,
.training, .io, hpcommon."""

from hprnnpb.baselines.files import load_predictor, save_predictor
from hprnnpb.baselines.fit import PredictorFit, fit_predictor
from hprnnpb.baselines.predictor import KINDS, PredictorConfig, RecurrentPredictor
from hprnnpb.baselines.streaming import StreamingPredictor

__all__ = [
    "KINDS",
    "PredictorConfig",
    "PredictorFit",
    "RecurrentPredictor",
    "StreamingPredictor",
    "fit_predictor",
    "load_predictor",
    "save_predictor",
]

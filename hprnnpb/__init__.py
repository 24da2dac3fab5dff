"""HP-RNNPB: the horizontal-product recurrent network with parametric bias units.

A PyTorch implementation of the HP-RNNPB of Zhong, Cangelosi and Wermter, "Toward a
self-organizing pre-symbolic neural model representing sensorimotor primitives", Frontiers
in Behavioral Neuroscience 8:22 (2014): learning (:func:`fit`), recognition
(:func:`recognize`) and prediction (:func:`generate`) modes, the paper's optimizer, online
recognition (:mod:`hprnnpb.online`; event time for data that move, then hold:
:mod:`hprnnpb.timing`), datasets, checkpoints and learned baselines. The library
imports torch, numpy and tqdm only; it never imports a simulator or an RL stack.
"""

from hprnnpb.checkpoint import Checkpoint, CheckpointError, load, read_metadata, save
from hprnnpb.config import EarlyStop, FitConfig, HPConfig
from hprnnpb.data import DatasetError, SequenceDataset, encode, pad
from hprnnpb.learning import FitResult, fit
from hprnnpb.model import HPRNNPB
from hprnnpb.pb import PB
from hprnnpb.prediction import generate
from hprnnpb.recognition import recognize

__version__ = "0.2.0"

__all__ = [
    "HPRNNPB",
    "PB",
    "Checkpoint",
    "CheckpointError",
    "DatasetError",
    "EarlyStop",
    "FitConfig",
    "FitResult",
    "HPConfig",
    "SequenceDataset",
    "encode",
    "fit",
    "generate",
    "load",
    "pad",
    "read_metadata",
    "recognize",
    "save",
]

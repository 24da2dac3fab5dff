"""HP-RNNPB: the horizontal-product recurrent network with parametric bias units.

A PyTorch implementation of the HP-RNNPB of Zhong, Cangelosi and Wermter, "Toward a
self-organizing pre-symbolic neural model representing sensorimotor primitives", Frontiers
in Behavioral Neuroscience 8:22 (2014): learning (:func:`fit`), recognition
(:func:`recognize`) and prediction (:func:`generate`) modes, the paper's optimizer, online
recognition (:mod:`hprnnpb.inference.online`; event time for data that move, then hold:
:mod:`hprnnpb.inference.timing`), datasets, checkpoints and learned baselines. The library
imports torch, numpy and tqdm only; it never imports a simulator or an RL stack.
"""

from hpcommon.encoding import encode
from hprnnpb.data.dataset import SequenceDataset, pad
from hprnnpb.data.errors import CheckpointError, DatasetError
from hprnnpb.inference.prediction import generate
from hprnnpb.inference.recognition import recognize
from hprnnpb.io.checkpoint import Checkpoint, load, read_metadata, save
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import EarlyStop, FitConfig
from hprnnpb.training.fit import fit
from hprnnpb.training.result import FitResult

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

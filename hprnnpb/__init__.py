"""HP-RNNPB: the horizontal-product recurrent network with parametric bias units.

A PyTorch implementation of Zhong, Cangelosi and Wermter's HP-RNNPB (see ``shared/paper``):
learning (:func:`fit`), recognition (:func:`recognize`) and prediction (:func:`generate`)
modes, the paper's optimizer, datasets and checkpoints. The library imports torch, numpy and
tqdm only; it never imports a simulator or an RL stack.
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

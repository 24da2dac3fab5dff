"""Sequence datasets: one ``.npz`` layout shared by the model, the simulator's recorder and
the benchmarks.

Layout (all arrays, read with ``allow_pickle=False``):

==============  ==============  =====================================================
key             shape / dtype   meaning
==============  ==============  =====================================================
``sequences``   (sum T_i, 2k)   all sequences concatenated, float32
``lengths``     (N,) int64      T_i of each sequence
``labels``      (N,) str        e.g. ``"cosine,yellow"`` (movement, colour)
``features``    (k,) str        colour filter of each input layer, e.g. yellow, green
``dt``          () float64      sampling period in seconds
``format``      () str          ``"hprnnpb-sequences"``
``version``     () int64        layout version (1)
==============  ==============  =====================================================

Coordinates are u = x / W and v = y / H of the ball's centroid in layer k of the colour
filter that saw it; every other layer is 0, so 0 only ever means "absent".
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from hpcommon.checks import one_line
from hpcommon.files import atomic_write
from hprnnpb.data.errors import DatasetError

__all__ = ["FORMAT", "VERSION", "Batch", "SequenceDataset", "pad"]

FORMAT = "hprnnpb-sequences"


VERSION = 1


_KEYS = ("sequences", "lengths", "labels", "features", "dt")


def _sniff(path: Path) -> None:
    """Refuse a file that cannot be an ``.npz`` (a zip archive) before numpy reads it."""
    if not path.is_file():
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file")
        raise DatasetError(f"{path} is not a file (an .npz dataset was expected)")
    with path.open("rb") as f:
        head = f.read(8)
    if head.startswith(b"PK"):
        return
    if head.startswith(b"\x93NUMPY"):
        raise DatasetError(f"{path} is a single array (.npy), not an .npz dataset")
    if not head:
        raise DatasetError(f"{path} is empty (0 bytes), not an .npz dataset")
    kind = "a text file" if head.isascii() else "another kind of file"
    raise DatasetError(
        f"{path} is not an .npz dataset ({kind}, starting {head!r}); write one with "
        "hprnnpb.SequenceDataset(...).save(path) or `nao-observe record`"
    )


@dataclass(frozen=True)
class SequenceDataset:
    """Variable-length sequences with labels.

    :param sequences: each (T_i, 2k), T_i >= 2; stored as float32.
    :param labels: one string per sequence, e.g. ``"square,green"``.
    :param features: the k colour-filter names, in input-layer order.
    :param dt: sampling period (s).
    """

    sequences: tuple[np.ndarray, ...]
    labels: tuple[str, ...]
    features: tuple[str, ...]
    dt: float

    def __post_init__(self) -> None:
        features = tuple(str(f) for f in self.features)
        if not features:
            raise DatasetError("features must name at least one colour filter")
        if len(set(features)) != len(features):
            raise DatasetError(f"features must be distinct, got {features}")
        width = 2 * len(features)
        seqs = []
        for i, s in enumerate(self.sequences):
            a = np.asarray(s, dtype=np.float32)
            if a.ndim != 2 or a.shape[1] != width:
                raise DatasetError(
                    f"sequence {i} has shape {a.shape}; expected (T, {width}) for "
                    f"{len(features)} features"
                )
            if a.shape[0] < 2:
                raise DatasetError(f"sequence {i} has {a.shape[0]} steps; at least 2 are needed")
            if not np.isfinite(a).all():
                raise DatasetError(f"sequence {i} contains NaN or inf")
            seqs.append(a)
        labels = tuple(str(label) for label in self.labels)
        if len(labels) != len(seqs):
            raise DatasetError(f"{len(labels)} labels for {len(seqs)} sequences")
        dt = float(self.dt)
        if not (np.isfinite(dt) and dt > 0):
            raise DatasetError(f"dt must be a positive number of seconds, got {self.dt!r}")
        object.__setattr__(self, "sequences", tuple(seqs))
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "features", features)
        object.__setattr__(self, "dt", dt)

    def __len__(self) -> int:
        return len(self.sequences)

    @property
    def n_features(self) -> int:
        """k, the number of colour-filter layers."""
        return len(self.features)

    @property
    def lengths(self) -> np.ndarray:
        """T_i of every sequence, (N,) int64."""
        return np.array([len(s) for s in self.sequences], dtype=np.int64)

    @property
    def classes(self) -> list[str]:
        """Distinct labels in first-seen order."""
        return list(dict.fromkeys(self.labels))

    def subset(self, indices: Sequence[int]) -> SequenceDataset:
        """The sequences at ``indices``, in that order."""
        return SequenceDataset(
            tuple(self.sequences[i] for i in indices),
            tuple(self.labels[i] for i in indices),
            self.features,
            self.dt,
        )

    def concat(self, other: SequenceDataset) -> SequenceDataset:
        """Both datasets, this one first; features and dt must agree."""
        if other.features != self.features or other.dt != self.dt:
            raise DatasetError(
                f"cannot join datasets with features/dt {self.features}/{self.dt} and "
                f"{other.features}/{other.dt}"
            )
        return SequenceDataset(
            self.sequences + other.sequences, self.labels + other.labels, self.features, self.dt
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the ``.npz`` atomically (a temporary file, then a rename)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise DatasetError(f"dataset files end in .npz, got {path}")
        arrays = {
            "sequences": np.concatenate(self.sequences, axis=0).astype(np.float32),
            "lengths": self.lengths,
            "labels": np.array(self.labels, dtype=np.str_),
            "features": np.array(self.features, dtype=np.str_),
            "dt": np.float64(self.dt),
            "format": np.str_(FORMAT),
            "version": np.int64(VERSION),
        }
        return atomic_write(path, lambda f: np.savez(f, **arrays))

    @classmethod
    def load(cls, path: str | os.PathLike) -> SequenceDataset:
        """Read and validate a file written by :meth:`save`."""
        path = Path(path)
        _sniff(path)
        try:
            npz = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise
        except Exception as exc:  # zip / format errors from numpy
            raise DatasetError(f"{path} is not a readable .npz dataset: {one_line(exc)}") from None
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise DatasetError(f"{path} is a single array (.npy), not an .npz dataset")
        with npz:
            missing = [k for k in _KEYS if k not in npz.files]
            if missing:
                raise DatasetError(f"{path} lacks the keys {missing} (has {sorted(npz.files)})")
            try:
                if "format" in npz.files and str(npz["format"]) != FORMAT:
                    raise DatasetError(f"{path} has format {str(npz['format'])!r}, not {FORMAT!r}")
                if "version" in npz.files and int(npz["version"]) != VERSION:
                    raise DatasetError(
                        f"{path} has layout version {int(npz['version'])}; this reader knows "
                        f"{VERSION}"
                    )
                flat = npz["sequences"]
                lengths = npz["lengths"]
                label_array = npz["labels"]
                feature_array = npz["features"]
                dt_array = npz["dt"]
            except DatasetError:
                raise
            except ValueError as exc:  # object arrays refused by allow_pickle=False
                raise DatasetError(
                    f"{path} holds arrays of an unsupported type: {one_line(exc)}"
                ) from None
            except Exception as exc:  # damaged members: bad CRC, truncated data, ...
                raise DatasetError(f"{path} is a damaged .npz dataset: {one_line(exc)}") from None
        if flat.ndim != 2 or flat.dtype.kind not in "fiu":
            raise DatasetError(
                f"{path}: sequences must be a 2-D array of numbers, got shape {flat.shape} "
                f"({flat.dtype})"
            )
        if lengths.ndim != 1 or lengths.dtype.kind not in "iu":
            raise DatasetError(
                f"{path}: lengths must be 1-D integers, got shape {lengths.shape} ({lengths.dtype})"
            )
        if (lengths < 0).any() or int(lengths.sum()) != flat.shape[0]:
            raise DatasetError(
                f"{path}: lengths sum to {int(lengths.sum())} but sequences has "
                f"{flat.shape[0]} rows (lengths must be >= 0 and sum to the rows)"
            )
        for name, array in (("labels", label_array), ("features", feature_array)):
            if array.ndim != 1 or array.dtype.kind != "U":
                raise DatasetError(
                    f"{path}: {name} must be a 1-D array of str, got shape {array.shape} "
                    f"({array.dtype})"
                )
        if dt_array.shape != () or dt_array.dtype.kind not in "fiu":
            raise DatasetError(
                f"{path}: dt must be a scalar number (s), got {dt_array.dtype} of shape "
                f"{dt_array.shape}"
            )
        labels = [str(x) for x in label_array]
        features = tuple(str(x) for x in feature_array)
        dt = float(dt_array)
        bounds = np.cumsum(lengths)[:-1]
        try:
            return cls(tuple(np.split(flat, bounds)), tuple(labels), features, dt)
        except DatasetError as exc:
            raise DatasetError(f"{path}: {exc}") from None


@dataclass(frozen=True)
class Batch:
    """Padded teacher-forcing batch.

    ``inputs[i, t]`` is s^b(t) and ``targets[i, t]`` is s^b(t+1); ``mask[i, t]`` is 1 where
    that target exists (t < T_i - 1).
    """

    inputs: torch.Tensor
    targets: torch.Tensor
    mask: torch.Tensor
    lengths: torch.Tensor


def pad(
    sequences: Sequence[np.ndarray | torch.Tensor],
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
    width: int | None = None,
) -> Batch:
    """Zero-pad sequences of varying length into one :class:`Batch`.

    :param sequences: (T_i, 2k) arrays or tensors, T_i >= 2, all finite.
    :param dtype, device: of the batch's tensors.
    :param width: the number of features a model expects (2k), checked when given.

    :raises ValueError: naming the sequence that is empty, ragged, too short or not finite, or
        the width that does not fit the model.
    """
    if len(sequences) == 0:
        raise ValueError("no sequences given")
    tensors = [
        s.detach().to("cpu", dtype)
        if isinstance(s, torch.Tensor)
        else torch.as_tensor(np.asarray(s), dtype=dtype)
        for s in sequences
    ]
    widths = {t.shape[-1] for t in tensors if t.ndim == 2}
    if any(t.ndim != 2 for t in tensors) or len(widths) != 1:
        raise ValueError(
            f"sequences must all be (T_i, 2k) with one width, got shapes "
            f"{[tuple(t.shape) for t in tensors]}"
        )
    if width is not None and widths != {width}:
        raise ValueError(f"sequences have {widths.pop()} features but the model expects {width}")
    for i, t in enumerate(tensors):
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"sequence {i} contains NaN or inf")
    lengths = torch.tensor([t.shape[0] for t in tensors])
    if int(lengths.min()) < 2:
        raise ValueError("every sequence needs at least 2 steps (one input and its target)")
    full = torch.nn.utils.rnn.pad_sequence(tensors, batch_first=True)
    steps = torch.arange(full.shape[1] - 1)
    mask = (steps.unsqueeze(0) < (lengths - 1).unsqueeze(1)).to(dtype)
    return Batch(
        full[:, :-1].to(device), full[:, 1:].to(device), mask.to(device), lengths.to(device)
    )

"""Checkpoints: model, config, the learned PB table, the training settings and metadata.

The file is a plain dict of tensors, strings and numbers, so it loads with
``torch.load(weights_only=True)`` (a pickle that would build Python objects is refused
without running it); it is written atomically (temporary file, then rename).

Layout (version 1; ``fit_config`` and ``metadata`` are optional, so older files still load):

==================  =====================================================================
key                 content
==================  =====================================================================
``format``          ``"hprnnpb-checkpoint"``
``version``         1
``config``          :meth:`HPConfig.to_dict`
``state_dict``      the weights (the paper's symbols)
``pb``              ``{"rho_d": (N, n_1), "rho_v": (N, n_2)}``, one row per training sequence
``labels``          list of N str, or ``None``
``fit``             loss history, epochs, stopped_early, diverged, optimizer, seconds
``fit_config``      :meth:`FitConfig.to_dict` of the run (plain types)
``metadata``        a dict of plain types given to :func:`save` (e.g. how the data were made)
==================  =====================================================================
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path
from typing import Any, NamedTuple

import torch

from hpcommon.checks import ArgumentTypeError
from hpcommon.files import atomic_write
from hprnnpb.data.errors import CheckpointError
from hprnnpb.data.files import check_format, load_torch_file
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.result import FitResult

__all__ = [
    "FORMAT",
    "VERSION",
    "Checkpoint",
    "CheckpointError",
    "load",
    "read_metadata",
    "save",
    "weights_digest",
]

FORMAT = "hprnnpb-checkpoint"
VERSION = 1
_WHAT = "hprnnpb checkpoint"


class _Pair(NamedTuple):
    model: HPRNNPB
    fit_result: FitResult


class Checkpoint(_Pair):
    """What :func:`load` returns: ``model, fit_result = load(path)``, plus ``.metadata``
    (the plain-data dict given to :func:`save`, ``{}`` when none was)."""

    metadata: dict[str, Any]

    def __new__(
        cls, model: HPRNNPB, fit_result: FitResult, metadata: dict[str, Any] | None = None
    ) -> Checkpoint:
        self = super().__new__(cls, model, fit_result)
        self.metadata = dict(metadata or {})
        return self


def _check_table(config: HPConfig, pb: PB, labels: object) -> None:
    """The PB table must fit the config, and labels (if any) be one string per PB row."""
    if len(pb) == 0:
        raise ValueError("the fit result holds no PB rows")
    widths = (pb.rho_d.shape[1], pb.rho_v.shape[1])
    if widths != (config.n_pb_dorsal, config.n_pb_ventral):
        raise ValueError(
            f"PB widths {widths} do not match the config "
            f"({config.n_pb_dorsal}, {config.n_pb_ventral})"
        )
    if labels is not None:
        if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
            raise ValueError(f"labels must be a list of str, got {type(labels).__name__}")
        if len(labels) != len(pb):
            raise ValueError(f"{len(labels)} labels for {len(pb)} PB rows")


def plain(value: Any, where: str = "metadata") -> Any:
    """``value`` as plain JSON-like data (dict with str keys, list, str, int, float, bool,
    None; tuples become lists).

    :raises TypeError: naming the first value of another type.
    """
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ArgumentTypeError(f"{where} keys must be str, got {k!r}")
            out[k] = plain(v, f"{where}[{k!r}]")
        return out
    if isinstance(value, list | tuple):
        return [plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # numpy / torch scalars
        return plain(value.item(), where)
    raise ArgumentTypeError(
        f"{where} must hold plain data only, got {type(value).__name__}: {value!r}"
    )


def save(
    path: str | os.PathLike,
    model: HPRNNPB,
    fit_result: FitResult,
    metadata: dict[str, Any] | None = None,
) -> Path:
    """Write ``model`` (weights + config), ``fit_result`` (PB table, labels, history, the
    run's :class:`~hprnnpb.FitConfig`) and ``metadata`` (plain data: readable without any
    other package, e.g. the settings that made the data and the command that trained it).

    Example:
        >>> import tempfile, pathlib, numpy as np
        >>> from hprnnpb import HPRNNPB, HPConfig, fit, save, load
        >>> model = HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0)
        >>> seq = np.tile([0.3, 0.5, 0.0, 0.0], (6, 1)).astype(np.float32)
        >>> result = fit(model, [seq], ["line,yellow"], epochs=3, progress=False)
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "model.pt"
        >>> _ = save(path, model, result, metadata={"made_by": "doctest"})
        >>> load(path).metadata["made_by"]
        'doctest'
    """
    labels = None if fit_result.labels is None else [str(x) for x in fit_result.labels]
    _check_table(model.config, fit_result.pb, labels)
    meta = plain(dict(metadata or {}))
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "pb": {
            "rho_d": fit_result.pb.rho_d.detach().cpu(),
            "rho_v": fit_result.pb.rho_v.detach().cpu(),
        },
        "labels": labels,
        "fit": {
            "loss_history": torch.tensor(fit_result.loss_history, dtype=torch.float64),
            "epochs": int(fit_result.epochs),
            "stopped_early": bool(fit_result.stopped_early),
            "diverged": bool(fit_result.diverged),
            "optimizer": str(fit_result.optimizer),
            "seconds": float(fit_result.seconds),
        },
        "fit_config": None if fit_result.config is None else plain(fit_result.config.to_dict()),
        "metadata": meta,
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def _payload(path: str | os.PathLike, map_location: str | torch.device) -> dict[str, Any]:
    payload = load_torch_file(path, _WHAT, map_location=map_location)
    check_format(payload, path, FORMAT, VERSION)
    return payload


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """Only the metadata of a checkpoint (``{}`` when it has none)."""
    meta = _payload(path, "cpu").get("metadata") or {}
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path} is a damaged {_WHAT}: metadata is not a dict")
    return meta


def load(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> Checkpoint:
    """Read a checkpoint written by :func:`save` (safely: ``weights_only=True``).

    :raises FileNotFoundError: if there is no such file.
    :raises CheckpointError: (one line naming the file) for anything else that is wrong.
    """
    payload = _payload(path, map_location)
    try:
        config = HPConfig.from_dict(payload["config"])
        model = HPRNNPB(config)
        state = payload["state_dict"]
        if not isinstance(state, dict) or not state:
            raise ValueError("state_dict is not a dict of tensors")
        first = next(iter(state.values()))
        for key, value in state.items():
            if not isinstance(value, torch.Tensor) or value.dtype != getattr(first, "dtype", None):
                raise ValueError(
                    f"state_dict[{key!r}] must be a tensor of one floating dtype with the rest,"
                    f" got {getattr(value, 'dtype', type(value).__name__)}"
                )
        if not first.is_floating_point():
            raise ValueError(f"state_dict holds {first.dtype} tensors, not floating point")
        model.to(dtype=first.dtype)
        model.load_state_dict(state)
        if not all(bool(torch.isfinite(p).all()) for p in model.parameters()):
            raise ValueError("the weights hold NaN or inf")
        pb = PB(payload["pb"]["rho_d"], payload["pb"]["rho_v"])
        _check_table(config, pb, payload["labels"])
        fit = payload["fit"]
        fit_config = payload.get("fit_config")
        meta = payload.get("metadata") or {}
        if not isinstance(meta, dict):
            raise ValueError("metadata is not a dict")
        result = FitResult(
            pb=pb,
            labels=payload["labels"],
            loss_history=[float(x) for x in fit["loss_history"]],
            epochs=int(fit["epochs"]),
            stopped_early=bool(fit["stopped_early"]),
            diverged=bool(fit.get("diverged", False)),
            optimizer=str(fit["optimizer"]),
            seconds=float(fit["seconds"]),
            config=None if fit_config is None else FitConfig.from_dict(fit_config),
        )
    except (KeyError, TypeError, ValueError, RuntimeError, StopIteration, AttributeError) as exc:
        msg = " ".join(str(exc).split())[:300]
        raise CheckpointError(f"{path} is a damaged {_WHAT}: {type(exc).__name__}: {msg}") from None
    model.eval()
    return Checkpoint(model.to(map_location), result, meta)


def weights_digest(model: HPRNNPB) -> str:
    """SHA-256 of a network's weights (every tensor of its state dict, by name, as float64
    bytes): the same for the same weights whatever the checkpoint's metadata, so a record can
    say which network it was made with."""
    h = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().double().contiguous().numpy().tobytes())
    return h.hexdigest()

"""Checkpoints: model, config and the learned PB table in one file.

The file is a plain dict of tensors, strings and numbers, so it loads with
``torch.load(weights_only=True)``; it is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import NamedTuple

import torch

from hprnnpb.config import HPConfig
from hprnnpb.learning import FitResult
from hprnnpb.model import HPRNNPB
from hprnnpb.pb import PB

FORMAT = "hprnnpb-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """A file that is not an hprnnpb checkpoint, or a damaged one."""


class Checkpoint(NamedTuple):
    """What :func:`load` returns: ``model, fit_result = load(path)``."""

    model: HPRNNPB
    fit_result: FitResult


def save(path: str | os.PathLike, model: HPRNNPB, fit_result: FitResult) -> Path:
    """Write ``model`` (weights + config) and ``fit_result`` (PB table, labels, history)."""
    path = Path(path)
    if len(fit_result.pb) == 0:
        raise ValueError("fit_result holds no PB rows")
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.config.to_dict(),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "pb": {
            "rho_d": fit_result.pb.rho_d.detach().cpu(),
            "rho_v": fit_result.pb.rho_v.detach().cpu(),
        },
        "labels": list(fit_result.labels) if fit_result.labels is not None else None,
        "fit": {
            "loss_history": torch.tensor(fit_result.loss_history, dtype=torch.float64),
            "epochs": int(fit_result.epochs),
            "stopped_early": bool(fit_result.stopped_early),
            "optimizer": str(fit_result.optimizer),
            "seconds": float(fit_result.seconds),
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> Checkpoint:
    """Read a checkpoint written by :func:`save` (safely: ``weights_only=True``)."""
    path = Path(path)
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:
        raise CheckpointError(f"{path} is not a readable hprnnpb checkpoint: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an hprnnpb checkpoint (no format {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"{path} has checkpoint version {payload.get('version')}, need {VERSION}"
        )
    try:
        config = HPConfig.from_dict(payload["config"])
        model = HPRNNPB(config)
        state = payload["state_dict"]
        first = next(iter(state.values()))
        model.to(dtype=first.dtype)
        model.load_state_dict(state)
        pb = PB(payload["pb"]["rho_d"], payload["pb"]["rho_v"])
        fit = payload["fit"]
        result = FitResult(
            pb=pb,
            labels=payload["labels"],
            loss_history=[float(x) for x in fit["loss_history"]],
            epochs=int(fit["epochs"]),
            stopped_early=bool(fit["stopped_early"]),
            optimizer=str(fit["optimizer"]),
            seconds=float(fit["seconds"]),
        )
    except (KeyError, TypeError, ValueError, RuntimeError, StopIteration) as exc:
        raise CheckpointError(f"{path} is a damaged hprnnpb checkpoint: {exc}") from exc
    model.eval()
    return Checkpoint(model.to(map_location), result)

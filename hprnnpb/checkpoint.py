"""Checkpoints: model, config and the learned PB table in one file.

The file is a plain dict of tensors, strings and numbers, so it loads with
``torch.load(weights_only=True)``; it is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import torch

from hprnnpb.config import HPConfig
from hprnnpb.files import atomic_write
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


def save(path: str | os.PathLike, model: HPRNNPB, fit_result: FitResult) -> Path:
    """Write ``model`` (weights + config) and ``fit_result`` (PB table, labels, history)."""
    labels = None if fit_result.labels is None else [str(x) for x in fit_result.labels]
    _check_table(model.config, fit_result.pb, labels)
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
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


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
        _check_table(config, pb, payload["labels"])
        fit = payload["fit"]
        result = FitResult(
            pb=pb,
            labels=payload["labels"],
            loss_history=[float(x) for x in fit["loss_history"]],
            epochs=int(fit["epochs"]),
            stopped_early=bool(fit["stopped_early"]),
            diverged=bool(fit.get("diverged", False)),
            optimizer=str(fit["optimizer"]),
            seconds=float(fit["seconds"]),
        )
    except (KeyError, TypeError, ValueError, RuntimeError, StopIteration) as exc:
        raise CheckpointError(f"{path} is a damaged hprnnpb checkpoint: {exc}") from exc
    model.eval()
    return Checkpoint(model.to(map_location), result)

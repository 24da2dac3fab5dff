"""Baseline predictor files: plain dicts of tensors read with ``torch.load(weights_only=True)``."""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from hpcommon.files import atomic_write
from hprnnpb.baselines.predictor import PredictorConfig, RecurrentPredictor
from hprnnpb.data.errors import CheckpointError
from hprnnpb.data.files import check_format, load_torch_file

__all__ = ["FORMAT", "VERSION", "load_predictor", "save_predictor"]

FORMAT = "hprnnpb-predictor"


VERSION = 1


def save_predictor(
    path: str | os.PathLike, module: RecurrentPredictor, metadata: dict[str, Any] | None = None
) -> Path:
    """Write the weights, config and plain-data metadata atomically."""
    from hprnnpb.io.checkpoint import plain

    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": asdict(module.config),
        "state_dict": {k: v.detach().cpu() for k, v in module.state_dict().items()},
        "metadata": plain(dict(metadata or {})),
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def load_predictor(path: str | os.PathLike) -> tuple[RecurrentPredictor, dict[str, Any]]:
    """Read a file of :func:`save_predictor`: ``(module, metadata)``."""
    what = "hprnnpb baseline predictor"
    payload = load_torch_file(path, what)
    check_format(payload, path, FORMAT, VERSION)
    try:
        module = RecurrentPredictor(PredictorConfig(**payload["config"]), seed=None)
        module.load_state_dict(payload["state_dict"])
        meta = dict(payload.get("metadata") or {})
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        line = str(exc).strip().splitlines()
        raise CheckpointError(f"{path} is a damaged {what}: {line[0] if line else exc}") from None
    module.eval()
    return module, meta

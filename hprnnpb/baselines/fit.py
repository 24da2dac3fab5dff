"""Training a baseline predictor with the same data, cost and budget as :func:`hprnnpb.fit`."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from hpcommon.progress import progress_bar
from hprnnpb.baselines.predictor import RecurrentPredictor
from hprnnpb.data.dataset import pad
from hprnnpb.nn.cost import energy
from hprnnpb.nn.threads import with_model_threads
from hprnnpb.training.config import FitConfig
from hprnnpb.training.schedules import closed_loop_mask, closed_loop_share, epoch_inputs

__all__ = ["PredictorFit", "fit_predictor"]


@dataclass(frozen=True)
class PredictorFit:
    """What :func:`fit_predictor` did: the cost per epoch, epochs and seconds."""

    loss_history: list[float]
    epochs: int
    seconds: float


@with_model_threads
def fit_predictor(
    module: RecurrentPredictor,
    sequences: Sequence[np.ndarray | torch.Tensor],
    config: FitConfig | None = None,
    *,
    progress: bool = True,
    threads: int | None = None,
    **overrides: Any,
) -> PredictorFit:
    """Train ``module`` in place like :func:`hprnnpb.fit` trains an HP-RNNPB (no PB).

    Uses ``epochs``, ``lr``, ``seed``, ``input_noise``, ``input_dropout``, ``closed_loop``
    (and its mode, span and warm-up) and ``grad_clip`` of the :class:`~hprnnpb.FitConfig`;
    one epoch is one full-batch Adam update on Eq. energy. The PB-specific fields are
    ignored; early stopping and time caps are not offered. ``threads``: torch threads, as
    :func:`hprnnpb.fit` (one for small networks).
    """

    config = (config or FitConfig()).replace(**overrides) if overrides else config or FitConfig()
    batch = pad(sequences, width=module.config.n_io)
    generator = torch.Generator().manual_seed(config.seed)
    opt = torch.optim.Adam(module.parameters(), lr=config.lr)
    history: list[float] = []
    t0 = time.perf_counter()
    module.train()
    for epoch in progress_bar(
        range(config.epochs), enabled=progress, desc="fit[baseline]", unit="epochs"
    ):
        inputs = epoch_inputs(batch, config, generator)
        share = closed_loop_share(config, epoch)
        keep = closed_loop_mask(
            batch.lengths,
            inputs.shape[1],
            share,
            config.closed_loop_mode,
            config.closed_loop_span,
            generator,
        )
        outputs = module.rollout(inputs, keep)[0] if share > 0 else module(inputs)[0]
        loss = energy(outputs, batch.targets, batch.mask)
        value = float(loss.detach())
        if not np.isfinite(value):
            raise FloatingPointError(f"the cost became {value} at epoch {epoch}; lower lr")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if config.grad_clip is not None:
            nn.utils.clip_grad_norm_(module.parameters(), config.grad_clip)
        opt.step()
        history.append(value)
    module.eval()
    return PredictorFit(history, config.epochs, time.perf_counter() - t0)

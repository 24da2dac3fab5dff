"""Learning mode: weights and one PB pair per training sequence, by BPTT on Eq. energy."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm.auto import tqdm

from hprnnpb import paper
from hprnnpb.cost import energy
from hprnnpb.data import pad
from hprnnpb.model import HPRNNPB
from hprnnpb.optim import AdaptiveRateGD, pb_learning_step
from hprnnpb.pb import PB
from hprnnpb.validation import is_int

OPTIMIZERS = ("adam", "paper")


@dataclass(frozen=True)
class EarlyStop:
    """When to stop before ``epochs``.

    Args:
        target_loss: stop once the epoch's cost C (summed over sequences) is <= this.
        patience: stop after this many epochs without an improvement of ``min_delta``.
        min_delta: the improvement that resets the patience counter.
    """

    target_loss: float | None = None
    patience: int | None = None
    min_delta: float = 0.0

    def __post_init__(self) -> None:
        if self.target_loss is None and self.patience is None:
            raise ValueError("EarlyStop needs target_loss or patience")
        if self.target_loss is not None and not math.isfinite(self.target_loss):
            raise ValueError(f"target_loss must be a finite number, got {self.target_loss}")
        if self.patience is not None and (not is_int(self.patience) or self.patience <= 0):
            raise ValueError(f"patience must be a positive int, got {self.patience!r}")
        if not (math.isfinite(self.min_delta) and self.min_delta >= 0):
            raise ValueError(f"min_delta must be a finite number >= 0, got {self.min_delta}")


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit` learned besides the weights.

    Attributes:
        pb: the learned PB, one row per training sequence.
        labels: the training labels (or ``None``).
        loss_history: Eq. energy C over the training set, per epoch (before its update).
        epochs: epochs run.
        stopped_early: whether ``early_stop``, ``max_seconds`` or a divergence ended training.
        optimizer: ``"adam"`` or ``"paper"``.
        seconds: wall-clock training time.
    """

    pb: PB
    labels: list[str] | None
    loss_history: list[float] = field(repr=False)
    epochs: int
    stopped_early: bool
    optimizer: str
    seconds: float
    diverged: bool = False
    """Whether the cost became non-finite (with ``stop_on_divergence``); the weights and PB
    are then those of the lowest-cost epoch."""

    @property
    def final_loss(self) -> float:
        """The cost C of the last epoch (NaN when no epoch ran)."""
        return self.loss_history[-1] if self.loss_history else float("nan")


def _stream_groups(model: HPRNNPB, dorsal_lr: float, ventral_lr: float) -> list[dict]:
    """One parameter group per stream (the paper gives the streams different rates)."""
    params = dict(model.named_parameters())
    dorsal = [params[n] for n in HPRNNPB.DORSAL if n in params]
    ventral = [params[n] for n in HPRNNPB.VENTRAL if n in params]
    return [{"params": dorsal, "lr": dorsal_lr}, {"params": ventral, "lr": ventral_lr}]


def fit(
    model: HPRNNPB,
    sequences: Sequence[np.ndarray | torch.Tensor],
    labels: Sequence[str] | None = None,
    *,
    optimizer: str = "adam",
    epochs: int = 2000,
    seed: int = 0,
    early_stop: EarlyStop | float | None = None,
    progress: bool = True,
    lr: float = 3e-3,
    pb_lr: float = 3e-2,
    ventral_lr_scale: float = 1.0,
    max_seconds: float | None = None,
    input_noise: float = 0.0,
    input_dropout: float = 0.0,
    stop_on_divergence: bool = False,
    callback: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Train ``model`` in place on sequences of varying length (learning mode).

    Every sequence gets its own PB pair, initialised at rho = 0; one epoch is one full-batch
    BPTT pass of Eq. energy over all sequences followed by one update.

    Args:
        model: the network; its weights are updated in place.
        sequences: list of (T_i, 2k) arrays.
        labels: optional label per sequence, kept in the result.
        optimizer: ``"paper"``: the "Learning mode" section exactly (per-weight adaptive
            rates starting at 1e-3 dorsal / 1e-5 ventral, PB by Eq. PB-error);
            ``"adam"``: Adam on the weights (``lr``) and on rho (``pb_lr``).
        epochs: maximum number of epochs.
        seed: seeds the run's own random generator (the input noise), so a run is
            reproducible; torch's global generator is left alone.
        early_stop: an :class:`EarlyStop`, or a float read as ``EarlyStop(target_loss=...)``.
        progress: show a tqdm progress bar.
        lr, pb_lr: Adam step sizes of the weights and of rho (ignored by ``"paper"``).
        ventral_lr_scale: Adam's rate of the ventral-stream weights is ``lr`` times this
            (the paper starts the ventral stream 100 x slower than the dorsal one).
        max_seconds: wall-clock cap; training stops (early) when reached.
        input_noise: std of Gaussian noise added to the *present* input coordinates (the
            non-zero layers) afresh every epoch; targets stay clean. Not in the paper: it
            makes closed-loop generation robust to its own errors and pushes the
            sequence-constant information into PB. 0 disables it.
        input_dropout: probability that an input frame is blanked (all zeros: "no ball
            seen", as under occlusion) afresh every epoch, targets unchanged. Not in the
            paper: the network must then carry position and colour through its context and
            PB. 0 disables it.
        stop_on_divergence: when the cost becomes NaN or inf, end training, put back the
            weights and PB of the lowest-cost epoch and return (``FitResult.diverged``)
            instead of raising ``FloatingPointError``. Either way the weights are never
            updated with a non-finite cost.
        callback: called as ``callback(epoch, loss)`` after every epoch.

    Returns:
        A :class:`FitResult`.
    """
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {optimizer!r}")
    if not is_int(epochs) or epochs <= 0:
        raise ValueError(f"epochs must be a positive int, got {epochs!r}")
    if labels is not None and len(labels) != len(sequences):
        raise ValueError(f"{len(labels)} labels for {len(sequences)} sequences")
    if isinstance(early_stop, int | float) and not isinstance(early_stop, bool):
        early_stop = EarlyStop(target_loss=float(early_stop))
    if early_stop is not None and not isinstance(early_stop, EarlyStop):
        raise TypeError(f"early_stop must be an EarlyStop, a float or None, got {early_stop!r}")
    if not all(math.isfinite(x) and x > 0 for x in (lr, pb_lr, ventral_lr_scale)):
        raise ValueError(
            f"lr, pb_lr and ventral_lr_scale must be positive, got {lr}, {pb_lr}, "
            f"{ventral_lr_scale}"
        )
    if not (math.isfinite(input_noise) and input_noise >= 0):
        raise ValueError(f"input_noise must be a finite number >= 0, got {input_noise}")
    if not 0.0 <= input_dropout < 1.0:
        raise ValueError(f"input_dropout must be in [0, 1), got {input_dropout}")
    if max_seconds is not None and not max_seconds > 0:
        raise ValueError(f"max_seconds must be positive or None, got {max_seconds}")
    generator = torch.Generator(device=model.device).manual_seed(seed)
    batch = pad(sequences, dtype=model.dtype, device=model.device)
    if batch.inputs.shape[-1] != model.config.n_io:
        raise ValueError(
            f"sequences have {batch.inputs.shape[-1]} features but the model expects "
            f"{model.config.n_io}"
        )
    n = batch.inputs.shape[0]
    start = PB.zeros(n, model.config, dtype=model.dtype).to(model.device)
    rho_d = start.rho_d.clone().requires_grad_(True)
    rho_v = start.rho_v.clone().requires_grad_(True)
    if optimizer == "adam":
        opt: torch.optim.Optimizer = torch.optim.Adam(
            [
                *_stream_groups(model, lr, lr * ventral_lr_scale),
                {"params": [rho_d, rho_v], "lr": pb_lr},
            ],
            fused=model.device.type in ("cpu", "cuda"),
        )
    else:
        opt = AdaptiveRateGD(_stream_groups(model, paper.ETA_DORSAL, paper.ETA_VENTRAL))
    model.train()
    history: list[float] = []
    best, since_best, stopped, diverged = float("inf"), 0, False, False
    lowest, lowest_state = float("inf"), None
    t0 = time.perf_counter()
    bar = tqdm(range(epochs), desc=f"fit[{optimizer}]", disable=not progress, leave=False)
    epoch = 0
    for epoch in bar:
        opt.zero_grad(set_to_none=True)
        rho_d.grad = rho_v.grad = None
        inputs = batch.inputs
        if input_noise > 0:
            noise = torch.randn(
                inputs.shape, generator=generator, dtype=inputs.dtype, device=inputs.device
            )
            inputs = inputs + input_noise * noise * (inputs != 0)
        if input_dropout > 0:
            keep = torch.rand(
                inputs.shape[:2], generator=generator, dtype=inputs.dtype, device=inputs.device
            )
            inputs = inputs * (keep >= input_dropout).unsqueeze(-1)
        outputs, _ = model(inputs, PB(rho_d, rho_v))
        loss = energy(outputs, batch.targets, batch.mask)
        value = float(loss.detach())
        if not np.isfinite(value):  # before any update: the model keeps its last weights
            if not stop_on_divergence:
                raise FloatingPointError(f"the cost became {value} at epoch {epoch}; lower lr")
            diverged = stopped = True
            if lowest_state is not None:
                weights, (rho_d_best, rho_v_best) = lowest_state
                model.load_state_dict(weights)
                with torch.no_grad():
                    rho_d.copy_(rho_d_best)
                    rho_v.copy_(rho_v_best)
            break
        if stop_on_divergence and value < lowest:  # the state this cost was computed at
            lowest = value
            lowest_state = (
                {k: v.detach().clone() for k, v in model.state_dict().items()},
                (rho_d.detach().clone(), rho_v.detach().clone()),
            )
        loss.backward()
        opt.step()
        if optimizer == "paper":
            pb_learning_step(rho_d, rho_d.grad, batch.lengths)
            pb_learning_step(rho_v, rho_v.grad, batch.lengths)
        history.append(value)
        if callback is not None:
            callback(epoch, value)
        if progress and epoch % 20 == 0:
            bar.set_postfix(C=f"{value:.4g}")
        if early_stop is not None:
            if early_stop.target_loss is not None and value <= early_stop.target_loss:
                stopped = True
            if value < best - early_stop.min_delta:
                best, since_best = value, 0
            else:
                since_best += 1
                if early_stop.patience is not None and since_best >= early_stop.patience:
                    stopped = True
        if max_seconds is not None and time.perf_counter() - t0 >= max_seconds:
            stopped = True
        if stopped:
            break
    bar.close()
    model.eval()
    return FitResult(
        pb=PB(rho_d, rho_v).detach(),
        labels=[str(x) for x in labels] if labels is not None else None,
        loss_history=history,
        epochs=epoch if diverged else epoch + 1,
        stopped_early=stopped and (diverged or epoch + 1 < epochs),
        optimizer=optimizer,
        seconds=time.perf_counter() - t0,
        diverged=diverged,
    )

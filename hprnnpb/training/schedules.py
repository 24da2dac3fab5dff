"""What changes from epoch to epoch of a training run: the inputs' noise and blanked
frames, the fed-back (closed-loop) steps, the cold-start windows and the rate schedule."""

from __future__ import annotations

import math

import torch

from hprnnpb.data.dataset import Batch
from hprnnpb.training.config import FitConfig

__all__ = [
    "anneal_factor",
    "check_schedules",
    "closed_loop_mask",
    "closed_loop_share",
    "cold_start_windows",
    "epoch_inputs",
]


def closed_loop_mask(
    lengths: torch.Tensor,
    steps: int,
    share: float,
    mode: str,
    span: tuple[int, int],
    generator: torch.Generator,
) -> torch.Tensor:
    """Which input steps are fed from the data (1) or from the network's output (0).

    Step 0 always reads the data. ``"steps"``: each later step is fed back with probability
    ``share``; ``"windows"``: runs of fed-back steps with lengths uniform in ``span`` and
    data gaps between them drawn so that about ``share`` of each sequence is fed back.

    :param lengths: T_i of each sequence (N,); the mask has ``steps`` = max T_i - 1 columns.
    :param share: expected share of fed-back steps, in [0, 1].
    :param mode: ``"windows"`` or ``"steps"``.
    :param span: (shortest, longest) run in ``"windows"`` mode.
    :param generator: the run's random generator (the only source of randomness).

    :return: (N, steps) float mask.
    """
    n = lengths.shape[0]
    keep = torch.ones(n, steps)
    if share <= 0 or steps < 2:
        return keep
    device = generator.device
    if mode == "steps":
        keep = (torch.rand(n, steps, generator=generator, device=device) >= share).float().cpu()
        keep[:, 0] = 1.0
        beyond = torch.arange(steps).unsqueeze(0) >= (lengths.cpu() - 1).unsqueeze(1)
        return torch.where(beyond, torch.ones_like(keep), keep)
    lo, hi = span
    mean_run = (lo + hi) / 2
    mean_gap = mean_run * (1.0 - share) / share if share < 1 else 0.0
    for i in range(n):
        t, end = 1, int(lengths[i]) - 1
        # a first gap from [0, mean_gap] so runs are not locked to the sequence start
        t += int(float(torch.rand((), generator=generator, device=device)) * mean_gap)
        while t < end:
            run = int(torch.randint(lo, hi + 1, (), generator=generator, device=device))
            keep[i, t : min(t + run, end)] = 0.0
            uniform = float(torch.rand((), generator=generator, device=device))
            gap = -math.log1p(-uniform) * mean_gap
            t += run + max(1, round(gap)) if share < 1 else run
    return keep


def cold_start_windows(
    inputs: torch.Tensor, batch: Batch, span: int, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One window of ``span`` steps per sequence at a uniformly random start (whole
    windows where the sequence is long enough): inputs, targets and mask, (N, span, ...)."""
    n, steps = inputs.shape[:2]
    span = min(int(span), steps)
    room = (batch.lengths.to(inputs.device) - 1 - span).clamp(min=0)
    u = torch.rand(n, generator=generator, dtype=inputs.dtype, device=inputs.device)
    start = torch.floor(u * (room + 1).to(inputs.dtype)).long()
    rows = torch.arange(n, device=inputs.device)[:, None]
    cols = start[:, None] + torch.arange(span, device=inputs.device)[None, :]
    return inputs[rows, cols], batch.targets[rows, cols], batch.mask[rows, cols]


def closed_loop_share(config: FitConfig, epoch: int) -> float:
    """The fed-back share of one epoch: ``closed_loop`` after a linear warm-up."""
    ramp = config.closed_loop_warmup * config.epochs
    if ramp <= 0:
        return config.closed_loop
    return config.closed_loop * min(1.0, epoch / ramp)


def anneal_factor(config: FitConfig, epoch: int) -> float:
    """The factor of Adam's rates in one epoch: 1, then (``lr_anneal``) a linear fall to
    ``lr_anneal_floor`` over the last share of ``epochs``."""
    span = config.lr_anneal * config.epochs
    start = config.epochs - span
    if span <= 0 or epoch < start:
        return 1.0
    left = max(0.0, (config.epochs - 1 - epoch) / max(span - 1, 1.0))
    return config.lr_anneal_floor + (1.0 - config.lr_anneal_floor) * left


def check_schedules(stored: FitConfig, config: FitConfig, done: int) -> None:
    """A run resumed with other ``epochs`` ends as an uninterrupted one only where the
    schedules that depend on ``epochs`` (``lr_anneal``, ``closed_loop_warmup``) gave the
    epochs already run the same values under both.

    :raises ValueError: naming the epochs to resume with.
    """
    if stored.epochs == config.epochs:
        return
    for epoch in range(done):
        if anneal_factor(stored, epoch) != anneal_factor(config, epoch) or (
            closed_loop_share(stored, epoch) != closed_loop_share(config, epoch)
        ):
            raise ValueError(
                f"this training checkpoint ran {done} epochs of a {stored.epochs}-epoch run "
                "whose schedules depend on epochs (lr_anneal, closed_loop_warmup), and from "
                f"epoch {epoch} on they differ under epochs={config.epochs}: resume it with "
                f"epochs={stored.epochs}, or train runs you mean to extend with lr_anneal=0 "
                "and closed_loop_warmup=0"
            )


def epoch_inputs(batch: Batch, config: FitConfig, generator: torch.Generator) -> torch.Tensor:
    """The inputs of one epoch: noise on present coordinates, blanked frames."""
    inputs = batch.inputs
    if config.input_noise > 0:
        noise = torch.randn(
            inputs.shape, generator=generator, dtype=inputs.dtype, device=inputs.device
        )
        inputs = inputs + config.input_noise * noise * (inputs != 0)
    if config.input_dropout > 0:
        keep = torch.rand(
            inputs.shape[:2], generator=generator, dtype=inputs.dtype, device=inputs.device
        )
        inputs = inputs * (keep >= config.input_dropout).unsqueeze(-1)
    return inputs

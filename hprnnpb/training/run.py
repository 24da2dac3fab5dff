"""One training run: the epoch loop and everything it carries from one epoch to the next."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import torch

from hpcommon.progress import progress_bar
from hprnnpb import paper
from hprnnpb.data.dataset import Batch
from hprnnpb.nn.cost import energy, pb_cross_covariance
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.optim import AdaptiveRateGD, pb_learning_step
from hprnnpb.training.schedules import (
    anneal_factor,
    closed_loop_mask,
    closed_loop_share,
    cold_start_windows,
    epoch_inputs,
)
from hprnnpb.training.state import TrainingState
from hprnnpb.training.stopping import DivergenceGuard, EarlyStopping, StopRule, TimeLimit

__all__ = ["Run", "make_optimizer", "stream_groups"]


def stream_groups(model: HPRNNPB, dorsal_lr: float, ventral_lr: float) -> list[dict]:
    """One parameter group per stream (the paper gives the streams different rates)."""
    params = dict(model.named_parameters())
    dorsal = [params[n] for n in HPRNNPB.DORSAL if n in params]
    ventral = [params[n] for n in HPRNNPB.VENTRAL if n in params]
    return [{"params": dorsal, "lr": dorsal_lr}, {"params": ventral, "lr": ventral_lr}]


def make_optimizer(
    model: HPRNNPB, rho: list[torch.Tensor], config: FitConfig
) -> torch.optim.Optimizer:
    if config.optimizer == "adam":
        return torch.optim.Adam(
            [
                *stream_groups(model, config.lr, config.lr * config.ventral_lr_scale),
                {"params": rho, "lr": config.pb_lr},
            ],
            fused=model.device.type in ("cpu", "cuda"),
        )
    return AdaptiveRateGD(stream_groups(model, paper.ETA_DORSAL, paper.ETA_VENTRAL))


class Run:
    """One training run: everything the epoch loop carries from one epoch to the next."""

    def __init__(
        self,
        model: HPRNNPB,
        batch: Batch,
        config: FitConfig,
        fingerprint: str,
        seed: int,
    ) -> None:
        self.model, self.batch, self.config, self.fingerprint = model, batch, config, fingerprint
        self.seed = seed  # of the run's generator (a restart's: restart_seed)
        self.generator = torch.Generator(device=model.device).manual_seed(seed)
        start = PB.zeros(len(batch.lengths), model.config, dtype=model.dtype).to(model.device)
        self.rho_d = start.rho_d.clone().requires_grad_(True)
        self.rho_v = start.rho_v.clone().requires_grad_(True)
        self.opt = make_optimizer(model, [self.rho_d, self.rho_v], config)
        params = {**dict(model.named_parameters()), "rho_d": self.rho_d, "rho_v": self.rho_v}
        self.guard = DivergenceGuard(params, keep_lowest=config.stop_on_divergence)
        self.rules: dict[str, StopRule] = {}
        if config.early_stop is not None:
            self.rules["early_stop"] = EarlyStopping(config.early_stop)
        if config.max_seconds is not None:
            self.rules["time_limit"] = TimeLimit(config.max_seconds)
        self.history: list[float] = []
        self.done = 0  # epochs run
        self.stopped = False
        self.seconds_before, self.seconds = 0.0, 0.0
        self.restarts: dict[str, Any] = {}

    def epoch(self, epoch: int) -> float | None:
        """One full-batch epoch; returns its cost C, or ``None`` when it diverged (no update)."""
        config, batch, model = self.config, self.batch, self.model
        rho_d, rho_v = self.rho_d, self.rho_v
        self.opt.zero_grad(set_to_none=True)
        rho_d.grad = rho_v.grad = None
        inputs = epoch_inputs(batch, config, self.generator)
        share = closed_loop_share(config, epoch)
        keep = closed_loop_mask(
            batch.lengths.cpu(),
            inputs.shape[1],
            share,
            config.closed_loop_mode,
            config.closed_loop_span,
            self.generator,
        )
        pb = PB(rho_d, rho_v)
        outputs = model.rollout(inputs, pb, keep)[0] if share > 0 else model(inputs, pb)[0]
        loss = energy(outputs, batch.targets, batch.mask)
        value = float(loss.detach())
        if not self.guard.on_epoch(epoch, value):  # before any update: nothing non-finite lands
            return None
        if config.pb_decay > 0:  # the prior on rho: gradient only, the history keeps C
            loss = loss + 0.5 * config.pb_decay * ((rho_d**2).sum() + (rho_v**2).sum())
        if config.pb_decorrelation > 0 and len(rho_d) > 1:  # the disentangling prior
            loss = loss + config.pb_decorrelation * pb_cross_covariance(*pb.values)
        if config.cold_windows > 0:  # windows from a zero context: the PB must say how it moves
            win_in, win_tg, win_mask = cold_start_windows(
                inputs, batch, config.cold_window_span, self.generator
            )
            loss = loss + config.cold_windows * energy(model(win_in, pb)[0], win_tg, win_mask)
        loss.backward()
        if epoch < config.pb_v_delay:  # the PB schedule: PB^v waits, PB^d learns
            rho_v.grad = None
        if config.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(list(model.parameters()), config.grad_clip)
        if config.lr_anneal > 0 and config.optimizer == "adam":  # the bases: the config's
            factor = anneal_factor(config, epoch)
            bases = (config.lr, config.lr * config.ventral_lr_scale, config.pb_lr)
            for group, base in zip(self.opt.param_groups, bases, strict=True):
                group["lr"] = base * factor
        self.opt.step()
        if config.optimizer == "paper":
            for rho in (rho_d, rho_v):
                if rho.grad is not None:
                    pb_learning_step(rho, rho.grad, batch.lengths, gamma_max=config.pb_gamma_max)
        self.history.append(value)
        return value

    def capture(self) -> TrainingState:
        return TrainingState.capture(
            self.model,
            self.config,
            self.fingerprint,
            self.done,
            self.history,
            self.rho_d,
            self.rho_v,
            self.opt,
            self.generator,
            self.guard,
            self.rules,
            self.seconds_before + self.seconds,
            self.restarts,
        )

    def train(
        self,
        until: int,
        *,
        progress: bool = False,
        callback: Callable[[int, float], None] | None = None,
        checkpoint: str | os.PathLike | Callable[[TrainingState], None] | None = None,
        checkpoint_every: int | None = None,
        desc: str | None = None,
    ) -> None:
        """Run epochs ``done .. until - 1`` (or until a stop rule ends the run).

        :param checkpoint: where the training checkpoint goes every ``checkpoint_every``
            epochs and at the end: a path, or a function that takes the
            :class:`~hprnnpb.training.state.TrainingState`.
        """
        save = _saver(checkpoint)
        self.model.train()
        t0 = time.perf_counter()
        bar = progress_bar(
            range(self.done, until),
            enabled=progress,
            desc=desc or f"fit[{self.config.optimizer}]",
            initial=self.done,
            total=until,
            unit="epochs",
        )
        for epoch in bar:
            value = self.epoch(epoch)
            if value is None:
                self.stopped = True
                break
            self.done = epoch + 1
            if callback is not None:
                callback(epoch, value)
            if progress and epoch % 20 == 0:
                bar.set_postfix(C=f"{value:.4g}")
            verdicts = [rule.on_epoch(epoch, value) for rule in self.rules.values()]
            self.seconds += time.perf_counter() - t0
            t0 = time.perf_counter()
            if save is not None and checkpoint_every and self.done % checkpoint_every == 0:
                save(self.capture())
            if not all(verdicts):
                self.stopped = True
                break
        bar.close()
        self.seconds += time.perf_counter() - t0
        self.model.eval()
        if save is not None:
            save(self.capture())


def _saver(
    checkpoint: str | os.PathLike | Callable[[TrainingState], None] | None,
) -> Callable[[TrainingState], Any] | None:
    if checkpoint is None or callable(checkpoint):
        return checkpoint
    return lambda state: state.save(checkpoint)

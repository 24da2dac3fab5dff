"""Learning mode: weights and one PB pair per training sequence, by BPTT on Eq. energy.

:func:`fit` reads top to bottom: the settings (one :class:`~hprnnpb.FitConfig`), the set-up
(batch, PB, optimizer, stop rules, a resumed state), the epoch loop, the result. Training
checkpoints (:mod:`hprnnpb.training_state`) hold everything the loop carries between epochs,
so a run killed at any point and resumed ends bitwise equal to an uninterrupted one.
"""

from __future__ import annotations

import copy
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch

from hprnnpb import paper
from hprnnpb.config import OPTIMIZERS, RESTART_CRITERIA, EarlyStop, FitConfig
from hprnnpb.cost import energy, pb_cross_covariance
from hprnnpb.data import Batch, pad
from hprnnpb.model import HPRNNPB
from hprnnpb.optim import AdaptiveRateGD, pb_learning_step
from hprnnpb.pb import PB
from hprnnpb.progress import progress_bar
from hprnnpb.stopping import DivergenceGuard, EarlyStopping, StopRule, TimeLimit
from hprnnpb.training_state import TrainingState, data_fingerprint, load_training_state
from hprnnpb.validation import is_int

__all__ = [
    "OPTIMIZERS",
    "RESTART_CRITERIA",
    "EarlyStop",
    "FitConfig",
    "FitResult",
    "assignment_score",
    "checkpoint_keywords",
    "closed_loop_mask",
    "closed_loop_worst",
    "cold_start_windows",
    "fit",
    "recognised_worst",
    "resume_path",
]


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit` learned besides the weights.

    :ivar pb: the learned PB, one row per training sequence.
    :ivar labels: the training labels (or ``None``).
    :ivar loss_history: Eq. energy C over the training set, per epoch (before its update).
    :ivar epochs: epochs run by the network returned (with restarts: the winner's screening
        epochs included, the other restarts' not).
    :ivar stopped_early: whether early stopping, ``max_seconds`` or a divergence ended training.
    :ivar optimizer: ``"adam"`` or ``"paper"``.
    :ivar seconds: wall-clock training time, every restart's screening included (summed
        over resumed parts).
    :ivar diverged: whether the cost became non-finite (with ``stop_on_divergence``); the
        weights and PB are then those of the lowest-cost epoch.
    :ivar config: the settings of the run (``None`` for results loaded from checkpoints
        written before configs were saved).
    :ivar restart_scores: with ``restarts`` > 1, the training-data score of each restart
        after its screening epochs; ``restart_chosen`` the one that went on.
    """

    pb: PB
    labels: list[str] | None
    loss_history: list[float] = field(repr=False)
    epochs: int
    stopped_early: bool
    optimizer: str
    seconds: float
    diverged: bool = False
    config: FitConfig | None = None
    restart_scores: tuple[float, ...] = ()
    restart_chosen: int | None = None

    @property
    def final_loss(self) -> float:
        """The cost C of the last epoch (NaN when no epoch ran)."""
        return self.loss_history[-1] if self.loss_history else float("nan")


_CONFIG_FIELDS = frozenset(f.name for f in fields(FitConfig))


def _config_from(config: FitConfig | None, overrides: dict[str, Any]) -> FitConfig:
    """The run's settings: ``config`` (or the defaults) with keyword overrides applied.

    ``early_stop`` (an :class:`EarlyStop` or a float target cost) is accepted as the
    keyword it always was and spread over ``target_loss``, ``patience`` and ``min_delta``.
    """
    if config is not None and not isinstance(config, FitConfig):
        raise TypeError(f"config must be a FitConfig or None, got {type(config).__name__}")
    changes = dict(overrides)
    if "early_stop" in changes:
        rule = changes.pop("early_stop")
        if isinstance(rule, int | float) and not isinstance(rule, bool):
            rule = EarlyStop(target_loss=float(rule))
        if rule is not None and not isinstance(rule, EarlyStop):
            raise TypeError(f"early_stop must be an EarlyStop, a float or None, got {rule!r}")
        changes["target_loss"] = None if rule is None else rule.target_loss
        changes["patience"] = None if rule is None else rule.patience
        changes["min_delta"] = 0.0 if rule is None else rule.min_delta
    unknown = sorted(set(changes) - _CONFIG_FIELDS)
    if unknown:
        raise TypeError(
            f"fit() got unexpected keyword arguments {unknown}; FitConfig fields are "
            f"{sorted(_CONFIG_FIELDS)}"
        )
    base = config or FitConfig()
    return base.replace(**changes) if changes else base


def _stream_groups(model: HPRNNPB, dorsal_lr: float, ventral_lr: float) -> list[dict]:
    """One parameter group per stream (the paper gives the streams different rates)."""
    params = dict(model.named_parameters())
    dorsal = [params[n] for n in HPRNNPB.DORSAL if n in params]
    ventral = [params[n] for n in HPRNNPB.VENTRAL if n in params]
    return [{"params": dorsal, "lr": dorsal_lr}, {"params": ventral, "lr": ventral_lr}]


def _optimizer(model: HPRNNPB, rho: list[torch.Tensor], config: FitConfig) -> torch.optim.Optimizer:
    if config.optimizer == "adam":
        return torch.optim.Adam(
            [
                *_stream_groups(model, config.lr, config.lr * config.ventral_lr_scale),
                {"params": rho, "lr": config.pb_lr},
            ],
            fused=model.device.type in ("cpu", "cuda"),
        )
    return AdaptiveRateGD(_stream_groups(model, paper.ETA_DORSAL, paper.ETA_VENTRAL))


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


def _closed_loop_share(config: FitConfig, epoch: int) -> float:
    """The fed-back share of one epoch: ``closed_loop`` after a linear warm-up."""
    ramp = config.closed_loop_warmup * config.epochs
    if ramp <= 0:
        return config.closed_loop
    return config.closed_loop * min(1.0, epoch / ramp)


def _anneal_factor(config: FitConfig, epoch: int) -> float:
    """The factor of Adam's rates in one epoch: 1, then (``lr_anneal``) a linear fall to
    ``lr_anneal_floor`` over the last share of ``epochs``."""
    span = config.lr_anneal * config.epochs
    start = config.epochs - span
    if span <= 0 or epoch < start:
        return 1.0
    left = max(0.0, (config.epochs - 1 - epoch) / max(span - 1, 1.0))
    return config.lr_anneal_floor + (1.0 - config.lr_anneal_floor) * left


def _check_schedules(stored: FitConfig, config: FitConfig, done: int) -> None:
    """A run resumed with other ``epochs`` ends as an uninterrupted one only where the
    schedules that depend on ``epochs`` (``lr_anneal``, ``closed_loop_warmup``) gave the
    epochs already run the same values under both.

    :raises ValueError: naming the epochs to resume with.
    """
    if stored.epochs == config.epochs:
        return
    for epoch in range(done):
        if _anneal_factor(stored, epoch) != _anneal_factor(config, epoch) or (
            _closed_loop_share(stored, epoch) != _closed_loop_share(config, epoch)
        ):
            raise ValueError(
                f"this training checkpoint ran {done} epochs of a {stored.epochs}-epoch run "
                "whose schedules depend on epochs (lr_anneal, closed_loop_warmup), and from "
                f"epoch {epoch} on they differ under epochs={config.epochs}: resume it with "
                f"epochs={stored.epochs}, or train runs you mean to extend with lr_anneal=0 "
                "and closed_loop_warmup=0"
            )


def _epoch_inputs(batch: Batch, config: FitConfig, generator: torch.Generator) -> torch.Tensor:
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


def _check_checkpoint_args(
    checkpoint: str | os.PathLike | None, checkpoint_every: int | None
) -> None:
    if checkpoint_every is not None:
        if not is_int(checkpoint_every):
            raise TypeError(f"checkpoint_every must be an int, got {checkpoint_every!r}")
        if checkpoint_every <= 0:
            raise ValueError(f"checkpoint_every must be positive, got {checkpoint_every}")
        if checkpoint is None:
            raise ValueError("checkpoint_every needs checkpoint=PATH")


def fit(
    model: HPRNNPB,
    sequences: Sequence[np.ndarray | torch.Tensor],
    labels: Sequence[str] | None = None,
    config: FitConfig | None = None,
    *,
    progress: bool = True,
    callback: Callable[[int, float], None] | None = None,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: int | None = None,
    resume: str | os.PathLike | None = None,
    on_finalist: Callable[[int, HPRNNPB, PB, dict[str, Any]], None] | None = None,
    **overrides: Any,
) -> FitResult:
    """Train ``model`` in place on sequences of varying length (learning mode).

    Every sequence gets its own PB pair, initialised at rho = 0; one epoch is one full-batch
    BPTT pass of Eq. energy over all sequences followed by one update. The settings are one
    :class:`~hprnnpb.FitConfig`; its fields may also be given as keywords (they override
    ``config``), and ``early_stop=EarlyStop(...)`` or a float target cost still works.

    :param model: the network; its weights are updated in place.
    :param sequences: list of (T_i, 2k) arrays.
    :param labels: optional label per sequence, kept in the result.
    :param config: the run's settings (default ``FitConfig()``).
    :param progress: show a progress bar (only on a terminal).
    :param callback: called as ``callback(epoch, loss)`` after every epoch.
    :param checkpoint: where to write training checkpoints (atomically); see
        :mod:`hprnnpb.training_state`.
    :param checkpoint_every: write one every this many epochs (and at the end).
    :param resume: a training checkpoint to continue from (the same model config, dataset and
        settings, except that ``epochs`` may differ); its epochs count towards
        ``epochs``.
    :param on_finalist: with ``restart_finalists`` > 1, called as ``on_finalist(restart,
        model, pb, scores)`` when a finalist has trained to the end: its restart index, its
        network and trained PB (do not change them; copy what you keep) and
        ``{"rank", "errors", "closed_loop"}`` (what the choice among finalists compares,
        lowest first) with ``"loss_history"``, ``"seconds"`` and ``"diverged"``. A resumed
        run does not announce the finalists that had finished before.
    :param overrides: :class:`~hprnnpb.FitConfig` fields.

    :return: A :class:`FitResult`.

    Example:
        >>> import numpy as np
        >>> from hprnnpb import HPRNNPB, HPConfig, fit
        >>> t = np.linspace(0, 1, 10, dtype=np.float32)
        >>> seqs = [np.stack([0.2 + 0.5 * t, 0.5 + 0 * t, 0 * t, 0 * t], axis=1)]
        >>> result = fit(HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4)), seqs, epochs=5,
        ...              progress=False)
        >>> result.epochs, len(result.loss_history)
        (5, 5)
    """
    # -- settings ----------------------------------------------------------------------
    config = _config_from(config, overrides)
    if labels is not None and len(labels) != len(sequences):
        raise ValueError(f"{len(labels)} labels for {len(sequences)} sequences")
    _check_checkpoint_args(checkpoint, checkpoint_every)
    criterion = _criterion(config, labels)
    if config.restarts > 1 and criterion == "assignment":
        _where_what(labels, required=True)  # bad labels fail before any training

    # -- set-up: a resumed state, or the restarts' screening, or a fresh run ------------
    batch = pad(sequences, dtype=model.dtype, device=model.device, width=model.config.n_io)
    fingerprint = data_fingerprint(batch)
    scores: tuple[float, ...] = ()
    chosen: int | None = None
    if resume is not None:
        state = load_training_state(resume, model.config, config, fingerprint)
        run = _Run(model, batch, config, fingerprint, seed=config.seed)
        state.restore(model, run.rho_d, run.rho_v, run.opt, run.generator, run.guard, run.rules)
        run.history, run.done, run.seconds_before = state.history, state.epoch, state.seconds
        scores = tuple(state.restarts.get("scores", ()))
        chosen = state.restarts.get("chosen")
        finals = _Finalists.from_state(state.restarts, config)
        _check_schedules(FitConfig.from_dict(state.fit_config), config, state.epoch)
        if finals is not None:
            finals.pending[finals.stage] = run
    elif config.restarts > 1 and config.epochs > config.restart_epochs:
        runs, scores = _screen(model, batch, config, fingerprint, labels, progress, criterion)
        order = sorted(range(len(runs)), key=lambda i: -scores[i])  # stable: ties keep order
        chosen = order[0]
        finals = None
        going_on = order[: config.restart_finalists]  # (at most ``restarts`` of them)
        if len(going_on) > 1:
            start = {k: v.detach().clone() for k, v in model.state_dict().items()}
            finals = _Finalists(going_on, 0, [], start, config.epochs)
            finals.pending = {k: runs[i] for k, i in enumerate(going_on)}
        # the screening of the restarts that stop counts (kept through checkpoints)
        runs[chosen].seconds_before += sum(
            r.seconds for i, r in enumerate(runs) if i not in going_on
        )
        run = runs[chosen]
    else:
        run = _Run(model, batch, config, fingerprint, seed=config.seed)
        finals = None

    # -- the epoch loop (each finalist's, one after the other) ---------------------------
    train = {
        "progress": progress,
        "callback": callback,
        "checkpoint": checkpoint,
        "checkpoint_every": checkpoint_every,
    }
    if finals is None:
        run.restarts = {"scores": list(scores), "chosen": chosen}
        run.train(config.epochs, **train)
    else:
        run = finals.train_all(
            model, batch, config, fingerprint, labels, criterion, scores, train, on_finalist
        )
        chosen = finals.indices[finals.best]
    if run.model is not model:  # the winner of the restarts trained on a copy
        model.load_state_dict(run.model.state_dict())
    model.eval()

    # -- the result --------------------------------------------------------------------
    return FitResult(
        pb=PB(run.rho_d, run.rho_v).detach(),
        labels=[str(x) for x in labels] if labels is not None else None,
        loss_history=run.history,
        epochs=run.done,
        stopped_early=run.stopped and (run.guard.diverged or run.done < config.epochs),
        optimizer=config.optimizer,
        seconds=run.seconds_before + run.seconds,
        diverged=run.guard.diverged,
        config=config,
        restart_scores=scores,
        restart_chosen=chosen,
    )


class _Run:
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
        self.generator = torch.Generator(device=model.device).manual_seed(seed)
        start = PB.zeros(len(batch.lengths), model.config, dtype=model.dtype).to(model.device)
        self.rho_d = start.rho_d.clone().requires_grad_(True)
        self.rho_v = start.rho_v.clone().requires_grad_(True)
        self.opt = _optimizer(model, [self.rho_d, self.rho_v], config)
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
        inputs = _epoch_inputs(batch, config, self.generator)
        share = _closed_loop_share(config, epoch)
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
            factor = _anneal_factor(config, epoch)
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
        checkpoint: str | os.PathLike | None = None,
        checkpoint_every: int | None = None,
        desc: str | None = None,
    ) -> None:
        """Run epochs ``done .. until - 1`` (or until a stop rule ends the run)."""
        self.model.train()
        t0 = time.perf_counter()
        bar = progress_bar(
            range(self.done, until),
            enabled=progress,
            desc=desc or f"fit[{self.config.optimizer}]",
            initial=self.done,
            total=until,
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
            if checkpoint is not None and checkpoint_every and self.done % checkpoint_every == 0:
                self.capture().save(checkpoint)
            if not all(verdicts):
                self.stopped = True
                break
        bar.close()
        self.seconds += time.perf_counter() - t0
        self.model.eval()
        if checkpoint is not None:
            self.capture().save(checkpoint)


def _where_what(labels: Sequence[str] | None, *, required: bool = False) -> list[list[str]] | None:
    """The labels split as ``"where,what"`` with two values of each, else ``None``.

    :raises ValueError: with ``required``, for labels that are missing or do not read so.
    """
    parts = None if labels is None else [str(label).split(",") for label in labels]
    if parts is not None and not (
        all(len(p) == 2 for p in parts) and all(len({p[i] for p in parts}) == 2 for i in (0, 1))
    ):
        parts = None
    if parts is None and required:
        if labels is None:
            raise ValueError("restart_criterion='assignment' needs labels ('where,what')")
        raise ValueError(
            "restart_criterion='assignment' needs labels 'where,what' with two values of "
            f"each, got {sorted(set(labels))[:6]}"
        )
    return parts


def _criterion(config: FitConfig, labels: Sequence[str] | None) -> str:
    """The restart criterion in use: ``"auto"`` is assignment for 'where,what' labels."""
    if config.restart_criterion != "auto":
        return config.restart_criterion
    return "assignment" if _where_what(labels) is not None else "cost"


def _restart_seed(seed: int, restart: int) -> int:
    """Seed of restart ``restart`` (restart 0 keeps the run's own seed)."""
    return seed if restart == 0 else seed + 1_000_003 * restart


def _screened(
    model: HPRNNPB,
    batch: Batch,
    config: FitConfig,
    fingerprint: str,
    restart: int,
    progress: bool,
) -> _Run:
    """Restart ``restart`` trained for its screening epochs (restart 0 is ``model`` as
    given; the others re-draw the weights with :func:`_restart_seed`)."""
    candidate = copy.deepcopy(model)
    if restart > 0:
        candidate.reset_parameters(_restart_seed(config.seed, restart))
    run = _Run(candidate, batch, config, fingerprint, seed=_restart_seed(config.seed, restart))
    run.train(
        min(config.restart_epochs, config.epochs), progress=progress, desc=f"restart {restart}"
    )
    return run


def _screen(
    model: HPRNNPB,
    batch: Batch,
    config: FitConfig,
    fingerprint: str,
    labels: Sequence[str] | None,
    progress: bool,
    criterion: str,
) -> tuple[list[_Run], tuple[float, ...]]:
    """Train ``config.restarts`` initialisations for ``restart_epochs`` each and score each
    on the training data (higher is better)."""
    runs, scores = [], []
    for r in range(config.restarts):
        run = _screened(model, batch, config, fingerprint, r, progress)
        if criterion == "cost":
            score = -run.history[-1] if run.history else -math.inf
        else:
            score = assignment_score(
                PB(run.rho_d, run.rho_v).numpy(), labels, n_dorsal=model.config.n_pb_dorsal
            )
        runs.append(run)
        scores.append(float(score) if math.isfinite(score) else -math.inf)
    return runs, tuple(scores)


def _unpadded(batch: Batch) -> list[torch.Tensor]:
    """The sequences of ``batch`` as they were given (first input, then the targets)."""
    return [
        torch.cat([batch.inputs[i, :1], batch.targets[i, : length - 1]]).detach().cpu()
        for i, length in enumerate(batch.lengths.tolist())
    ]


def closed_loop_worst(model: HPRNNPB, pb: PB, batch: Batch) -> float:
    """The largest per-unit MSE of generating each sequence of ``batch`` from its own PB
    row and first step (the paper's prediction experiment, on the training data)."""
    from hprnnpb.metrics import per_unit_mse
    from hprnnpb.prediction import generate

    worst = 0.0
    for i, x in enumerate(_unpadded(batch)):
        out = generate(model, pb[i], x[:1], len(x) - 1)
        worst = max(worst, float(per_unit_mse(out, x[1:].double().numpy()).max()))
    return worst if math.isfinite(worst) else math.inf


#: How :func:`recognised_worst` recognises: the paper experiment's recognition (Adam from
#: rho = 0, every iteration run), so that the criterion sees what a new recording meets.
RECOGNITION_CHECK: dict[str, Any] = {"method": "adam", "iterations": 300, "lr": 0.05, "tol": None}


def recognised_worst(
    model: HPRNNPB, pb: PB, batch: Batch, labels: Sequence[str] | None = None
) -> tuple[int, float]:
    """Recognise every sequence of ``batch`` afresh and generate it from what was
    recognised: the paper's recognition and prediction experiments, on the training data.

    Each sequence's PB is found from rho = 0 (Eq. PB_recognition, :data:`RECOGNITION_CHECK`)
    as for a new recording; the network then generates the sequence in closed loop from that
    PB and its first step.

    :param model: the trained network.
    :param pb: the trained PB (one row per sequence): the class centroids.
    :param batch: the training sequences.
    :param labels: their labels (``None``: no recognition errors are counted).

    :return: (how many sequences' recognised PB lie nearest another label's centroid of the
        trained PB, the largest per-unit closed-loop MSE from the recognised PB).
    """
    from hprnnpb.metrics import nearest_centroid
    from hprnnpb.recognition import recognize

    sequences = _unpadded(batch)
    found = cast(PB, recognize(model, sequences, **RECOGNITION_CHECK))
    errors = 0
    if labels is not None:
        nearest = nearest_centroid(pb.numpy(), list(labels), found.numpy())
        errors = sum(a != b for a, b in zip(nearest, labels, strict=True))
    return errors, closed_loop_worst(model, found, batch)


@dataclass
class _Finalists:
    """``restart_finalists`` > 1: the screened restarts that train to the end, one after
    the other, and what each finished one left (plain data and tensors, so that a training
    checkpoint carries it and a resumed run re-screens the ones not yet started)."""

    indices: list[int]
    stage: int
    done: list[dict[str, Any]]
    initial: dict[str, torch.Tensor]  # restart 0's starting weights (the model as given)
    epochs: int
    pending: dict[int, _Run] = field(default_factory=dict)
    best: int = 0

    @classmethod
    def from_state(cls, restarts: dict[str, Any], config: FitConfig) -> _Finalists | None:
        """The finalists a training checkpoint records (``None``: it has none).

        :raises ValueError: when finished finalists trained to another ``epochs``.
        """
        if "finalists" not in restarts:
            return None
        done = list(restarts["done"])
        if done and int(restarts["epochs"]) != config.epochs:
            raise ValueError(
                f"this training checkpoint holds {len(done)} finished restart finalist(s) "
                f"trained to {restarts['epochs']} epochs; resume it with epochs="
                f"{restarts['epochs']}, not {config.epochs}"
            )
        return cls(
            list(restarts["finalists"]),
            int(restarts["stage"]),
            done,
            dict(restarts["initial"]),
            int(restarts["epochs"]),
        )

    def train_all(
        self,
        model: HPRNNPB,
        batch: Batch,
        config: FitConfig,
        fingerprint: str,
        labels: Sequence[str] | None,
        criterion: str,
        scores: tuple[float, ...],
        train: dict[str, Any],
        on_finalist: Callable[[int, HPRNNPB, PB, dict[str, Any]], None] | None = None,
    ) -> _Run:
        """Train the finalists from ``stage`` on; return the kept one, as a run
        (``model``: the network restart 0 starts from)."""
        for stage in range(self.stage, len(self.indices)):
            run = self.pending.get(stage)
            if run is None:  # resumed: re-screen it (deterministic from its seed)
                start = copy.deepcopy(model)
                start.load_state_dict(self.initial)
                run = _screened(
                    start, batch, config, fingerprint, self.indices[stage], train["progress"]
                )
            self.stage = stage
            run.restarts = {
                "scores": list(scores),
                "chosen": self.indices[stage],
                "finalists": self.indices,
                "stage": stage,
                "done": self.done,
                "initial": self.initial,
                "epochs": self.epochs,
            }
            run.train(config.epochs, **train)
            pb = PB(run.rho_d, run.rho_v).detach()
            rank = 0
            if criterion == "assignment":
                rank = _assignment_rank(pb.numpy(), labels, model.config.n_pb_dorsal)
            if config.finalist_criterion == "recognition":
                errors, closed_loop = recognised_worst(run.model, pb, batch, labels)
            else:
                errors, closed_loop = 0, closed_loop_worst(run.model, pb, batch)
            if on_finalist is not None:
                info = {
                    "rank": rank,
                    "errors": errors,
                    "closed_loop": closed_loop,
                    "loss_history": list(run.history),
                    "seconds": run.seconds_before + run.seconds,
                    "diverged": run.guard.diverged,
                }
                on_finalist(self.indices[stage], run.model, pb, info)
            self.done.append(
                {
                    "rank": rank,
                    "errors": errors,
                    "closed_loop": closed_loop,
                    "state_dict": {
                        k: v.detach().clone() for k, v in run.model.state_dict().items()
                    },
                    "rho_d": run.rho_d.detach().clone(),
                    "rho_v": run.rho_v.detach().clone(),
                    "history": list(run.history),
                    "done": run.done,
                    "seconds": run.seconds_before + run.seconds,
                    "stopped": run.stopped,
                    "diverged": run.guard.diverged,
                }
            )
        keys = [(d["rank"], d.get("errors", 0), d["closed_loop"]) for d in self.done]
        self.best = min(range(len(keys)), key=keys.__getitem__)
        kept = self.done[self.best]
        run = _Run(copy.deepcopy(model), batch, config, fingerprint, seed=config.seed)
        run.model.load_state_dict(kept["state_dict"])
        with torch.no_grad():
            run.rho_d.copy_(kept["rho_d"])
            run.rho_v.copy_(kept["rho_v"])
        run.history, run.done, run.stopped = list(kept["history"]), kept["done"], kept["stopped"]
        run.guard.diverged = kept["diverged"]
        run.seconds_before, run.seconds = sum(d["seconds"] for d in self.done), 0.0
        return run


def _block_scores(
    pb_values: np.ndarray, labels: Sequence[str] | None, n_dorsal: int | None
) -> dict[tuple[str, str], float]:
    """The separation score (:func:`hprnnpb.metrics.separation_score`) of "where" and "what"
    on the best unit of PB^d ("d") and of PB^v ("v"): ``{("what", "d"): s, ...}``.

    :param n_dorsal: how many columns are PB^d (default: half of them).
    :raises ValueError: for labels that do not read "where,what" with two values each.
    """
    from hprnnpb.metrics import separation_score

    parts = _where_what(labels, required=True)
    pb_values = np.asarray(pb_values, dtype=float)
    n_d = pb_values.shape[1] // 2 if n_dorsal is None else n_dorsal
    blocks = {"d": pb_values[:, :n_d], "v": pb_values[:, n_d:]}
    return {
        (prop, block): max(separation_score(u, [p[i] for p in parts]) for u in units.T)
        for i, prop in enumerate(("where", "what"))
        for block, units in blocks.items()
    }


def _assignment_rank(pb_values: np.ndarray, labels: Sequence[str] | None, n_dorsal: int) -> int:
    """0: "what" separates better on PB^d than on PB^v and "where" on PB^v, both with a
    score above 1; 1: that assignment with a score at or below 1; 2: another assignment."""
    s = _block_scores(pb_values, labels, n_dorsal)
    what_d, where_v = s["what", "d"], s["where", "v"]
    if not (what_d > s["what", "v"] and where_v > s["where", "d"]):
        return 2
    return 0 if min(what_d, where_v) > 1 else 1


#: Cap of each separation score in :func:`assignment_score` (every measured run used 10).
_ASSIGNMENT_CAP = 10.0


def assignment_score(
    pb_values: np.ndarray, labels: Sequence[str] | None, *, n_dorsal: int | None = None
) -> float:
    """How well a PB table puts each property on the unit the architecture meant for it.

    Labels read ``"where,what"`` (e.g. ``"cosine,yellow"``: movement, colour). PB^d feeds
    the ventral ("what") layer and PB^v the dorsal ("where") layer, so the score is
    ``s(what | PB^d) - s(what | PB^v) + s(where | PB^v) - s(where | PB^d)``, each ``s`` the
    pooled separation score (:func:`hprnnpb.metrics.separation_score`) of the best unit of
    that PB block, capped at 10 so that a large colour score cannot hide a missing movement
    one.

    :param pb_values: the PB activations, PB^d columns first.
    :param n_dorsal: how many columns are PB^d (default: half of them).
    :raises ValueError: without labels, or with labels that do not have two parts each with
        two values.
    """
    s = {k: min(_ASSIGNMENT_CAP, v) for k, v in _block_scores(pb_values, labels, n_dorsal).items()}
    return s["what", "d"] - s["what", "v"] + s["where", "v"] - s["where", "d"]


def resume_path(out: str | os.PathLike) -> Path:
    """Where the CLIs keep the training checkpoint of ``out``: ``model.pt`` ->
    ``model.resume.pt``."""
    out = Path(out)
    return out.with_name(f"{out.stem}.resume{out.suffix or '.pt'}")


def checkpoint_keywords(
    out: str | os.PathLike, checkpoint_every: int | None, resume: bool
) -> dict[str, Any]:
    """:func:`fit`'s ``checkpoint`` / ``checkpoint_every`` / ``resume`` keywords for a model
    written to ``out``, the training checkpoint kept beside it (:func:`resume_path`), as the
    CLIs' ``--checkpoint-every N`` and ``--resume`` mean them.

    :raises ValueError: for ``resume`` without a training checkpoint beside ``out``.
    """
    keep = resume_path(out)
    if resume and not keep.exists():
        raise ValueError(f"--resume: no training checkpoint {keep} to continue from")
    return {
        "checkpoint": keep if checkpoint_every else None,
        "checkpoint_every": checkpoint_every,
        "resume": keep if resume else None,
    }

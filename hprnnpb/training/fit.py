"""Learning mode: weights and one PB pair per training sequence, by BPTT on Eq. energy.

:func:`fit` reads top to bottom: the settings (one :class:`~hprnnpb.FitConfig`), the set-up
(batch, PB, optimizer, stop rules, a resumed state), the epoch loop, the result. Training
checkpoints (:mod:`hprnnpb.training.state`) hold everything the loop carries between epochs,
so a run killed at any point and resumed ends bitwise equal to an uninterrupted one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hpcommon.checks import ArgumentTypeError, check_int, is_int
from hprnnpb.data.dataset import pad
from hprnnpb.evaluation.scores import where_what
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.nn.threads import with_model_threads
from hprnnpb.training.config import EarlyStop, FitConfig
from hprnnpb.training.restarts import Restarts, default_workers, restart_criterion_of
from hprnnpb.training.result import FitResult
from hprnnpb.training.run import Run
from hprnnpb.training.schedules import check_schedules
from hprnnpb.training.state import data_fingerprint, load_training_state

__all__ = ["checkpoint_keywords", "fit", "resume_path"]

_CONFIG_FIELDS = frozenset(f.name for f in fields(FitConfig))


def _config_from(config: FitConfig | None, overrides: dict[str, Any]) -> FitConfig:
    """The run's settings: ``config`` (or the defaults) with keyword overrides applied.

    ``early_stop`` (an :class:`EarlyStop` or a float target cost) is accepted as the
    keyword it always was and spread over ``target_loss``, ``patience`` and ``min_delta``.
    """
    if config is not None and not isinstance(config, FitConfig):
        raise ArgumentTypeError(f"config must be a FitConfig or None, got {type(config).__name__}")
    changes = dict(overrides)
    if "early_stop" in changes:
        rule = changes.pop("early_stop")
        if isinstance(rule, int | float) and not isinstance(rule, bool):
            rule = EarlyStop(target_loss=float(rule))
        if rule is not None and not isinstance(rule, EarlyStop):
            raise ArgumentTypeError(
                f"early_stop must be an EarlyStop, a float or None, got {rule!r}"
            )
        changes["target_loss"] = None if rule is None else rule.target_loss
        changes["patience"] = None if rule is None else rule.patience
        changes["min_delta"] = 0.0 if rule is None else rule.min_delta
    unknown = sorted(set(changes) - _CONFIG_FIELDS)
    if unknown:
        raise ArgumentTypeError(
            f"fit() got unexpected keyword arguments {unknown}; FitConfig fields are "
            f"{sorted(_CONFIG_FIELDS)}"
        )
    base = config or FitConfig()
    return base.replace(**changes) if changes else base


def _check_checkpoint_args(
    checkpoint: str | os.PathLike | None, checkpoint_every: int | None
) -> None:
    if checkpoint_every is not None:
        if not is_int(checkpoint_every):
            raise ArgumentTypeError(f"checkpoint_every must be an int, got {checkpoint_every!r}")
        if checkpoint_every <= 0:
            raise ValueError(f"checkpoint_every must be positive, got {checkpoint_every}")
        if checkpoint is None:
            raise ValueError("checkpoint_every needs checkpoint=PATH")


@with_model_threads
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
    workers: int | None = None,
    threads: int | None = None,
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
        :mod:`hprnnpb.training.state` (with restarts: every restart's state in one file,
        :mod:`hprnnpb.training.restarts`).
    :param checkpoint_every: write one every this many epochs of whatever phase runs
        (screening, finalists, the final run; and at the end of each run).
    :param resume: a training checkpoint to continue from (the same model config, dataset and
        settings, except that ``epochs`` may differ); its epochs count towards
        ``epochs``.
    :param on_finalist: with ``restart_finalists`` > 1, called as ``on_finalist(restart,
        model, pb, scores)`` when a finalist has trained to the end: its restart index, its
        network and trained PB (do not change them; copy what you keep) and
        ``{"rank", "errors", "closed_loop"}`` (what the choice among finalists compares,
        lowest first) with ``"loss_history"``, ``"seconds"`` and ``"diverged"``. A resumed
        run does not announce the finalists that had finished before.
    :param workers: with restarts, the processes that train them (one torch thread each;
        the result is bitwise the same for every count, checkpoints and resume included).
        Default: the usable cores, capped by ``restarts`` (1 for a single run, and in a
        daemonic process). See :mod:`hprnnpb.training.restarts`.
    :param threads: torch threads for the run (default: one for a network of at most 256
        hidden units, where more only contend, else the caller's setting; see
        :mod:`hprnnpb.nn.threads`); the caller's setting is restored after.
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
    criterion = restart_criterion_of(config, labels)
    if config.restarts > 1 and criterion == "assignment":
        where_what(labels, required=True)  # bad labels fail before any training

    # -- set-up: one run, or every restart's ------------------------------------------
    batch = pad(sequences, dtype=model.dtype, device=model.device, width=model.config.n_io)
    fingerprint = data_fingerprint(batch)
    scores: tuple[float, ...] = ()
    chosen: int | None = None
    train = {"progress": progress, "callback": callback}
    if config.restarts > 1 and config.epochs > config.restart_epochs:
        restarts = Restarts(
            model,
            batch,
            config,
            fingerprint,
            labels,
            criterion,
            workers=default_workers(config) if workers is None else check_int("workers", workers),
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            on_finalist=on_finalist,
            **train,
        )
        if resume is not None:
            restarts.load(resume)
        # -- the epoch loops: screening, then the finalists ----------------------------
        run, scores, chosen = restarts.run()
    else:
        run = Run(model, batch, config, fingerprint, seed=config.seed)
        if resume is not None:
            state = load_training_state(resume, model.config, config, fingerprint)
            state.restore(model, run.rho_d, run.rho_v, run.opt, run.generator, run.guard, run.rules)
            run.history, run.done, run.seconds_before = state.history, state.epoch, state.seconds
            check_schedules(FitConfig.from_dict(state.fit_config), config, state.epoch)
        # -- the epoch loop ---------------------------------------------------------
        run.train(config.epochs, checkpoint=checkpoint, checkpoint_every=checkpoint_every, **train)
    if run.model is not model:  # the kept restart trained on a copy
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

"""Restarts: several initialisations screened on the training data, the best trained
to the end as finalists, one kept."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch

from hprnnpb.data.dataset import Batch
from hprnnpb.evaluation.scores import (
    assignment_rank,
    assignment_score,
    closed_loop_worst,
    recognised_worst,
    where_what,
)
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.run import Run

__all__ = ["Finalists", "restart_criterion_of", "restart_seed", "screen", "screened"]


def restart_criterion_of(config: FitConfig, labels: Sequence[str] | None) -> str:
    """The restart criterion in use: ``"auto"`` is assignment for 'where,what' labels."""
    if config.restart_criterion != "auto":
        return config.restart_criterion
    return "assignment" if where_what(labels) is not None else "cost"


def restart_seed(seed: int, restart: int) -> int:
    """Seed of restart ``restart`` (restart 0 keeps the run's own seed)."""
    return seed if restart == 0 else seed + 1_000_003 * restart


def screened(
    model: HPRNNPB,
    batch: Batch,
    config: FitConfig,
    fingerprint: str,
    restart: int,
    progress: bool,
) -> Run:
    """Restart ``restart`` trained for its screening epochs (restart 0 is ``model`` as
    given; the others re-draw the weights with :func:`restart_seed`)."""
    candidate = copy.deepcopy(model)
    if restart > 0:
        candidate.reset_parameters(restart_seed(config.seed, restart))
    run = Run(candidate, batch, config, fingerprint, seed=restart_seed(config.seed, restart))
    run.train(
        min(config.restart_epochs, config.epochs), progress=progress, desc=f"restart {restart}"
    )
    return run


def screen(
    model: HPRNNPB,
    batch: Batch,
    config: FitConfig,
    fingerprint: str,
    labels: Sequence[str] | None,
    progress: bool,
    criterion: str,
) -> tuple[list[Run], tuple[float, ...]]:
    """Train ``config.restarts`` initialisations for ``restart_epochs`` each and score each
    on the training data (higher is better)."""
    runs, scores = [], []
    for r in range(config.restarts):
        run = screened(model, batch, config, fingerprint, r, progress)
        if criterion == "cost":
            score = -run.history[-1] if run.history else -math.inf
        else:
            score = assignment_score(
                PB(run.rho_d, run.rho_v).numpy(), labels, n_dorsal=model.config.n_pb_dorsal
            )
        runs.append(run)
        scores.append(float(score) if math.isfinite(score) else -math.inf)
    return runs, tuple(scores)


@dataclass
class Finalists:
    """``restart_finalists`` > 1: the screened restarts that train to the end, one after
    the other, and what each finished one left (plain data and tensors, so that a training
    checkpoint carries it and a resumed run re-screens the ones not yet started)."""

    indices: list[int]
    stage: int
    done: list[dict[str, Any]]
    initial: dict[str, torch.Tensor]  # restart 0's starting weights (the model as given)
    epochs: int
    pending: dict[int, Run] = field(default_factory=dict)
    best: int = 0

    @classmethod
    def from_state(cls, restarts: dict[str, Any], config: FitConfig) -> Finalists | None:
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
    ) -> Run:
        """Train the finalists from ``stage`` on; return the kept one, as a run
        (``model``: the network restart 0 starts from)."""
        for stage in range(self.stage, len(self.indices)):
            run = self.pending.get(stage)
            if run is None:  # resumed: re-screen it (deterministic from its seed)
                start = copy.deepcopy(model)
                start.load_state_dict(self.initial)
                run = screened(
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
                rank = assignment_rank(pb.numpy(), labels, model.config.n_pb_dorsal)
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
        run = Run(copy.deepcopy(model), batch, config, fingerprint, seed=config.seed)
        run.model.load_state_dict(kept["state_dict"])
        with torch.no_grad():
            run.rho_d.copy_(kept["rho_d"])
            run.rho_v.copy_(kept["rho_v"])
        run.history, run.done, run.stopped = list(kept["history"]), kept["done"], kept["stopped"]
        run.guard.diverged = kept["diverged"]
        run.seconds_before, run.seconds = sum(d["seconds"] for d in self.done), 0.0
        return run

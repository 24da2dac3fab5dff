"""Every finalist of ``fit``'s restarts trained and scored (``python -m benchmarks.finalists``):
one seed's records, what each finalist criterion keeps, and the summary over seeds."""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from benchmarks.paper.experiment import Settings, evaluate_learning, experiment_data
from benchmarks.paper.results import Training
from hprnnpb import HPRNNPB, HPConfig, fit
from hprnnpb.data.dataset import pad
from hprnnpb.evaluation.scores import closed_loop_worst, recognised_worst
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FINALIST_CRITERIA

__all__ = ["passes", "pick", "score_seed", "summarise"]


def passes(finalist: dict[str, Any]) -> bool:
    """Every goal of the reproduction, with colour on PB^d and movement on PB^v."""
    return bool(finalist["all_goals"] and finalist["colour_on_pb_d"])


def pick(finalists: Sequence[dict[str, Any]], criterion: str) -> dict[str, Any]:
    """The finalist that ``fit`` keeps with ``finalist_criterion=criterion``.

    :param finalists: finalist records of one seed (fields of :func:`score_seed`).
    :param criterion: one of :data:`hprnnpb.training.config.FINALIST_CRITERIA`.
    """
    if criterion == "recognition":
        return min(finalists, key=lambda f: (f["rank"], f["errors"], f["recognised_worst"]))
    if criterion == "closed_loop":
        return min(finalists, key=lambda f: (f["rank"], f["closed_loop"]))
    raise ValueError(f"criterion must be one of {FINALIST_CRITERIA}, got {criterion!r}")


def score_seed(seed: int, changes: dict[str, Any], finalists: int | None) -> dict[str, Any]:
    """Train one model seed with every finalist kept and score each of them.

    :param seed: the model seed (also the run's :attr:`~hprnnpb.FitConfig.seed`).
    :param changes: FitConfig fields that differ from ``fit``'s defaults.
    :param finalists: how many finalists train (``None``: every restart).

    :return: ``{"seed", "config", "screening_scores", "finalists": [...], "seconds"}``, the
        finalists in the order they trained (best screening score first).
    """
    t0 = time.perf_counter()
    s = Settings(model_seed=seed)
    data = experiment_data("analytic", s, quiet=True)
    config = s.fit_config("adam").replace(**changes)
    config = config.replace(restart_finalists=finalists or config.restarts)
    if min(config.restarts, config.restart_finalists) < 2:
        raise ValueError("score_seed needs at least 2 restarts and 2 finalists")
    kept: list[tuple[int, HPRNNPB, PB, dict[str, Any]]] = []

    def keep(restart: int, model: HPRNNPB, pb: PB, info: dict[str, Any]) -> None:
        kept.append((restart, copy.deepcopy(model), PB(pb.rho_d.clone(), pb.rho_v.clone()), info))

    model = HPRNNPB(HPConfig(n_features=data.train.n_features), seed=config.seed)
    train_seqs, train_labels = list(data.train.sequences), list(data.train.labels)
    result = fit(model, train_seqs, train_labels, config, progress=False, on_finalist=keep)
    batch = pad(train_seqs, dtype=model.dtype, width=model.config.n_io)
    records = []
    for restart, net, pb, info in kept:
        history = info["loss_history"]
        training = Training(
            epochs=len(history),
            final_loss=history[-1] if history else float("nan"),
            lowest_loss=min(history, default=float("nan")),
            seconds=info["seconds"],
            stopped_early=False,
            diverged=info["diverged"],
            loss_history=tuple(history),
        )
        learning = evaluate_learning(net, training, pb.numpy(), data.train, data.test, s)
        # fit scored its own criterion already; only the other one is computed here
        if config.finalist_criterion == "recognition":
            errors, recognised = info["errors"], info["closed_loop"]
            closed = closed_loop_worst(net, pb, batch)
        else:
            errors, recognised = recognised_worst(net, pb, batch, train_labels)
            closed = info["closed_loop"]
        sep = learning.separation
        records.append(
            {
                "restart": restart,
                "screening_score": result.restart_scores[restart],
                "rank": info["rank"],
                "errors": errors,
                "recognised_worst": recognised,
                "closed_loop": closed,
                "final_loss": training.final_loss,
                "goals": learning.goals,
                "all_goals": learning.all_goals,
                "colour_on_pb_d": sep.colour.unit == "pb_d" and sep.movement.unit == "pb_v",
                "colour_score": sep.colour.score,
                "movement_score": sep.movement.score,
                "recognition_accuracy": learning.recognition.accuracy,
                "worst_cell": learning.worst_cell,
            }
        )
    return {
        "seed": int(seed),
        "config": config.to_dict(),
        "screening_scores": list(result.restart_scores),
        "finalists": records,
        "seconds": time.perf_counter() - t0,
    }


def summarise(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """For every K: how many seeds meet every goal (colour on PB^d) with the finalist each
    criterion keeps among the first K, and with any of them.

    :param records: seed records of :func:`score_seed`.
    """
    if not records:
        raise ValueError("no seed records to summarise")
    most = min(len(r["finalists"]) for r in records)
    per_k = []
    for k in range(1, most + 1):
        row: dict[str, Any] = {"finalists": k}
        for criterion in FINALIST_CRITERIA:
            row[criterion] = sum(passes(pick(r["finalists"][:k], criterion)) for r in records)
        row["any"] = sum(any(map(passes, r["finalists"][:k])) for r in records)
        per_k.append(row)
    everyone = [f for r in records for f in r["finalists"]]
    return {
        "seeds": [r["seed"] for r in records],
        "per_k": per_k,
        "finalists_passing": sum(map(passes, everyone)),
        "finalists": len(everyone),
        "median_worst_cell": float(np.median([f["worst_cell"] for f in everyone])),
    }

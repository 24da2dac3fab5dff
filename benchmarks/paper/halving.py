"""Successive halving of fit's screening, measured: would screening every restart for half
its epochs and dropping the worse half keep the finalists the full screening picks?

For each model seed, every restart of ``fit``'s defaults trains ``restart_epochs`` epochs
on the reproduction's training data and is scored (:func:`hprnnpb.training.restarts.
screen_score`) after half of them and at the end. Halving keeps the better half at the
half-way score; it keeps the recipe's choice when every finalist of the full screening
(the ``restart_finalists`` best at the end) is among them.
"""

from __future__ import annotations

from typing import Any

from benchmarks.paper.experiment import Settings, experiment_data
from hprnnpb import HPRNNPB, FitConfig, HPConfig
from hprnnpb.data.dataset import pad
from hprnnpb.training.restarts import (
    best_restarts,
    make_run,
    restart_criterion_of,
    screen_epochs,
    screen_score,
    survivor_count,
)
from hprnnpb.training.state import data_fingerprint

__all__ = ["halving_keeps_the_finalists"]


def halving_keeps_the_finalists(seed: int, config: FitConfig | None = None) -> dict[str, Any]:
    """Screen every restart of ``config`` (default: fit's) for model seed ``seed`` and
    compare halving's survivors with the full screening's finalists."""
    s = Settings(model_seed=seed)
    data = experiment_data("analytic", s, quiet=True).train
    config = (config or s.fit_config("adam")).replace(seed=seed)
    labels = list(data.labels)
    model = HPRNNPB(HPConfig(n_features=data.n_features), seed=seed)
    batch = pad(list(data.sequences), dtype=model.dtype, width=model.config.n_io)
    fingerprint = data_fingerprint(batch)
    criterion = restart_criterion_of(config, labels)
    initial = {k: v.detach().clone() for k, v in model.state_dict().items()}
    half, full = {}, {}
    for r in range(config.restarts):
        run = make_run(model.config, initial, batch, config, fingerprint, r, None)
        run.train(screen_epochs(config) // 2)
        half[r] = screen_score(run, criterion, labels)
        run.train(screen_epochs(config))
        full[r] = screen_score(run, criterion, labels)
    restarts = range(config.restarts)
    finalists = best_restarts(full, restarts, config.restart_finalists)
    survivors = best_restarts(half, restarts, survivor_count(config))
    return {
        "seed": seed,
        "half_scores": list(half.values()),
        "full_scores": list(full.values()),
        "finalists": finalists,
        "survivors": survivors,
        "keeps_the_finalists": set(finalists) <= set(survivors),
        "keeps_the_best": finalists[0] in survivors,
    }

"""Every finalist of ``fit``'s restarts trained and scored: which choice among them works.

    python -m benchmarks.finalists --seeds 20-29 [--set KEY=V ...] [--finalists N] [--out DIR]

For each model seed, :func:`hprnnpb.fit` trains on the reproduction's analytic data with its
defaults changed by ``--set`` (FitConfig fields, values parsed as JSON scalars) and with
``restart_finalists`` = ``--finalists`` (default: every restart). Each finished finalist is
scored twice: on the TEST set with the reproduction's goals
(:func:`benchmarks.paper_experiment.evaluate_learning`), and on the TRAINING data with both
finalist criteria (:func:`hprnnpb.learning.closed_loop_worst` from the trained PB and
:func:`hprnnpb.learning.recognised_worst` from PB recognised afresh).

Finalists train independently of one another (each from its own screened state and random
generator), so what a criterion picks among the first K of them is exactly what ``fit``
with ``restart_finalists=K`` keeps: one run measures every K and both criteria, and the
share of good finalists that the screening leaves.

Each seed's record goes to ``DIR/seeds/seed_N.json`` as soon as it is done (two commands on
disjoint seeds may share ``DIR``; a killed run keeps the seeds it finished); the summary of
every record there is then written to ``DIR/finalists.json`` and ``DIR/finalists.md``.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.paper_experiment import Settings, evaluate_learning, experiment_data
from benchmarks.paper_results import Training
from benchmarks.report import Report, machine_meta, md_table
from benchmarks.sweep import parse_grid, parse_seeds
from hprnnpb import HPRNNPB, FitConfig, HPConfig, fit
from hprnnpb.config import FINALIST_CRITERIA
from hprnnpb.data import pad
from hprnnpb.files import atomic_write_bytes
from hprnnpb.learning import closed_loop_worst, recognised_worst
from hprnnpb.pb import PB
from hprnnpb.progress import progress_bar

__all__ = ["main", "pick", "score_seed", "summarise"]


def _passes(finalist: dict[str, Any]) -> bool:
    """Every goal of the reproduction, with colour on PB^d and movement on PB^v."""
    return bool(finalist["all_goals"] and finalist["colour_on_pb_d"])


def pick(finalists: Sequence[dict[str, Any]], criterion: str) -> dict[str, Any]:
    """The finalist that ``fit`` keeps with ``finalist_criterion=criterion``.

    :param finalists: finalist records of one seed (fields of :func:`score_seed`).
    :param criterion: one of :data:`hprnnpb.config.FINALIST_CRITERIA`.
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
            row[criterion] = sum(_passes(pick(r["finalists"][:k], criterion)) for r in records)
        row["any"] = sum(any(map(_passes, r["finalists"][:k])) for r in records)
        per_k.append(row)
    everyone = [f for r in records for f in r["finalists"]]
    return {
        "seeds": [r["seed"] for r in records],
        "per_k": per_k,
        "finalists_passing": sum(map(_passes, everyone)),
        "finalists": len(everyone),
        "median_worst_cell": float(np.median([f["worst_cell"] for f in everyone])),
    }


def _markdown(summary: dict[str, Any], records: Sequence[dict[str, Any]]) -> str:
    n = len(summary["seeds"])
    k_rows = [
        [row["finalists"], *(row[c] for c in FINALIST_CRITERIA), row["any"]]
        for row in summary["per_k"]
    ]
    seed_rows = [
        [
            r["seed"],
            "; ".join(
                f"r{f['restart']} {f['screening_score']:.1f} / {f['rank']} / "
                f"{'pass' if _passes(f) else 'fail'} / {f['worst_cell']:.1e}"
                for f in r["finalists"]
            ),
        ]
        for r in records
    ]
    return "\n".join(
        [
            "# Every finalist trained",
            "",
            "`python -m benchmarks.finalists`: see the module's docstring. A seed counts when",
            "the kept finalist meets every goal of the reproduction with colour on PB^d and",
            "movement on PB^v.",
            "",
            f"Seeds {summary['seeds']}: {summary['finalists_passing']} of "
            f"{summary['finalists']} finalists pass; median worst test cell "
            f"{summary['median_worst_cell']:.2e}.",
            "",
            f"## Seeds (of {n}) met, by the first K finalists and the criterion",
            "",
            md_table(["K", *FINALIST_CRITERIA, "any of the K"], k_rows),
            "",
            "## Each seed's finalists (restart screening score / rank / test / worst cell)",
            "",
            md_table(["seed", "finalists in training order"], seed_rows),
            "",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.finalists",
        description="Train every finalist of fit's restarts and score each (see the docstring)",
    )
    parser.add_argument("--seeds", type=parse_seeds, default=parse_seeds("20-29"))
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=V", help="FitConfig fields (JSON scalars)"
    )
    parser.add_argument("--finalists", type=int, default=None, help="(default: every restart)")
    parser.add_argument("--out", default="reports/finalists", help="output folder")
    args = parser.parse_args(argv)
    grid = parse_grid(args.set)
    if any(len(v) != 1 for v in grid.values()):
        parser.error("--set takes one value per key (KEY=V)")
    changes = {k: v[0] for k, v in grid.items()}
    FitConfig().replace(**changes)  # bad fields fail before any training
    torch.set_num_threads(1)
    seeds_dir = Path(args.out) / "seeds"
    seeds_dir.mkdir(parents=True, exist_ok=True)
    for seed in progress_bar(args.seeds, desc="seeds"):
        record = score_seed(seed, changes, args.finalists)
        atomic_write_bytes(seeds_dir / f"seed_{seed}.json", json.dumps(record, indent=1).encode())
        picked = pick(record["finalists"], record["config"]["finalist_criterion"])
        print(f"seed {seed}: kept restart {picked['restart']}, passes {_passes(picked)}")
    records = sorted(
        (json.loads(p.read_text()) for p in seeds_dir.glob("seed_*.json")),
        key=lambda r: r["seed"],
    )
    summary = summarise(records)
    report = Report("finalists", args.out)
    report.write_json({"meta": machine_meta(), "changes": changes, **summary})
    md = report.write_markdown(_markdown(summary, records))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

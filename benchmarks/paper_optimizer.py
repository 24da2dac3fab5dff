"""Why the paper's optimizer diverges, and a small change that keeps it stable.

    python -m benchmarks.paper_optimizer [--epochs 50000] [--gamma-max 1e-4] [--out reports/]

The paper's "Learning mode" run exactly as printed (``optimizer="paper"``: per-weight
adaptive rates from 1e-3 / 1e-5, xi = 1 +- 1e-6, PB by Eq. PB-error) on the reproduction's
analytic data with its input noise, against the same with one change each (ablations that
isolate the cause):

- ``literal``: the rule as printed;
- ``bounded_gamma``: Eq. PB-error's rate gamma = M_gamma |mean delta^PB| capped at
  ``--gamma-max`` (:attr:`hprnnpb.FitConfig.pb_gamma_max`), so the PB step is at most
  linear in the error instead of quadratic;
- ``clipped_weights``: the rule as printed, but the weights' gradient clipped to norm 1
  (:attr:`hprnnpb.FitConfig.grad_clip`).

Each runs up to ``--epochs`` epochs (50k take about 10 minutes a run here: outside CI) and
stops at a non-finite cost, keeping the lowest-cost state. Writes ``paper_optimizer.json``,
``paper_optimizer.md`` and ``paper_optimizer_cost.png``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.paper_experiment import Settings, experiment_data
from benchmarks.report import Report, machine_meta, md_table, plt
from hprnnpb import HPRNNPB, HPConfig, fit
from hprnnpb.metrics import pb_separation

__all__ = ["VARIANTS", "main", "run_variant"]

VARIANTS: tuple[str, ...] = ("literal", "bounded_gamma", "clipped_weights")


def run_variant(name: str, epochs: int, gamma_max: float, seed: int = 2) -> dict[str, Any]:
    """One paper-optimizer run of ``name`` on the reproduction's training data."""
    data = experiment_data("analytic", Settings(), quiet=True).train
    change = {"bounded_gamma": {"pb_gamma_max": gamma_max}, "clipped_weights": {"grad_clip": 1.0}}
    config = (
        Settings(model_seed=seed)
        .fit_config("paper")
        .replace(epochs=epochs, max_seconds=None, **change.get(name, {}))
    )
    model = HPRNNPB(HPConfig(n_features=data.n_features), seed=seed)
    t0 = time.perf_counter()
    result = fit(model, list(data.sequences), list(data.labels), config, progress=False)
    history = np.array(result.loss_history)
    sep = pb_separation(result.pb.numpy(), data.labels)
    return {
        "config": {
            k: v
            for k, v in config.to_dict().items()
            if k in ("optimizer", "pb_gamma_max", "grad_clip", "input_noise", "seed")
        },
        "epochs": result.epochs,
        "diverged": result.diverged,
        "lowest_cost": float(history.min()) if history.size else float("nan"),
        "lowest_at": int(history.argmin()) if history.size else -1,
        "final_cost": result.final_loss,
        "colour": {"unit": sep["colour"]["unit"], "score": sep["colour"]["score"]},
        "movement": {"unit": sep["movement"]["unit"], "score": sep["movement"]["score"]},
        "seconds": time.perf_counter() - t0,
        "cost_every_100": history[::100].tolist(),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.paper_optimizer", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--epochs", type=int, default=50_000, help="epochs per run (50000)")
    parser.add_argument("--gamma-max", type=float, default=1e-4, help="bound of gamma (1e-4)")
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=VARIANTS,
        default=list(VARIANTS),
        help="variants to run (all)",
    )
    parser.add_argument("--out", default="reports", help="output folder (reports)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    runs = {name: run_variant(name, args.epochs, args.gamma_max) for name in args.variants}
    report = Report("paper_optimizer", args.out)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, r in runs.items():
        cost = np.array(r["cost_every_100"], dtype=float)
        ax.semilogy(np.arange(cost.size) * 100, cost, label=f"{name} ({r['epochs']} epochs)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("training cost C (Eq. energy)")
    ax.set_title("the paper's optimizer: as printed and with one change each")
    ax.legend(fontsize=8)
    fig_name = report.figure(fig, "cost")
    payload = {
        "runs": runs,
        "epochs": args.epochs,
        "gamma_max": args.gamma_max,
        "meta": machine_meta(),
    }
    report.write_json(payload)
    rows = [
        [
            name,
            r["epochs"],
            r["diverged"],
            f"{r['lowest_cost']:.3f}",
            r["lowest_at"],
            f"{r['colour']['unit']} / {r['colour']['score']:.2f}",
            f"{r['movement']['unit']} / {r['movement']['score']:.2f}",
            f"{r['seconds']:.0f}",
        ]
        for name, r in runs.items()
    ]
    md = report.write_markdown(
        "\n".join(
            [
                "# The paper's optimizer",
                "",
                f"Up to {args.epochs} epochs each on the reproduction's analytic training data "
                f"(model seed 2, input noise 0.05), {payload['meta']['date']}. *bounded_gamma*: "
                f"gamma <= {args.gamma_max:g}; *clipped_weights*: the weights' gradient clipped "
                "to norm 1.",
                "",
                md_table(
                    [
                        "variant",
                        "epochs",
                        "diverged",
                        "lowest cost",
                        "at epoch",
                        "colour unit / score",
                        "movement unit / score",
                        "s",
                    ],
                    rows,
                ),
                "",
                "The rule as printed makes the PB step M_gamma |mean delta| sum delta quadratic "
                "in the back-propagated error: one epoch with a large error (the input noise is "
                "drawn afresh every epoch) throws the PB far out, and the cost becomes non-finite "
                "within a few epochs. Bounding gamma alone keeps the run finite.",
                "",
                f"![cost]({fig_name})",
                "",
            ]
        )
    )
    for name, r in runs.items():
        print(
            f"{name}: {r['epochs']} epochs, diverged {r['diverged']}, lowest {r['lowest_cost']:.3f}"
        )
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

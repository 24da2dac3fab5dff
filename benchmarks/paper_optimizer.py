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

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.common.report import COUNTS, Report, machine_meta, md_table, plt
from benchmarks.paper.optimizer import VARIANTS, run_variant
from hpcommon.options import command_parser

__all__ = ["VARIANTS", "figures", "main", "markdown", "run", "run_variant"]


def run(
    epochs: int = 50_000, gamma_max: float = 1e-4, variants: Sequence[str] = VARIANTS
) -> dict[str, Any]:
    """One run of each variant (:func:`benchmarks.paper.optimizer.run_variant`): the payload
    of paper_optimizer.json."""
    runs = {name: run_variant(name, epochs, gamma_max) for name in variants}
    return {
        "runs": runs,
        "epochs": epochs,
        "gamma_max": gamma_max,
        "meta": machine_meta(),
    }


def figures(report: Report, payload: dict[str, Any]) -> dict[str, str]:
    """``paper_optimizer_cost.png``: the training cost of every variant."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, r in payload["runs"].items():
        cost = np.array(r["cost_every_100"], dtype=float)
        ax.semilogy(np.arange(cost.size) * 100, cost, label=f"{name} ({r['epochs']} epochs)")
    ax.set_xlabel("epoch")
    ax.xaxis.set_major_formatter(COUNTS)
    ax.set_ylabel("training cost C (Eq. energy)")
    ax.set_title("the paper's optimizer: as printed and with one change each")
    ax.legend(fontsize=8)
    return {"cost": report.figure(fig, "cost")}


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of paper_optimizer.md; ``figs`` as :func:`figures` returns them."""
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
        for name, r in payload["runs"].items()
    ]
    return "\n".join(
        [
            "# The paper's optimizer",
            "",
            f"Up to {payload['epochs']} epochs each on the reproduction's analytic training "
            f"data (model seed 2, input noise 0.05), {payload['meta']['date']}. "
            f"*bounded_gamma*: gamma <= {payload['gamma_max']:g}; *clipped_weights*: the "
            "weights' gradient clipped to norm 1.",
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
            f"![cost]({figs['cost']})",
            "",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.paper_optimizer", __doc__, out="reports")
    parser.add_argument("--epochs", type=int, default=50_000, help="epochs per run")
    parser.add_argument("--gamma-max", type=float, default=1e-4, help="bound of gamma")
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=VARIANTS,
        default=list(VARIANTS),
        help="variants to run (all)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    payload = run(args.epochs, args.gamma_max, args.variants)
    report = Report("paper_optimizer", args.out)
    figs = figures(report, payload)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    for name, r in payload["runs"].items():
        print(
            f"{name}: {r['epochs']} epochs, diverged {r['diverged']}, lowest {r['lowest_cost']:.3f}"
        )
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

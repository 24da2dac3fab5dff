"""Successive halving of ``fit``'s screening: does it keep the finalists?

    python -m benchmarks.halving --seeds 100-105 [--out DIR]

For each model seed, every restart of ``fit``'s defaults trains ``restart_epochs`` epochs on
the reproduction's analytic data and is scored after half of them and at the end
(:func:`benchmarks.paper.halving.halving_keeps_the_finalists`). Halving
(``FitConfig.restart_halving``) keeps the recipe's choice for a seed when every finalist of
the full screening is in the better half at the half-way score: the run's result is then
bitwise that of the full screening. Choose with development seeds only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from benchmarks.common.grids import parse_seeds
from benchmarks.common.report import Report, machine_meta, md_table
from benchmarks.paper.halving import halving_keeps_the_finalists
from hpcommon.options import argument_type, command_parser
from hpcommon.progress import progress_bar
from hprnnpb import FitConfig

__all__ = ["main", "markdown", "run"]


def run(seeds: Sequence[int], config: FitConfig | None = None) -> dict[str, Any]:
    """Every seed's record and how many kept the finalists: the payload of halving.json."""
    records = []
    for seed in progress_bar(seeds, desc="seeds"):
        record = halving_keeps_the_finalists(seed, config)
        records.append(record)
        print(f"seed {seed}: finalists kept {record['keeps_the_finalists']}")
    return {
        "meta": machine_meta(),
        "seeds": list(seeds),
        "kept_the_finalists": sum(r["keeps_the_finalists"] for r in records),
        "kept_the_best": sum(r["keeps_the_best"] for r in records),
        "records": records,
    }


def markdown(payload: dict[str, Any]) -> str:
    """The text of halving.md."""
    rows = [
        [
            r["seed"],
            ", ".join(map(str, r["finalists"])),
            ", ".join(map(str, sorted(r["survivors"]))),
            "yes" if r["keeps_the_finalists"] else "no",
        ]
        for r in payload["records"]
    ]
    n = len(payload["records"])
    return "\n".join(
        [
            "# Successive halving of the screening",
            "",
            "`python -m benchmarks.halving`: see the module's docstring.",
            "",
            f"The better half at the half-way score held every finalist of the full screening "
            f"for **{payload['kept_the_finalists']} of {n}** seeds, and the best restart for "
            f"{payload['kept_the_best']} of {n}.",
            "",
            md_table(
                ["seed", "full screening's finalists", "the better half", "finalists kept"], rows
            ),
            "",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.halving", __doc__)
    parser.add_argument(
        "--seeds", type=argument_type(parse_seeds), default="100-105", help="model seeds"
    )
    parser.add_argument("--out", default="reports", help="output folder")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    payload = run(args.seeds)
    report = Report("halving", args.out)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

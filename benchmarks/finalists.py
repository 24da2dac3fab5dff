"""Every finalist of ``fit``'s restarts trained and scored: which choice among them works.

    python -m benchmarks.finalists --seeds 20-29 [--set KEY=V ...] [--finalists N] [--out DIR]

For each model seed, :func:`hprnnpb.fit` trains on the reproduction's analytic data with its
defaults changed by ``--set`` (FitConfig fields, values parsed as JSON scalars) and with
``restart_finalists`` = ``--finalists`` (default: every restart). Each finished finalist is
scored twice: on the TEST set with the reproduction's goals
(:func:`benchmarks.paper.experiment.evaluate_learning`), and on the TRAINING data with both
finalist criteria (:func:`hprnnpb.evaluation.scores.closed_loop_worst` from the trained PB and
:func:`hprnnpb.evaluation.scores.recognised_worst` from PB recognised afresh).

Finalists train independently of one another (each from its own screened state and random
generator), so what a criterion picks among the first K of them is exactly what ``fit``
with ``restart_finalists=K`` keeps: one run measures every K and both criteria, and the
share of good finalists that the screening leaves.

Each seed's record goes to ``DIR/seeds/seed_N.json`` as soon as it is done (two commands on
disjoint seeds may share ``DIR``; a killed run keeps the seeds it finished); the summary of
every record there is then written to ``DIR/finalists.json`` and ``DIR/finalists.md``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from benchmarks.common.grids import parse_grid, parse_seeds
from benchmarks.common.report import Report, machine_meta, md_table
from benchmarks.paper.finalists import passes, pick, score_seed, summarise
from hpcommon.files import atomic_write_bytes
from hpcommon.options import argument_type, command_parser
from hpcommon.progress import progress_bar
from hprnnpb import FitConfig
from hprnnpb.training.config import FINALIST_CRITERIA

__all__ = ["main", "markdown", "pick", "run", "score_seed", "summarise"]


def run(
    seeds: Sequence[int], changes: dict[str, Any], finalists: int | None, out: str | Path
) -> dict[str, Any]:
    """Score every seed (:func:`benchmarks.paper.finalists.score_seed`), each record written to
    ``OUT/seeds/seed_N.json`` as soon as it is done, then summarise every record there: the
    payload of finalists.json.

    Prints one line per seed as it ends.

    :return: The payload, with ``_records`` (every seed record in ``OUT/seeds``, by seed, for
        :func:`markdown`) that :func:`main` drops before writing.
    """
    seeds_dir = Path(out) / "seeds"
    seeds_dir.mkdir(parents=True, exist_ok=True)
    for seed in progress_bar(seeds, desc="seeds"):
        record = score_seed(seed, changes, finalists)
        atomic_write_bytes(seeds_dir / f"seed_{seed}.json", json.dumps(record, indent=1).encode())
        picked = pick(record["finalists"], record["config"]["finalist_criterion"])
        print(f"seed {seed}: kept restart {picked['restart']}, passes {passes(picked)}")
    records = sorted(
        (json.loads(p.read_text()) for p in seeds_dir.glob("seed_*.json")),
        key=lambda r: r["seed"],
    )
    summary = summarise(records)
    return {"meta": machine_meta(), "changes": changes, **summary, "_records": records}


def markdown(payload: dict[str, Any], records: Sequence[dict[str, Any]]) -> str:
    """The text of finalists.md, from the payload and the seed records it summarises."""
    n = len(payload["seeds"])
    k_rows = [
        [row["finalists"], *(row[c] for c in FINALIST_CRITERIA), row["any"]]
        for row in payload["per_k"]
    ]
    seed_rows = [
        [
            r["seed"],
            "; ".join(
                f"r{f['restart']} {f['screening_score']:.1f} / {f['rank']} / "
                f"{'pass' if passes(f) else 'fail'} / {f['worst_cell']:.1e}"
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
            f"Seeds {payload['seeds']}: {payload['finalists_passing']} of "
            f"{payload['finalists']} finalists pass; median worst test cell "
            f"{payload['median_worst_cell']:.2e}.",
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
    parser = command_parser("python -m benchmarks.finalists", __doc__)
    parser.add_argument(
        "--seeds", type=argument_type(parse_seeds), default="20-29", help="model seeds, e.g. 20-29"
    )
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=V", help="FitConfig fields (JSON scalars)"
    )
    parser.add_argument("--finalists", type=int, default=None, help="(default: every restart)")
    parser.add_argument("--out", default="reports/finalists", help="output folder")
    args = parser.parse_args(argv)
    try:
        grid = parse_grid(args.set)
    except ValueError as err:
        parser.error(str(err))
    if any(len(v) != 1 for v in grid.values()):
        parser.error("--set takes one value per key (KEY=V)")
    changes = {k: v[0] for k, v in grid.items()}
    FitConfig().replace(**changes)  # bad fields fail before any training
    torch.set_num_threads(1)
    payload = run(args.seeds, changes, args.finalists, args.out)
    records = payload.pop("_records")
    report = Report("finalists", args.out)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, records))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

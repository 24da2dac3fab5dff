"""Reproduce the paper's experiments: learning, recognition, prediction, generalisation and
coarse sampling ("PB representation with different speeds").

    python -m benchmarks.reproduce_paper [--quick] [--source analytic|sim]
        [--optimizer adam|paper|both] [--out reports/]

Data (``--source analytic``, the default): the paper's curves seen through the observer's
camera model with the paper's timing, resampled to 1.0 s for training and 2.0 s for coarse
sampling (see :mod:`benchmarks.paper_experiment`). ``--source sim`` records the same sets
with the PyBullet simulator.

Writes ``OUT/reproduce_paper.md``, ``OUT/reproduce_paper.json`` and
``OUT/reproduce_paper_*.png``. The experiment is :mod:`benchmarks.paper_experiment` (its
results :mod:`benchmarks.paper_results`), the figures :mod:`benchmarks.paper_figures`, the
markdown :mod:`benchmarks.paper_report`.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import torch

from benchmarks.paper_experiment import (
    ExperimentData,
    Reproduction,
    Settings,
    experiment_data,
    reproduce,
    run_one,
)
from benchmarks.paper_figures import run_figures
from benchmarks.paper_report import markdown
from benchmarks.paper_results import RunResult
from benchmarks.report import Report

__all__ = [
    "ExperimentData",
    "Reproduction",
    "RunResult",
    "Settings",
    "experiment_data",
    "main",
    "run_one",
]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.reproduce_paper", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="Adam only, under 2 minutes")
    parser.add_argument(
        "--source",
        choices=("analytic", "sim"),
        default="analytic",
        help="training data: the analytic curves or the simulator's recordings (analytic)",
    )
    parser.add_argument(
        "--optimizer",
        choices=("adam", "paper", "both"),
        default=None,
        help="default: adam with --quick, both otherwise",
    )
    parser.add_argument("--out", default="reports", help="output folder (reports)")
    parser.add_argument("--seed", type=int, default=None, help="model seed (default 2)")
    parser.add_argument(
        "--epochs", type=int, default=None, help="Adam epochs (default: FitConfig's, 3000)"
    )
    parser.add_argument(
        "--paper-seconds", type=float, default=None, help="time cap of 'paper' in s (150)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--seeds", type=int, default=10, help="full run: Adam model seeds 0..N-1 (10)"
    )
    parser.add_argument(
        "--novel-seeds",
        type=int,
        default=3,
        help="full run: model seeds of the new-shapes-and-colours check (3; 0 skips it)",
    )
    parser.add_argument(
        "--paper-gamma-max",
        type=float,
        default=None,
        help="bound the paper optimizer's PB rate gamma (default: the rule as printed)",
    )
    parser.add_argument(
        "--per-class", type=int, default=None, help="training sequences per class (5)"
    )
    parser.add_argument(
        "--sim-vision",
        choices=("render", "analytic"),
        default="render",
        help="vision of the simulator's recorder (render = camera + OpenCV; default render)",
    )
    parser.add_argument(
        "--no-compare", action="store_true", help="with --source sim: skip the analytic run"
    )
    return parser


def _settings(args: argparse.Namespace) -> Settings:
    """The defaults with the options given on the command line."""
    overrides = {
        "model_seed": args.seed,
        "epochs": args.epochs,
        "per_class": args.per_class,
        "paper_max_seconds": args.paper_seconds,
        "paper_gamma_max": args.paper_gamma_max,
    }
    return dataclasses.replace(Settings(), **{k: v for k, v in overrides.items() if v is not None})


def _print_summary(result: Reproduction, md: Path) -> None:
    for opt, run in result.runs.items():
        print(
            f"[{opt}] separation colour {run.unit_score('colour')}, "
            f"movement {run.unit_score('movement')}"
        )
        print(
            f"[{opt}] recognition accuracy {run.learning.recognition.accuracy:.2f}; "
            f"worst prediction cell {run.worst_cell:.2e}; goals {run.goals}"
        )
    if result.analytic is not None:
        run = result.analytic
        print(
            f"[analytic {run.optimizer}] separation colour {run.unit_score('colour')}, "
            f"movement {run.unit_score('movement')}; recognition "
            f"{run.learning.recognition.accuracy:.2f}"
        )
    print(f"Report: {md}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the reproduction and write its report.

    :param argv: the command-line options (default: ``sys.argv[1:]``).

    :return: The exit status, 0.
    """
    # Configuration.
    args = _parser().parse_args(argv)
    settings = _settings(args)
    choice = args.optimizer or ("adam" if args.quick else "both")
    optimizers = ["adam", "paper"] if choice == "both" else [choice]
    # Set-up.
    torch.set_num_threads(1)  # tiny matrices: one thread is fastest here (see docs/design.md)
    # Run.
    result = reproduce(
        args.source,
        settings,
        optimizers,
        quick=args.quick,
        seeds=() if args.quick else range(args.seeds),
        compare=args.source == "sim" and not args.no_compare,
        sim_vision=args.sim_vision,
        quiet=args.quiet,
        novel_seeds=() if args.quick or args.novel_seeds == 0 else range(args.novel_seeds),
    )
    # Save.
    report = Report("reproduce_paper", args.out)
    figures = {opt: run_figures(report, run, result.data) for opt, run in result.runs.items()}
    report.write_json(result.to_json())
    md = report.write_markdown(markdown(result, figures))
    _print_summary(result, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

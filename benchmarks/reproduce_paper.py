"""Reproduce the paper's experiments: learning, recognition, prediction, generalisation and
coarse sampling ("PB representation with different speeds").

    python -m benchmarks.reproduce_paper [--quick] [--source analytic|sim]
        [--optimizer adam|paper|both] [--out reports/]

Data (``--source analytic``, the default): the paper's curves seen through the observer's
camera model with the paper's timing, resampled to 1.0 s for training and 2.0 s for coarse
sampling (see :mod:`benchmarks.paper.experiment`). ``--source sim`` records the same sets
with the PyBullet simulator.

Writes ``OUT/reproduce_paper.md``, ``OUT/reproduce_paper.json`` and
``OUT/reproduce_paper_*.png``. The experiment is :mod:`benchmarks.paper.experiment` (its
results :mod:`benchmarks.paper.results`), the figures :mod:`benchmarks.paper.figures`, the
markdown :mod:`benchmarks.paper.report`.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import torch

from benchmarks.common.report import Report, machine_meta
from benchmarks.paper.experiment import (
    ExperimentData,
    Reproduction,
    Settings,
    experiment_data,
    run_one,
)
from benchmarks.paper.figures import RunFigures, run_figures
from benchmarks.paper.novel import novel_shapes
from benchmarks.paper.report import markdown
from benchmarks.paper.results import (
    RunResult,
    SeedSweep,
)
from benchmarks.sweep.trials import run_trials
from hpcommon.options import command_parser

__all__ = [
    "ExperimentData",
    "Reproduction",
    "RunResult",
    "Settings",
    "experiment_data",
    "figures",
    "main",
    "markdown",
    "reproduce",
    "run",
    "run_one",
    "seed_sweep",
]


def _parser() -> argparse.ArgumentParser:
    parser = command_parser("python -m benchmarks.reproduce_paper", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="Adam only, under 2 minutes")
    parser.add_argument(
        "--source",
        choices=("analytic", "sim"),
        default="analytic",
        help="training data: the analytic curves or the simulator's recordings",
    )
    parser.add_argument(
        "--optimizer",
        choices=("adam", "paper", "both"),
        default=None,
        help="default: adam with --quick, both otherwise",
    )
    parser.add_argument("--seed", type=int, default=None, help="model seed (default 2)")
    parser.add_argument(
        "--epochs", type=int, default=None, help="Adam epochs (default: FitConfig's, 3000)"
    )
    parser.add_argument(
        "--paper-seconds", type=float, default=None, help="time cap of 'paper' in s (150)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--seeds", type=int, default=10, help="full run: Adam model seeds 0..N-1")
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


def seed_sweep(seeds: Sequence[int], s: Settings, quiet: bool) -> SeedSweep:
    """Items 1-5 with Adam for several model seeds: how robust the headline result is.

    Each seed is one :func:`trial` (the same trial function as ``python -m
    benchmarks.sweep``), run as Ray Tune trials when Ray is installed and in this process
    otherwise.

    :param seeds: the model seeds.
    :param s: the settings (``model_seed`` is each seed in turn).
    :param quiet: no progress bars.

    :return: One trial record per seed.
    """
    configs = [
        {
            "seed": int(seed),
            "items": 5,
            "per_class": s.per_class,
            "data_seed": s.data_seed,
            **({} if s.epochs is None else {"epochs": s.epochs}),
        }
        for seed in seeds
    ]
    trials, engine = run_trials(configs, quiet=quiet)
    return SeedSweep(tuple(trials), engine)


def run(
    source: str,
    s: Settings,
    optimizers: Sequence[str],
    *,
    quick: bool,
    seeds: Sequence[int] = (),
    compare: bool = False,
    sim_vision: str = "render",
    quiet: bool = False,
    novel_seeds: Sequence[int] = (),
) -> Reproduction:
    """Run the whole reproduction: its ``to_json()`` is the payload of reproduce_paper.json.

    :param source: "analytic" or "sim".
    :param s: the settings.
    :param optimizers: the optimizers to run items 1-5 with.
    :param quick: a quick run (recorded in the results).
    :param seeds: model seeds of the seed sweep (none: no sweep).
    :param compare: also run Adam on the analytic data (for ``source="sim"``).
    :param sim_vision: the simulator's vision, with ``source="sim"``.
    :param quiet: no progress bars.
    :param novel_seeds: model seeds of the new-shapes check (none: skipped).

    :return: Everything the report needs.
    """
    t0 = time.perf_counter()
    data = experiment_data(source, s, quiet=quiet, sim_vision=sim_vision)
    data_seconds = time.perf_counter() - t0
    runs = {opt: run_one(opt, data, s, quiet) for opt in optimizers}
    machine = machine_meta()
    sweep = seed_sweep(seeds, s, quiet) if seeds else None
    analytic = None
    if compare:
        analytic = run_one("adam", experiment_data("analytic", s, quiet=True), s, quiet)
    novel = None
    if novel_seeds:
        novel = novel_shapes(novel_seeds, epochs=s.epochs)
    return Reproduction(
        source, sim_vision, quick, s, data, data_seconds, machine, runs, sweep, analytic, novel
    )


#: The former name of :func:`run`.
reproduce = run


def figures(report: Report, result: Reproduction) -> dict[str, RunFigures]:
    """Every run's figures (:func:`benchmarks.paper.figures.run_figures`), by optimizer."""
    return {opt: run_figures(report, one, result.data) for opt, one in result.runs.items()}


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
    result = run(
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
    figs = figures(report, result)
    report.write_json(result.to_json())
    md = report.write_markdown(markdown(result, figs))
    _print_summary(result, md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

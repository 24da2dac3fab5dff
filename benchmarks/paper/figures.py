"""The figures of the paper reproduction: PB map, training cost, recognition traces,
prediction, and the circles next to the coarse-sampling PB."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from benchmarks.common.report import COUNTS, Report, plt
from benchmarks.paper.experiment import ExperimentData
from benchmarks.paper.results import IO_UNITS, RunResult

__all__ = [
    "COL",
    "MARK",
    "UNIT_NAMES",
    "RunFigures",
    "run_figures",
    "scatter_pb",
]

MARK = {"cosine": "^", "square": "s", "circle": "o"}
COL = {"yellow": "#d4b000", "green": "#2a9d3a"}
UNIT_COLOURS = ("#d4b000", "#d62728", "#2a9d3a", "#17becf")
UNIT_NAMES = tuple(f"{axis} {colour}" for axis, colour in IO_UNITS)  # legend: "u yellow", ...


def _trained_with(optimizer: str) -> str:
    return "trained with " + ("the paper's optimizer" if optimizer == "paper" else optimizer)


@dataclass(frozen=True)
class RunFigures:
    """The file names of one run's figures."""

    pb: str
    recognition: str
    prediction: str
    loss: str
    generalisation_speed: str


def scatter_pb(
    ax: plt.Axes, values: np.ndarray, labels: Sequence[str], hollow: bool = False
) -> None:
    """PB activations as points: marker = movement, colour = ball colour.

    :param ax: the axes.
    :param values: (N, 2) PB activations.
    :param labels: "movement,colour" per row.
    :param hollow: draw outlines only (a background of trained PB).
    """
    for v, label in zip(values, labels, strict=True):
        m, c = label.split(",")
        ax.scatter(
            v[0],
            v[1],
            marker=MARK.get(m, "x"),
            s=60,
            edgecolors=COL[c],
            facecolors="none" if hollow else COL[c],
            linewidths=1.5,
        )
    ax.axhline(0, color="0.8", lw=0.8)
    ax.axvline(0, color="0.8", lw=0.8)
    ax.set_xlabel("PB$^d$ (feeds the ventral layer)")
    ax.set_ylabel("PB$^v$ (feeds the dorsal layer)")


def _pb_map(run: RunResult, data: ExperimentData) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(5, 4.2))
    scatter_pb(ax, run.learning.trained_pb, data.train.labels)
    ax.set_title(f"PB learned in training ({run.optimizer}, no recognition); ^ cosine, ■ square")
    return fig


def _recognition(run: RunResult, data: ExperimentData) -> plt.Figure:
    recognition = run.learning.recognition
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for j, ax in enumerate(axes):
        for i, label in enumerate(data.test.labels):
            m, c = label.split(",")
            ax.plot(
                recognition.history[:, i, j],
                color=COL[c],
                ls="-" if m == "cosine" else "--",
                label=label,
            )
        ax.set_xlabel("recognition iteration")
        ax.set_ylabel(["PB$^d$ activation", "PB$^v$ activation"][j])
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"PB during recognition of the test sequences (method {recognition.recipe.short()}; "
        f"{_trained_with(run.optimizer)})"
    )
    return fig


def _prediction(run: RunResult, data: ExperimentData) -> plt.Figure:
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    test = data.test
    for ax, x, label in zip(axes.flat, test.sequences, test.labels, strict=True):
        pred = run.learning.predictions[label]
        steps = np.arange(1, len(x))
        for k in range(x.shape[1]):
            ax.plot(steps, x[1:, k], ".", color=UNIT_COLOURS[k], ms=3)
            ax.plot(
                steps,
                pred[:, k],
                "-",
                color=UNIT_COLOURS[k],
                lw=1,
                label=f"unit {k + 1} ({UNIT_NAMES[k]})",
            )
        ax.set_title(label)
        ax.set_xlabel(f"step ({test.dt:.1f} s each)")
        ax.set_ylabel("unit value (image coordinate, 0-1)")
    axes[0, 0].legend(fontsize=8, ncol=2)
    fig.suptitle(
        f"Generated (lines) vs true (dots), {_trained_with(run.optimizer)}: closed loop from "
        f"step 1 and the PB\nrecognised with method {run.learning.recognition.recipe.short()}"
    )
    return fig


def _loss(run: RunResult) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.semilogy(run.learning.training.loss_history)
    ax.set_xlabel("epoch")
    ax.xaxis.set_major_formatter(COUNTS)
    ax.set_ylabel("C (Eq. energy)")
    ax.set_title(f"training cost ({run.optimizer})")
    return fig


def _generalisation_speed(run: RunResult, data: ExperimentData) -> plt.Figure:
    circles, coarse = run.generalisation, run.coarse
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    scatter_pb(axes[0], run.learning.trained_pb, data.train.labels, hollow=True)
    scatter_pb(axes[0], circles.pb, circles.labels)
    axes[0].set_title(
        f"circles (filled ●) among the trained PB (hollow)\nrecognised with method "
        f"{circles.recipe.short()}",
        fontsize=9,
    )
    scatter_pb(axes[1], coarse.pb, coarse.labels)
    axes[1].set_title(
        f"PB after training on the coarse sampling\n({coarse.dt:.1f} s, {run.optimizer})",
        fontsize=9,
    )
    return fig


def run_figures(report: Report, run: RunResult, data: ExperimentData) -> RunFigures:
    """Save one run's figures as ``NAME_OPTIMIZER_*.png``.

    :param report: where to save them.
    :param run: the run's results.
    :param data: the data sets it used.

    :return: The file names, for the markdown links.
    """
    opt = run.optimizer
    pb = report.figure(_pb_map(run, data), f"{opt}_pb")
    recognition = report.figure(_recognition(run, data), f"{opt}_recognition")
    prediction = report.figure(_prediction(run, data), f"{opt}_prediction")
    loss = report.figure(_loss(run), f"{opt}_loss")
    speed = report.figure(_generalisation_speed(run, data), f"{opt}_generalisation_speed")
    return RunFigures(pb, recognition, prediction, loss, speed)

"""The markdown report of the paper reproduction (``reproduce_paper.md``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from benchmarks.common.report import figure_link, goals_table, md_table
from benchmarks.paper.experiment import Reproduction
from benchmarks.paper.figures import RunFigures
from benchmarks.paper.results import CLASSES, IO_UNITS, Circle, Generalisation, RunResult, SeedSweep
from hprnnpb import paper as P

__all__ = ["GOALS", "markdown"]

GOALS = {
    "colour_and_movement_on_different_units": (
        "colour and movement are each separated best by a different PB unit"
    ),
    "separation_scores_above_1": "both separation scores exceed 1",
    "recognition_accuracy_1": "every test sequence is assigned to its own class",
    "prediction_cells_within_paper_max": (
        f"the worst prediction cell is at most {P.PREDICTION_ERROR_MAX:.2e}, the largest MSE "
        "of the paper's table"
    ),
}
SCORE = (
    "Score: |mean_A - mean_B| / largest within-class std of one PB unit, for the two values "
    "of a property (cosine vs square, yellow vs green); the best unit is the one with the "
    "higher score."
)
WITHIN = (
    "Within score: the property scored separately inside each value of the other one (colour "
    "among the cosines only, then among the squares only; movement among the yellow ones, "
    "then among the green ones), the smaller of the two; 0 unless the unit orders the two "
    "classes the same way in both."
)
UNITS = (
    "Units 1-4 are the network's inputs and outputs, u and v (image coordinates over the "
    "width and the height, 0-1) of each colour layer: "
    + ", ".join(
        f"unit {k + 1} = {axis} of the {colour} layer" for k, (axis, colour) in enumerate(IO_UNITS)
    )
    + "; the layer of the other colour stays 0."
)
WORST_CELL = "Worst prediction cell: the largest per-unit MSE over the four test classes."
SIM_VISION = {"render": "rendered camera + OpenCV", "analytic": "ray-tested projection"}


def _sci(value: float) -> str:
    return f"{value:.2e}"


def _header(result: Reproduction) -> list[str]:
    """The title and the data in one line."""
    train = result.data.train
    return [
        "# Reproducing the HP-RNNPB paper",
        "",
        f"Source: **{result.source}**; {len(train)} training sequences of "
        f"{int(train.lengths[0])} steps (sampling {train.dt:.1f} s, resampled from the "
        f"paper's {result.data.recorded_dt:.1f} s timing); {result.mode} run; "
        f"{result.machine['date']}.",
        "",
    ]


def _training_line(run: RunResult) -> str:
    """How the training went, in one line."""
    t = run.learning.training
    end = " (the cost diverged; the lowest-cost epoch is kept)." if t.diverged else "."
    return (
        f"Training: {t.epochs} epochs, final C = {t.final_loss:.4g} (lowest "
        f"{t.lowest_loss:.4g}), {t.seconds:.1f} s{end}"
    )


def _learning(run: RunResult, figs: RunFigures) -> list[str]:
    """Section 1: the PB map and the separation scores."""
    sep, within = run.learning.separation, run.learning.within
    rows = [
        [
            p,
            sep.of(p).unit,
            f"{sep.of(p).score:.2f}",
            *(f"{s:.2f}" for s in sep.of(p).scores.values()),
            within.unit_score(p),
        ]
        for p in ("colour", "movement")
    ]
    header = ["property", "best unit", "score", *(f"score {u}" for u in sep.colour.scores)]
    return [
        "### 1. Learning: PB self-organisation",
        "",
        f"{figure_link('PB', figs.pb)} {figure_link('loss', figs.loss)}",
        "",
        "The PB map shows the PB learned in training (no recognition).",
        "",
        md_table([*header, "within score: unit / score"], rows),
        "",
        SCORE,
        "",
        WITHIN,
        "",
    ]


def _recognition(run: RunResult, figs: RunFigures) -> list[str]:
    """Section 2: recognition accuracy and traces."""
    recognition = run.learning.recognition
    return [
        "### 2. Recognition",
        "",
        f"Each test sequence (one per class) is recognised ({recognition.recipe.describe()}) "
        "and assigned to the trained class whose PB centroid is nearest. "
        f"Accuracy: **{recognition.accuracy:.2f}**",
        "",
        figure_link("recognition", figs.recognition),
        "",
    ]


def _prediction(run: RunResult, figs: RunFigures) -> list[str]:
    """Section 3: the prediction errors next to the paper's."""
    error = run.learning.prediction_error
    rows = [
        [c, *(_sci(v) for v in error[c]), ", ".join(_sci(v) for v in P.PREDICTION_ERROR[c])]
        for c in CLASSES
    ]
    header = ["MSE", *(f"unit {k + 1}" for k in range(len(IO_UNITS))), "paper (units 1-4)"]
    return [
        "### 3. Prediction (closed loop from the recognised PB and the first step)",
        "",
        figure_link("prediction", figs.prediction),
        "",
        UNITS,
        "",
        md_table(header, rows),
        "",
        f"{WORST_CELL} Here: {_sci(run.worst_cell)} (the paper's largest: "
        f"{_sci(P.PREDICTION_ERROR_MAX)}).",
        "",
    ]


def _counted(circles: list[Circle], which: Callable[[Circle], bool]) -> str:
    return f"{sum(which(c) for c in circles)} of {len(circles)}"


def _circle_counts(g: Generalisation, which: Callable[[Circle], bool]) -> str:
    """How many circles satisfy ``which``, e.g. "2 of 4 (yellow 2 of 2, green 0 of 2)"."""
    by_colour = g.by_colour()
    per_colour = ", ".join(f"{colour} {_counted(cs, which)}" for colour, cs in by_colour.items())
    return f"{_counted(list(g.circles), which)} ({per_colour})"


def _circle_verdict(g: Generalisation) -> str:
    """Where the circles fall along the movement unit, in words."""
    sides = {
        colour: {"square" if c.closer_to_square else "cosine" for c in cs}
        for colour, cs in g.by_colour().items()
    }
    mixed = [colour for colour, s in sides.items() if len(s) > 1]
    if mixed:
        return (
            f"The {' and '.join(mixed)} circles fall on both sides (some nearer cosine, some "
            "nearer square): no clear resemblance."
        )
    unanimous = {colour: next(iter(s)) for colour, s in sides.items()}
    if set(unanimous.values()) == {"square"}:
        return "All circles lie nearer square, as in the paper (circle PB signs resemble square's)."
    if set(unanimous.values()) == {"cosine"}:
        return "All circles lie nearer cosine, unlike the paper (there they resemble square)."
    places = ", ".join(f"the {colour} ones near {side}" for colour, side in unanimous.items())
    return (
        f"The circles split by colour: {places}. So the share nearer square, "
        f"{g.closer_to_square:.2f}, means one colour on each side, not circles halfway between "
        "the classes; in the paper, circle PB signs resemble square's for both colours."
    )


def _generalisation(run: RunResult, figs: RunFigures) -> list[str]:
    """Section 4: where the circles fall, in numbers and words."""
    g = run.generalisation
    rows = [
        [
            c.label,
            np.round(c.pb, 3).tolist(),
            c.signs_as_square,
            c.signs_as_cosine,
            f"{c.movement_coordinate:.2f}",
            c.nearest_class,
        ]
        for c in g.circles
    ]
    header = ["circle", "PB", "signs as square", "signs as cosine", "movement coord.", "nearest"]
    movement = run.learning.separation.movement
    lines = [
        "### 4. Generalisation: circles",
        "",
        figure_link("generalisation", figs.generalisation_speed),
        "",
        f"Circles (a movement not trained) recognised with {g.recipe.describe()}; the left "
        "panel shows them among the trained PB.",
        "",
        md_table(header, rows),
        "",
        "Signs relative to the centre of the trained PB; movement coordinate: the position "
        f"along the movement unit ({movement.unit}), 0 at the cosine centroid of the same "
        "colour, 1 at the square one.",
        "",
        f"Circles nearer square: {_circle_counts(g, lambda c: c.closer_to_square)}; PB signs "
        f"as square's: {_circle_counts(g, lambda c: c.signs_as_square)}; as cosine's: "
        f"{_circle_counts(g, lambda c: c.signs_as_cosine)}. {_circle_verdict(g)}",
        "",
    ]
    if movement.score <= 1:
        lines += [
            f"The movement unit hardly separates cosine from square in this run (score "
            f"{movement.score:.2f}), so the movement coordinates, and which movement a circle "
            "lies nearer, say little.",
            "",
        ]
    return lines


def _coarse(run: RunResult) -> list[str]:
    """Section 5: the PB of the coarse training next to the main ones."""
    c = run.coarse
    rows = [
        ["main", *(f"{v:.3f}" for v in c.mean_abs_pb_main)]
        + [run.unit_score(p) for p in ("colour", "movement")],
        ["coarse", *(f"{v:.3f}" for v in c.mean_abs_pb)]
        + [c.separation.unit_score(p) for p in ("colour", "movement")],
    ]
    header = ["", "mean abs PB^d", "mean abs PB^v", "colour unit / score", "movement unit / score"]
    return [
        f"### 5. Coarse sampling ({c.dt:.1f} s, {c.steps} steps)",
        "",
        f"A fresh network trained on the recordings sampled every {c.dt:.1f} s (the ball "
        "appears to move faster); its trained PB are the right panel of the generalisation "
        "figure.",
        "",
        md_table(header, rows),
        "",
    ]


def _run(run: RunResult, figs: RunFigures) -> list[str]:
    """Sections 1-5 and the goals of one optimizer."""
    return [
        f"## Optimizer: {run.optimizer}",
        "",
        _training_line(run),
        "",
        *_learning(run, figs),
        *_recognition(run, figs),
        *_prediction(run, figs),
        *_generalisation(run, figs),
        *_coarse(run),
        "### Goals",
        "",
        goals_table(run.goals, GOALS),
        "",
    ]


def _sweep(sweep: SeedSweep) -> list[str]:
    """The seed sweep: one row per model seed (items 1-5 each)."""

    def unit(record: dict) -> str:
        return f"{record['unit']} / {record['score']:.2f}"

    rows = []
    for t in sweep.trials:
        row = [
            t["config"]["seed"],
            unit(t["colour"]),
            unit(t["movement"]),
            unit(t["within"]["colour"]),
            unit(t["within"]["movement"]),
            f"{t['recognition_accuracy']:.2f}",
            _sci(t["worst_cell"]),
            "yes" if t["colour_on_pb_d"] else "no",
            "yes" if all(t["goals"].values()) else "no",
        ]
        if "circles_closer_to_square" in t:
            row += [
                f"{t['circles_closer_to_square']:.2f}",
                ", ".join(f"{v:.2f}" for v in t["mean_abs_pb_main"]),
                ", ".join(f"{v:.2f}" for v in t["mean_abs_pb_coarse"]),
            ]
        rows.append(row)
    header = [
        "model seed",
        "colour unit / score",
        "movement unit / score",
        "colour within movement",
        "movement within colour",
        "recognition",
        "worst prediction cell",
        "colour on PB^d, movement on PB^v",
        "all goals",
    ]
    if "circles_closer_to_square" in sweep.trials[0]:
        header += ["circles nearer square", "mean abs PB (main)", "mean abs PB (coarse)"]
    n = len(sweep.trials)
    summary = sweep.summary_json()
    per_goal = ", ".join(f"{g} {met} of {n}" for g, met in sweep.per_goal_met.items())
    lines = [
        "## Robustness over model seeds (Adam, fit's defaults)",
        "",
        md_table(header, rows),
        "",
        f"{SCORE} {WITHIN} {WORST_CELL}",
        "",
        f"All goals met for {sweep.all_goals_met} of {n} seeds; with colour on PB^d and "
        f"movement on PB^v (the assignment the architecture is built for) for "
        f"{summary['all_goals_and_colour_on_pb_d']} of {n}. Per goal: {per_goal}. Trials ran "
        f"on {sweep.engine}.",
        "",
    ]
    if "circles_nearer_square" in summary:
        main, coarse = summary["mean_abs_pb_main"], summary["mean_abs_pb_coarse"]
        lines += [
            f"Circles: the share of seeds whose circles fall nearer square (more than half of "
            f"them): {summary['circles_nearer_square']:.2f}. Coarse sampling: mean abs PB "
            f"{coarse[0]:.2f} (PB^d), {coarse[1]:.2f} (PB^v) against {main[0]:.2f}, "
            f"{main[1]:.2f} for the main training; smaller for "
            f"{summary['coarse_smaller']:.2f} of the seeds (the paper: smaller).",
            "",
        ]
    return lines


def _novel(novel: dict) -> list[str]:
    """New shapes and colours, trained with fit's defaults."""
    rows = [
        [
            r["seed"],
            _sci(r["train_median"]),
            _sci(r["train_worst"]),
            _sci(r["new_median"]),
            _sci(r["new_worst"]),
        ]
        for r in novel["seeds"]
    ]
    goal = novel["goal"]
    return [
        "## New shapes and colours (not the paper's), fit's defaults",
        "",
        f"Movements {', '.join(novel['primitives'])}; colour layers "
        f"{', '.join(novel['colours'])}; {novel['train_sequences']} training and "
        f"{novel['new_sequences']} new recordings. Closed-loop generation from the first step "
        "(MSE over every unit and step): the training sequences with their learned PB, the new "
        "ones with the recognised PB.",
        "",
        md_table(["model seed", "train median", "train worst", "new median", "new worst"], rows),
        "",
        f"Goal (median <= {goal['median_le']:g}, worst <= {goal['worst_le']:g} for every seed):"
        f" {'met' if goal['met'] else 'not met'}.",
        "",
    ]


def _comparison(result: Reproduction, analytic: RunResult) -> list[str]:
    """Simulated-robot numbers next to the analytic ones (same settings)."""

    def row(name: str, run: RunResult) -> list[str]:
        return [
            name,
            run.optimizer,
            *(run.unit_score(p) for p in ("colour", "movement")),
            f"{run.learning.recognition.accuracy:.2f}",
            _sci(run.worst_cell),
            f"{run.learning.training.final_loss:.3g}",
        ]

    vision = SIM_VISION.get(result.sim_vision, result.sim_vision)
    rows = [row(f"sim ({vision})", run) for run in result.runs.values()]
    rows.append(row("analytic camera model", analytic))
    header = [
        "data",
        "optimizer",
        "colour unit / score",
        "movement unit / score",
        "recognition",
        "worst prediction cell",
        "final C",
    ]
    return [
        "## Simulated robot vs analytic camera model",
        "",
        md_table(header, rows),
        "",
        f"{SCORE} {WORST_CELL}",
        "",
    ]


def markdown(result: Reproduction, figures: Mapping[str, RunFigures]) -> str:
    """The report.

    :param result: the reproduction.
    :param figures: optimizer -> the file names of its figures.

    :return: The markdown text.
    """
    lines = _header(result)
    for opt, run in result.runs.items():
        lines += _run(run, figures[opt])
    if result.sweep is not None:
        lines += _sweep(result.sweep)
    if result.analytic is not None:
        lines += _comparison(result, result.analytic)
    if result.novel is not None:
        lines += _novel(result.novel)
    lines += [
        "## Settings",
        "",
        "```",
        str(dataclasses.asdict(result.settings)),
        "```",
        "",
        f"Training (fit's defaults, the recipe): `{result.settings.fit_config('adam').to_dict()}`.",
        "",
    ]
    return "\n".join(lines)

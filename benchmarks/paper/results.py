"""What the paper reproduction finds, as values, and their JSON form.

Each result knows what follows from it (the worst prediction cell, the goals, ...); its
``to_json()`` writes the layout of ``reproduce_paper.json``, which other tools read: keep
its keys, their order and their values as they are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from benchmarks.common.report import unit_score
from hprnnpb import HPRNNPB
from hprnnpb import paper as P
from hprnnpb.training.result import FitResult

__all__ = [
    "CLASSES",
    "IO_UNITS",
    "MOVEMENTS",
    "PROPERTIES",
    "Circle",
    "CoarseSampling",
    "Generalisation",
    "LearningResult",
    "Recipe",
    "Recognition",
    "RunResult",
    "SeedSweep",
    "Separation",
    "Training",
    "UnitScore",
    "pb_by_class",
]

CLASSES = ("cosine,yellow", "cosine,green", "square,yellow", "square,green")
MOVEMENTS = ("cosine", "square")
PROPERTIES = ("movement", "colour")  # the order of hprnnpb.evaluation.metrics.pb_separation
# The network's input/output units as (axis, colour layer): unit k + 1 is IO_UNITS[k], so
# unit 1 = u of the yellow layer, 2 = v yellow, 3 = u green, 4 = v green.
IO_UNITS = tuple((axis, colour) for colour in P.FEATURES for axis in ("u", "v"))


def pb_by_class(pb: np.ndarray, labels: Sequence[str]) -> dict[str, list[list[float]]]:
    """The PB rows of each class.

    :param pb: (N, 2) PB activations.
    :param labels: one "movement,colour" label per row.

    :return: Class -> its rows, for the four trained classes.
    """
    lab = np.array(labels)
    return {c: pb[lab == c].tolist() for c in CLASSES}


@dataclass(frozen=True)
class Recipe:
    """How PB were recognised (the arguments of :func:`hprnnpb.recognize`)."""

    method: str
    iterations: int
    lr: float
    tol: float | None

    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments for :func:`hprnnpb.recognize`."""
        return {
            "method": self.method,
            "iterations": self.iterations,
            "lr": self.lr,
            "tol": self.tol,
        }

    def describe(self) -> str:
        """The recipe in words, e.g. "method adam, 300 iterations, lr 0.05"."""
        if self.tol is None:
            return f"method {self.method}, {self.iterations} iterations, lr {self.lr:g}"
        return (
            f"method {self.method}, up to {self.iterations} iterations (stopping once no PB "
            f"moves by more than {self.tol:g}), lr {self.lr:g}"
        )

    def short(self) -> str:
        """The recipe for a figure title, e.g. "adam, 300 iterations, lr 0.05"."""
        if self.tol is None:
            return f"{self.method}, {self.iterations} iterations, lr {self.lr:g}"
        return (
            f"{self.method}, up to {self.iterations} iterations (tol {self.tol:g}), lr {self.lr:g}"
        )


@dataclass(frozen=True)
class Training:
    """One training run (:func:`hprnnpb.fit`) in brief."""

    epochs: int
    final_loss: float
    lowest_loss: float
    seconds: float
    stopped_early: bool
    diverged: bool
    loss_history: tuple[float, ...]

    @classmethod
    def from_fit(cls, result: FitResult) -> Training:
        """Summarise a training run.

        :param result: what :func:`hprnnpb.fit` returned.

        :return: Its summary.
        """
        return cls(
            epochs=result.epochs,
            final_loss=result.final_loss,
            lowest_loss=min(result.loss_history, default=float("nan")),
            seconds=result.seconds,
            stopped_early=result.stopped_early,
            diverged=result.diverged,
            loss_history=tuple(result.loss_history),
        )

    def to_json(self) -> dict[str, Any]:
        """The JSON record (without the loss history)."""
        return {
            "epochs": self.epochs,
            "final_loss": self.final_loss,
            "lowest_loss": self.lowest_loss,
            "seconds": self.seconds,
            "stopped_early": self.stopped_early,
            "diverged": self.diverged,
        }


@dataclass(frozen=True)
class UnitScore:
    """The PB unit that separates one property best, its score, and every unit's score."""

    unit: str
    score: float
    scores: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        """``{"unit", "score", "scores"}``."""
        return {"unit": self.unit, "score": self.score, "scores": dict(self.scores)}


@dataclass(frozen=True)
class Separation:
    """How the PB units separate the movements and the colours.

    Holds :func:`hprnnpb.evaluation.metrics.pb_separation` (pooled score) or
    :func:`hprnnpb.evaluation.metrics.conditional_separation` (the "within" score).
    """

    movement: UnitScore
    colour: UnitScore

    @classmethod
    def from_metric(cls, record: Mapping[str, Mapping[str, Any]]) -> Separation:
        """Read the dict of :func:`~hprnnpb.evaluation.metrics.pb_separation` or its conditional
        variant.

        :param record: the metric's dict.

        :return: The same as a value.
        """
        parts = {
            p: UnitScore(record[p]["unit"], record[p]["score"], dict(record[p]["scores"]))
            for p in PROPERTIES
        }
        return cls(**parts)

    def of(self, prop: str) -> UnitScore:
        """One property's best unit.

        :param prop: "movement" or "colour".

        :return: That property's best unit and scores.
        """
        if prop not in PROPERTIES:
            raise ValueError(f"prop must be one of {PROPERTIES}, got {prop!r}")
        return getattr(self, prop)

    def unit_score(self, prop: str) -> str:
        """One property's best unit and score for a table.

        :param prop: "movement" or "colour".

        :return: "unit / score", e.g. "pb_d / 14.71".
        """
        return unit_score(self.to_json(), prop)

    def to_json(self) -> dict[str, Any]:
        """The metric's dict."""
        return {p: self.of(p).to_json() for p in PROPERTIES}


@dataclass(frozen=True)
class Recognition:
    """The test sequences' recognised PB and the class nearest to each."""

    labels: tuple[str, ...]
    pb: np.ndarray  # (N, 2) PB activations
    nearest: tuple[str, ...]  # nearest trained class centroid per sequence
    history: np.ndarray  # (updates + 1, N, 2) PB activations during recognition
    recipe: Recipe

    @property
    def accuracy(self) -> float:
        """The share of test sequences whose nearest class is their own."""
        return float(np.mean([g == t for g, t in zip(self.nearest, self.labels, strict=True)]))

    def to_json(self) -> dict[str, Any]:
        """Label -> ``{"pb", "nearest_class"}``."""
        return {
            t: {"pb": v.tolist(), "nearest_class": g}
            for t, v, g in zip(self.labels, self.pb, self.nearest, strict=True)
        }


@dataclass(frozen=True)
class LearningResult:
    """Items 1-3 of one run: learning (PB self-organisation), recognition, prediction."""

    model: HPRNNPB
    training: Training
    train_labels: tuple[str, ...]
    trained_pb: np.ndarray  # (N, 2) PB activations after training
    separation: Separation
    within: Separation
    recognition: Recognition
    predictions: dict[str, np.ndarray]  # test class -> generated (T - 1, 4) sequence
    prediction_error: dict[str, list[float]]  # test class -> MSE of units 1-4

    @property
    def worst_cell(self) -> float:
        """The worst prediction cell: the largest per-unit MSE over the four test classes."""
        return max(max(v) for v in self.prediction_error.values())

    @property
    def goals(self) -> dict[str, bool]:
        """The reproduction's goals for this run: name -> met."""
        sep = self.separation
        return {
            "colour_and_movement_on_different_units": sep.colour.unit != sep.movement.unit,
            "separation_scores_above_1": sep.colour.score > 1 and sep.movement.score > 1,
            "recognition_accuracy_1": self.recognition.accuracy == 1.0,
            "prediction_cells_within_paper_max": all(
                v <= P.PREDICTION_ERROR_MAX for row in self.prediction_error.values() for v in row
            ),
        }

    @property
    def all_goals(self) -> bool:
        """Whether every goal is met."""
        return all(self.goals.values())

    def unit_score(self, prop: str) -> str:
        """One property's best unit and score after training, for a table.

        :param prop: "movement" or "colour".

        :return: "unit / score", e.g. "pb_d / 14.71".
        """
        return self.separation.unit_score(prop)

    def to_json(self) -> dict[str, Any]:
        """The first part of a run's JSON record (items 1-3 and the goals)."""
        return {
            "training": self.training.to_json(),
            "pb_separation": self.separation.to_json(),
            "pb_separation_within": self.within.to_json(),
            "trained_pb": pb_by_class(self.trained_pb, self.train_labels),
            "recognition_accuracy": self.recognition.accuracy,
            "recognition": self.recognition.to_json(),
            "prediction_error": dict(self.prediction_error),
            "goals": self.goals,
        }


@dataclass(frozen=True)
class Circle:
    """Where one recognised circle falls relative to the trained classes of its colour.

    ``signs_as_*``: whether the signs of its PB, relative to the centre of the trained PB,
    are those of that class's centroid. ``movement_coordinate``: its position along the
    movement unit with the cosine centroid of its colour at 0 and the square one at 1.
    """

    label: str
    pb: np.ndarray
    signs_as_cosine: bool
    signs_as_square: bool
    movement_coordinate: float
    nearest_class: str

    @property
    def colour(self) -> str:
        """The circle's colour."""
        return self.label.split(",")[1]

    @property
    def closer_to_square(self) -> bool:
        """Whether it lies nearer square than cosine along the movement unit."""
        return self.movement_coordinate > 0.5

    def to_json(self) -> dict[str, Any]:
        """``{"label", "pb", "signs_match", "movement_coordinate", "nearest_class"}``."""
        return {
            "label": self.label,
            "pb": self.pb.tolist(),
            "signs_match": {"cosine": self.signs_as_cosine, "square": self.signs_as_square},
            "movement_coordinate": self.movement_coordinate,
            "nearest_class": self.nearest_class,
        }


@dataclass(frozen=True)
class Generalisation:
    """Item 4: the recognised circles (a movement not trained)."""

    circles: tuple[Circle, ...]
    recipe: Recipe

    @property
    def pb(self) -> np.ndarray:
        """(N, 2) the circles' PB activations."""
        return np.stack([c.pb for c in self.circles])

    @property
    def labels(self) -> tuple[str, ...]:
        """The circles' labels."""
        return tuple(c.label for c in self.circles)

    @property
    def signs_as_square(self) -> float:
        """The share of circles whose PB signs are square's."""
        return float(np.mean([c.signs_as_square for c in self.circles]))

    @property
    def signs_as_cosine(self) -> float:
        """The share of circles whose PB signs are cosine's."""
        return float(np.mean([c.signs_as_cosine for c in self.circles]))

    @property
    def closer_to_square(self) -> float:
        """The share of circles nearer square than cosine along the movement unit."""
        return float(np.mean([c.closer_to_square for c in self.circles]))

    def by_colour(self) -> dict[str, list[Circle]]:
        """Colour -> its circles, in order of appearance."""
        out: dict[str, list[Circle]] = {}
        for c in self.circles:
            out.setdefault(c.colour, []).append(c)
        return out

    def to_json(self) -> dict[str, Any]:
        """``{"circles", "signs_as_square", "signs_as_cosine", "closer_to_square"}``."""
        return {
            "circles": [c.to_json() for c in self.circles],
            "signs_as_square": self.signs_as_square,
            "signs_as_cosine": self.signs_as_cosine,
            "closer_to_square": self.closer_to_square,
        }


@dataclass(frozen=True)
class CoarseSampling:
    """Item 5: the network trained on the coarser sampling (the ball appears faster)."""

    dt: float
    steps: int
    training: Training
    labels: tuple[str, ...]
    pb: np.ndarray  # (N, 2) PB activations after training on the coarse set
    separation: Separation
    main_pb: np.ndarray  # (N, 2) PB activations of the main training, for comparison

    @property
    def mean_abs_pb(self) -> np.ndarray:
        """(2,) the mean absolute PB per unit after the coarse training."""
        return np.abs(self.pb).mean(0)

    @property
    def mean_abs_pb_main(self) -> np.ndarray:
        """(2,) the mean absolute PB per unit after the main training."""
        return np.abs(self.main_pb).mean(0)

    def to_json(self) -> dict[str, Any]:
        """The ``coarse_sampling`` record."""
        return {
            "dt": self.dt,
            "steps": self.steps,
            "final_loss": self.training.final_loss,
            "pb_separation": self.separation.to_json(),
            "mean_abs_pb": self.mean_abs_pb.tolist(),
            "mean_abs_pb_main": self.mean_abs_pb_main.tolist(),
            "trained_pb": pb_by_class(self.pb, self.labels),
        }


@dataclass(frozen=True)
class RunResult:
    """Items 1-5 for one optimizer."""

    optimizer: str
    learning: LearningResult
    generalisation: Generalisation
    coarse: CoarseSampling
    seconds: float

    @property
    def worst_cell(self) -> float:
        """The largest per-unit prediction MSE over the four test classes."""
        return self.learning.worst_cell

    @property
    def goals(self) -> dict[str, bool]:
        """The reproduction's goals: name -> met."""
        return self.learning.goals

    def unit_score(self, prop: str) -> str:
        """One property's best unit and score after training, for a table.

        :param prop: "movement" or "colour".

        :return: "unit / score", e.g. "pb_d / 14.71".
        """
        return self.learning.unit_score(prop)

    def to_json(self) -> dict[str, Any]:
        """The run's JSON record."""
        return {
            **self.learning.to_json(),
            "generalisation": self.generalisation.to_json(),
            "coarse_sampling": self.coarse.to_json(),
            "seconds": self.seconds,
        }


@dataclass(frozen=True)
class SeedSweep:
    """Items 1-5 with Adam for several model seeds (one sweep trial each,
    :func:`benchmarks.paper.experiment.trial`): how robust the headline result is."""

    trials: tuple[dict[str, Any], ...]  # trial records, in seed order
    engine: str = "in-process"  # "ray" or "in-process"

    @property
    def seeds(self) -> list[int]:
        """The model seeds."""
        return [int(t["config"]["seed"]) for t in self.trials]

    @property
    def all_goals_met(self) -> int:
        """The number of seeds that meet every goal."""
        return sum(all(t["goals"].values()) for t in self.trials)

    @property
    def per_goal_met(self) -> dict[str, int]:
        """Goal -> the number of seeds that meet it."""
        return {g: sum(t["goals"][g] for t in self.trials) for g in self.trials[0]["goals"]}

    @property
    def colour_on_pb_d(self) -> int:
        """Seeds with colour on PB^d and movement on PB^v (the architecture's assignment)."""
        return sum(bool(t["colour_on_pb_d"]) for t in self.trials)

    def rows_json(self) -> list[dict[str, Any]]:
        """The ``seed_sweep`` records, one per seed."""
        keep = (
            "colour",
            "movement",
            "within",
            "recognition_accuracy",
            "goals",
            "colour_on_pb_d",
            "circles_closer_to_square",
            "mean_abs_pb_main",
            "mean_abs_pb_coarse",
            "seconds",
        )
        return [
            {
                "seed": int(t["config"]["seed"]),
                **{k: t[k] for k in keep if k in t},
                "worst_prediction_cell": t["worst_cell"],
            }
            for t in self.trials
        ]

    def summary_json(self) -> dict[str, Any]:
        """The ``seed_sweep_summary`` record."""
        out: dict[str, Any] = {
            "seeds": len(self.trials),
            "all_goals_met": self.all_goals_met,
            "per_goal_met": self.per_goal_met,
            "colour_on_pb_d": self.colour_on_pb_d,
            "all_goals_and_colour_on_pb_d": sum(
                all(t["goals"].values()) and bool(t["colour_on_pb_d"]) for t in self.trials
            ),
            "engine": self.engine,
        }
        circles = [
            t["circles_closer_to_square"] for t in self.trials if "circles_closer_to_square" in t
        ]
        if circles:
            out["circles_nearer_square"] = float(np.mean([c > 0.5 for c in circles]))
            out["circles_closer_to_square_mean"] = float(np.mean(circles))
        coarse = [t for t in self.trials if "mean_abs_pb_coarse" in t]
        if coarse:
            out["mean_abs_pb_main"] = np.mean([t["mean_abs_pb_main"] for t in coarse], 0).tolist()
            out["mean_abs_pb_coarse"] = np.mean(
                [t["mean_abs_pb_coarse"] for t in coarse], 0
            ).tolist()
            out["coarse_smaller"] = float(
                np.mean(
                    [
                        np.mean(t["mean_abs_pb_coarse"]) < np.mean(t["mean_abs_pb_main"])
                        for t in coarse
                    ]
                )
            )
        return out

"""The paper's experiment: data, training, recognition, prediction, generalisation, coarse
sampling and the seed sweep.

Data (``source="analytic"``): the paper's curves in the presenter's torso frame, mapped into
the NAO arm's reach with 3-D presenter noise, projected through the observer's bottom camera
(``nao_observe_env.geometry.analytic``), with the paper's timing: 20 waypoints a loop, 4 s each,
observed every 0.2 s (400 samples a loop). The network is trained on a resampled variant
that keeps every 5th sample (1.0 s, 80 steps a loop): the held samples in between repeat the
same point. Coarse sampling keeps every 10th (2.0 s, 40 steps), so the ball appears to move
faster. ``source="sim"`` records the same sets with the PyBullet simulator.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from benchmarks.paper.results import (
    MOVEMENTS,
    Circle,
    CoarseSampling,
    Generalisation,
    LearningResult,
    Recipe,
    Recognition,
    RunResult,
    SeedSweep,
    Separation,
    Training,
)
from hpcommon.progress import progress_bar
from hprnnpb import (
    HPRNNPB,
    FitConfig,
    HPConfig,
    SequenceDataset,
    encode,
    fit,
    generate,
    recognize,
)
from hprnnpb import paper as P
from hprnnpb.evaluation.metrics import (
    conditional_separation,
    nearest_centroid,
    pb_separation,
    per_unit_mse,
)
from hprnnpb.nn.functional import lecun_tanh

__all__ = [
    "COARSE",
    "PB_UNITS",
    "RESAMPLE",
    "SAMPLE_OFFSET",
    "ExperimentData",
    "Reproduction",
    "Settings",
    "analytic_dataset",
    "evaluate_learning",
    "experiment_data",
    "generalisation",
    "learn_recognise_predict",
    "resample",
    "run_one",
    "sim_dataset",
    "trial",
]

RESAMPLE = 5  # 0.2 s -> 1.0 s
COARSE = 10  # 0.2 s -> 2.0 s
SAMPLE_OFFSET = 3  # first kept sample at 0.6 s: mid-move, so each step sees the move
PB_UNITS = ("pb_d", "pb_v")  # the unit names of hprnnpb.evaluation.metrics


@dataclass(frozen=True)
class Settings:
    """Hyper-parameters of one reproduction (defaults: the full run). Training uses
    ``fit``'s defaults (:class:`hprnnpb.FitConfig`, the recipe) apart from the fields here."""

    epochs: int | None = None  # None: FitConfig's default
    model_seed: int = 2
    data_seed: int = 0
    per_class: int = 5
    paper_max_seconds: float = 150.0
    paper_gamma_max: float | None = None  # None: the paper's PB rule as printed
    recognition_iterations: int = 300
    recognition_lr: float = 0.05
    workers: int | None = None  # fit's worker processes (None: its default, the cores)

    def fit_config(self, optimizer: str) -> FitConfig:
        """The training settings of one run: Adam for ``epochs``, or the paper's optimizer
        capped at ``paper_max_seconds``; both keep the lowest-cost state on divergence."""
        recipe = FitConfig()
        if optimizer == "adam":
            return recipe.replace(
                seed=self.model_seed,
                epochs=self.epochs or recipe.epochs,
                stop_on_divergence=True,
            )
        return recipe.replace(  # the paper's optimizer as printed: time-capped, one run,
            optimizer=optimizer,  # no priors on the PB (the recipe's input noise stays)
            seed=self.model_seed,
            epochs=10**9,
            max_seconds=self.paper_max_seconds,
            stop_on_divergence=True,
            restarts=1,
            pb_decay=0.0,
            pb_decorrelation=0.0,
            lr_anneal=0.0,  # (an Adam schedule: the paper's rule has none)
            pb_gamma_max=self.paper_gamma_max,
        )

    @property
    def trace_recipe(self) -> Recipe:
        """Recognition of the test set: many small Adam steps, all of them run (the PB traces
        of the paper's recognition figure)."""
        return Recipe("adam", self.recognition_iterations, self.recognition_lr, tol=None)

    @property
    def circle_recipe(self) -> Recipe:
        """Recognition of the circles: Adam, stopping once the PB settle."""
        return Recipe("adam", self.recognition_iterations, self.recognition_lr, tol=1e-5)


# ---------------------------------------------------------------------------- data
def analytic_dataset(
    primitives: Sequence[str], per_class: int, seed: int, progress: bool = False
) -> SequenceDataset:
    """Recordings with the paper's timing at 0.2 s, through the camera model.

    :param primitives: movement names, e.g. ("cosine", "square").
    :param per_class: recordings per movement and colour.
    :param seed: seed of the presenter noise.
    :param progress: unused (the camera model is fast); the signature of :func:`sim_dataset`.

    :return: The recordings, labelled "movement,colour".
    """
    from nao_observe_env.geometry.analytic import observe_trajectory

    rng = np.random.default_rng(seed)
    seqs, labels = [], []
    for prim in primitives:
        for layer, colour in enumerate(P.FEATURES):
            for _ in range(per_class):
                uv, in_view = observe_trajectory(
                    prim, timing="paper", dt=P.TRAINING_SAMPLING_S, rng=rng
                )
                if not in_view.all():
                    raise RuntimeError(f"a {prim} trajectory leaves the observer's image")
                seqs.append(encode(uv, layer, len(P.FEATURES)))
                labels.append(f"{prim},{colour}")
    return SequenceDataset(tuple(seqs), tuple(labels), P.FEATURES, P.TRAINING_SAMPLING_S)


def sim_dataset(
    primitives: Sequence[str],
    per_class: int,
    seed: int,
    progress: bool = True,
    vision: str = "render",
) -> SequenceDataset:
    """The same recordings made in the PyBullet scene.

    :param primitives: movement names.
    :param per_class: recordings per movement and colour.
    :param seed: seed of the recorder.
    :param progress: show the recorder's progress bar.
    :param vision: "render" (the rendered camera and the OpenCV colour-threshold pipeline) or
        "analytic" (ray-tests the projection).

    :return: The recordings, labelled "movement,colour".
    """
    from nao_observe_env.training.record import record_dataset

    return record_dataset(
        primitives=tuple(primitives),
        colours=P.FEATURES,
        per_class=per_class,
        timing="paper",
        dt=P.TRAINING_SAMPLING_S,
        vision=vision,
        seed=seed,
        progress=progress,
    )


def resample(data: SequenceDataset, every: int, offset: int = SAMPLE_OFFSET) -> SequenceDataset:
    """Keep every ``every``-th sample starting at ``offset`` (a longer sampling period).

    :param data: the recordings.
    :param every: keep one sample in ``every``.
    :param offset: index of the first kept sample.

    :return: The resampled recordings (``dt`` multiplied by ``every``).
    """
    return SequenceDataset(
        tuple(s[offset::every] for s in data.sequences), data.labels, data.features, data.dt * every
    )


@dataclass(frozen=True)
class ExperimentData:
    """The data sets of one reproduction, already resampled for training."""

    train: SequenceDataset
    test: SequenceDataset
    circle: SequenceDataset
    coarse: SequenceDataset
    recorded_dt: float
    recorded_steps: int

    def splits(self) -> tuple[SequenceDataset, ...]:
        """(train, test, circle, coarse)."""
        return self.train, self.test, self.circle, self.coarse


def experiment_data(
    source: str, s: Settings, quiet: bool = False, sim_vision: str = "render"
) -> ExperimentData:
    """Training (``s.per_class`` per class), test (1 per class), circle (2 per colour) and
    coarse sets.

    :param source: "analytic" or "sim".
    :param s: the settings (``per_class``, ``data_seed``).
    :param quiet: no progress bars.
    :param sim_vision: the simulator's vision, with ``source="sim"``.

    :return: The data sets.
    """
    if source == "analytic":
        make = analytic_dataset
    else:
        make = functools.partial(sim_dataset, vision=sim_vision)
    plan = [
        (MOVEMENTS, s.per_class, 0),
        (MOVEMENTS, 1, 1),
        (("circle",), 2, 2),
    ]
    raw = [
        make(prims, n, s.data_seed + offset, progress=not quiet)
        for prims, n, offset in progress_bar(plan, enabled=not quiet, desc=f"data[{source}]")
    ]
    train, test, circle = (resample(d, RESAMPLE) for d in raw)
    return ExperimentData(
        train, test, circle, resample(raw[0], COARSE), raw[0].dt, int(raw[0].lengths[0])
    )


# ---------------------------------------------------------------------------- one run
def _train(
    data: SequenceDataset,
    optimizer: str,
    s: Settings,
    quiet: bool,
    fit_config: FitConfig | None = None,
) -> tuple[HPRNNPB, Training, np.ndarray]:
    """Train a fresh network; returns it, the training summary and the trained PB.

    :param fit_config: the training settings (default: :meth:`Settings.fit_config`).
    """
    config = fit_config or s.fit_config(optimizer)
    model = HPRNNPB(HPConfig(n_features=data.n_features), seed=config.seed)
    result = fit(
        model,
        list(data.sequences),
        list(data.labels),
        config,
        progress=not quiet,
        workers=s.workers,
    )
    return model, Training.from_fit(result), result.pb.numpy()


def learn_recognise_predict(
    optimizer: str,
    train: SequenceDataset,
    test: SequenceDataset,
    s: Settings,
    quiet: bool,
    fit_config: FitConfig | None = None,
) -> LearningResult:
    """Items 1-3: learning (PB self-organisation), recognition, prediction.

    :param optimizer: "adam" or "paper".
    :param train: the training set.
    :param test: the test set (one sequence per class).
    :param s: the settings.
    :param quiet: no progress bars.

    :return: The trained model and what it learned, recognised and predicted.
    """
    model, training, trained = _train(train, optimizer, s, quiet, fit_config)
    return evaluate_learning(model, training, trained, train, test, s)


def evaluate_learning(
    model: HPRNNPB,
    training: Training,
    trained: np.ndarray,
    train: SequenceDataset,
    test: SequenceDataset,
    s: Settings,
) -> LearningResult:
    """Items 1-3 of a trained network: its PB self-organisation, the recognition of the
    test set and the prediction from what was recognised.

    :param model: the trained network.
    :param training: its training summary.
    :param trained: the trained PB activations, one row per training sequence.
    :param train: the training set.
    :param test: the test set.
    :param s: the settings (the recognition recipe).

    :return: What it learned, recognised and predicted.
    """
    # 2. Recognition of new trajectories.
    recipe = s.trace_recipe
    pb, history = recognize(model, list(test.sequences), return_history=True, **recipe.kwargs())
    recognised = pb.numpy()
    recognition = Recognition(
        labels=tuple(test.labels),
        pb=recognised,
        nearest=tuple(nearest_centroid(trained, train.labels, recognised)),
        history=lecun_tanh(torch.as_tensor(history)).numpy(),  # rho -> PB activations
        recipe=recipe,
    )
    # 3. Prediction from the recognised PB and the first step.
    predictions = {
        label: generate(model, pb[i], x[:1], len(x) - 1)
        for i, (x, label) in enumerate(zip(test.sequences, test.labels, strict=True))
    }
    return LearningResult(
        model=model,
        training=training,
        train_labels=tuple(train.labels),
        trained_pb=trained,
        separation=Separation.from_metric(pb_separation(trained, train.labels)),
        within=Separation.from_metric(conditional_separation(trained, train.labels)),
        recognition=recognition,
        predictions=predictions,
        prediction_error={
            label: per_unit_mse(predictions[label], x[1:]).tolist()
            for x, label in zip(test.sequences, test.labels, strict=True)
        },
    )


def generalisation(
    learning: LearningResult, circle: SequenceDataset, recipe: Recipe
) -> Generalisation:
    """Item 4: where recognised circles fall relative to the trained cosine and square
    classes.

    Signs are taken relative to the centre of the trained PB (the paper's PB are centred on
    0); the movement coordinate is the position along the movement unit with cosine's
    centroid (same colour) at 0 and square's at 1.

    :param learning: items 1-3 of the run (its model, trained PB and movement unit).
    :param circle: the circle set.
    :param recipe: how to recognise the circles.

    :return: The circles' PB and where they fall.
    """
    circle_pb = recognize(learning.model, list(circle.sequences), **recipe.kwargs()).numpy()
    trained, labels = learning.trained_pb, learning.train_labels
    lab = np.asarray(labels)
    centre = trained.mean(0)
    unit = PB_UNITS.index(learning.separation.movement.unit)
    circles = []
    for label, v in zip(circle.labels, circle_pb, strict=True):
        colour = label.split(",")[1]
        cen = {m: trained[lab == f"{m},{colour}"].mean(0) for m in MOVEMENTS}
        signs = {m: bool(np.all(np.sign(v - centre) == np.sign(cen[m] - centre))) for m in cen}
        span = cen["square"][unit] - cen["cosine"][unit]
        circles.append(
            Circle(
                label=label,
                pb=v,
                signs_as_cosine=signs["cosine"],
                signs_as_square=signs["square"],
                movement_coordinate=float((v[unit] - cen["cosine"][unit]) / span),
                nearest_class=nearest_centroid(trained, labels, v[None])[0],
            )
        )
    return Generalisation(tuple(circles), recipe)


def coarse_sampling(
    optimizer: str, coarse: SequenceDataset, main_pb: np.ndarray, s: Settings, quiet: bool
) -> CoarseSampling:
    """Item 5: a fresh network trained on the coarser sampling.

    :param optimizer: "adam" or "paper".
    :param coarse: the coarse training set.
    :param main_pb: the PB of the main training, for comparison.
    :param s: the settings.
    :param quiet: no progress bars.

    :return: The coarse training and its PB.
    """
    _, training, pb = _train(coarse, optimizer, s, quiet)
    return CoarseSampling(
        dt=coarse.dt,
        steps=int(coarse.lengths[0]),
        training=training,
        labels=tuple(coarse.labels),
        pb=pb,
        separation=Separation.from_metric(pb_separation(pb, coarse.labels)),
        main_pb=main_pb,
    )


def run_one(optimizer: str, data: ExperimentData, s: Settings, quiet: bool) -> RunResult:
    """Items 1-5 for one optimizer.

    :param optimizer: "adam" or "paper".
    :param data: the data sets.
    :param s: the settings.
    :param quiet: no progress bars.

    :return: The run's results (``seconds``: items 1-5 together).
    """
    t0 = time.perf_counter()
    learning = learn_recognise_predict(optimizer, data.train, data.test, s, quiet)
    circles = generalisation(learning, data.circle, s.circle_recipe)
    coarse = coarse_sampling(optimizer, data.coarse, learning.trained_pb, s, quiet)
    return RunResult(optimizer, learning, circles, coarse, time.perf_counter() - t0)


# ---------------------------------------------------------------------------- sweep trials
@functools.lru_cache(maxsize=2)
def _trial_data(per_class: int, data_seed: int) -> ExperimentData:
    return experiment_data("analytic", Settings(per_class=per_class, data_seed=data_seed), True)


def trial(config: dict[str, Any]) -> dict[str, Any]:
    """One sweep trial: train on the reproduction's analytic data and score items 1-3.

    :param config: ``seed`` (the model seed: weights and the run's generator) and any
        :class:`~hprnnpb.FitConfig` fields (the rest keep ``fit``'s defaults); optionally
        ``per_class`` and ``data_seed`` of the data.
    :return: ``{"config", "goals", "colour_unit", "movement_unit", "colour_score",
        "movement_score", "colour_on_pb_d", "recognition_accuracy", "worst_cell",
        "final_loss", "seconds"}`` (plain data).
    """
    t0 = time.perf_counter()
    config = dict(config)
    data = _trial_data(int(config.get("per_class", 5)), int(config.get("data_seed", 0)))
    fields = {k: v for k, v in config.items() if k in FitConfig.defaults()}
    seed = int(config.get("seed", Settings.model_seed))
    # one worker: the sweep runs its trials side by side, one core each
    s = Settings(model_seed=seed, epochs=config.get("epochs"), workers=1)
    fit_config = s.fit_config("adam").replace(**fields)
    learning = learn_recognise_predict(
        "adam", data.train, data.test, s, quiet=True, fit_config=fit_config
    )
    sep = learning.separation
    extra: dict[str, Any] = {}
    if int(config.get("items", 3)) >= 5:  # items 4 and 5: circles and coarse sampling
        circles = generalisation(learning, data.circle, s.circle_recipe)
        _, _, coarse_pb = _train(data.coarse, "adam", s, True, fit_config)
        extra = {
            "circles_closer_to_square": circles.closer_to_square,
            "mean_abs_pb_main": np.abs(learning.trained_pb).mean(0).tolist(),
            "mean_abs_pb_coarse": np.abs(coarse_pb).mean(0).tolist(),
        }
    return {
        "config": config,
        "colour": sep.colour.to_json(),
        "movement": sep.movement.to_json(),
        "within": learning.within.to_json(),
        "goals": learning.goals,
        "colour_unit": sep.colour.unit,
        "movement_unit": sep.movement.unit,
        "colour_score": sep.colour.score,
        "movement_score": sep.movement.score,
        "colour_on_pb_d": sep.colour.unit == "pb_d" and sep.movement.unit == "pb_v",
        "recognition_accuracy": learning.recognition.accuracy,
        "worst_cell": learning.worst_cell,
        "final_loss": learning.training.final_loss,
        **extra,
        "seconds": time.perf_counter() - t0,
    }


# ---------------------------------------------------------------------------- everything
@dataclass(frozen=True)
class Reproduction:
    """A whole reproduction: its configuration, data, runs, seed sweep and comparison."""

    source: str
    sim_vision: str
    quick: bool
    settings: Settings
    data: ExperimentData
    data_seconds: float
    machine: dict[str, Any]  # benchmarks.common.report.machine_meta() after the runs
    runs: dict[str, RunResult]  # optimizer -> run
    sweep: SeedSweep | None
    analytic: RunResult | None  # with source="sim": Adam on the analytic camera model
    novel: dict[str, Any] | None = None  # new shapes and colours (benchmarks.paper.novel)

    @property
    def mode(self) -> str:
        """ "quick" or "full"."""
        return "quick" if self.quick else "full"

    def meta_json(self) -> dict[str, Any]:
        """The ``meta`` record."""
        return {
            **self.machine,
            "source": self.source,
            "sim_vision": self.sim_vision if self.source == "sim" else None,
            "mode": self.mode,
            "settings": dataclasses.asdict(self.settings),
            "fit": self.settings.fit_config("adam").to_dict(),
            "train_sequences": len(self.data.train),
            "train_steps": int(self.data.train.lengths[0]),
            "train_dt": self.data.train.dt,
            "recorded_dt": self.data.recorded_dt,
            "recorded_steps": self.data.recorded_steps,
            "data_seconds": self.data_seconds,
            "paper_prediction_error": P.PREDICTION_ERROR,
        }

    def to_json(self) -> dict[str, Any]:
        """The payload of ``reproduce_paper.json``."""
        payload: dict[str, Any] = {
            "meta": self.meta_json(),
            "runs": {opt: run.to_json() for opt, run in self.runs.items()},
        }
        if self.sweep is not None:
            payload["seed_sweep"] = self.sweep.rows_json()
            payload["seed_sweep_summary"] = self.sweep.summary_json()
        if self.analytic is not None:
            payload["analytic_comparison"] = {"adam": self.analytic.to_json()}
        if self.novel is not None:
            payload["novel_shapes"] = self.novel
        return payload

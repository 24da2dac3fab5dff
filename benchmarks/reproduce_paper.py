"""Reproduce the paper's experiments: learning, recognition, prediction, generalisation and
coarse sampling ("PB representation with different speeds").

    python -m benchmarks.reproduce_paper [--quick] [--source analytic|sim]
        [--optimizer adam|paper|both] [--out reports/]

Data (``--source analytic``, the default): the paper's curves in the presenter's torso frame,
mapped into the NAO arm's reach with 3-D presenter noise, projected through the observer's
bottom camera (``nao_observe_env.analytic``), with the paper's timing: 20 waypoints a loop,
4 s each, observed every 0.2 s (400 samples a loop). The network is trained on a resampled
variant that keeps every 5th sample (1.0 s, 80 steps a loop): the held samples in between
repeat the same point. Coarse sampling keeps every 10th (2.0 s, 40 steps), so the ball
appears to move faster. ``--source sim`` records the same sets with the PyBullet simulator.

Writes ``OUT/reproduce_paper.md``, ``OUT/reproduce_paper.json`` and
``OUT/reproduce_paper_*.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from benchmarks.report import Report, machine_meta, md_table, plt
from hprnnpb import HPRNNPB, PB, HPConfig, SequenceDataset, encode, fit, generate, recognize
from hprnnpb import paper as P
from hprnnpb.metrics import conditional_separation, nearest_centroid, pb_separation, per_unit_mse
from hprnnpb.pb import lecun_tanh

CLASSES = ("cosine,yellow", "cosine,green", "square,yellow", "square,green")
RESAMPLE = 5  # 0.2 s -> 1.0 s
COARSE = 10  # 0.2 s -> 2.0 s
SAMPLE_OFFSET = 3  # first kept sample at 0.6 s: mid-move, so each step sees the move


@dataclass(frozen=True)
class Settings:
    """Hyper-parameters of one reproduction (defaults: the full run)."""

    epochs: int = 3000
    lr: float = 3e-3
    pb_lr: float = 0.1
    input_noise: float = 0.05
    model_seed: int = 2
    data_seed: int = 0
    per_class: int = 5
    paper_max_seconds: float = 150.0
    recognition_iterations: int = 300
    recognition_lr: float = 0.05


# ---------------------------------------------------------------------------- data
def analytic_dataset(
    primitives: Sequence[str], per_class: int, seed: int, progress: bool = False
) -> SequenceDataset:
    """Recordings with the paper's timing at 0.2 s, through the camera model."""
    from nao_observe_env.analytic import observe_trajectory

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
    """The same recordings made in the PyBullet scene (by default the rendered camera and the
    OpenCV colour-threshold pipeline; ``vision="analytic"`` ray-tests the projection)."""
    from nao_observe_env.record import record_dataset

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
    """Keep every ``every``-th sample starting at ``offset`` (a longer sampling period)."""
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
        return self.train, self.test, self.circle, self.coarse


def experiment_data(
    source: str, s: Settings, quiet: bool = False, sim_vision: str = "render"
) -> ExperimentData:
    """Training (5 per class), test (1 per class), circle (2 per colour) and coarse sets."""
    if source == "analytic":
        make = analytic_dataset
    else:
        make = functools.partial(sim_dataset, vision=sim_vision)
    plan = [
        (("cosine", "square"), s.per_class, 0),
        (("cosine", "square"), 1, 1),
        (("circle",), 2, 2),
    ]
    raw = [
        make(prims, n, s.data_seed + offset, progress=not quiet)
        for prims, n, offset in tqdm(plan, desc=f"data[{source}]", disable=quiet, leave=False)
    ]
    train, test, circle = (resample(d, RESAMPLE) for d in raw)
    return ExperimentData(
        train, test, circle, resample(raw[0], COARSE), raw[0].dt, int(raw[0].lengths[0])
    )


# ---------------------------------------------------------------------------- one run
def _train(data: SequenceDataset, optimizer: str, s: Settings, quiet: bool):
    model = HPRNNPB(HPConfig(n_features=data.n_features), seed=s.model_seed)
    result = fit(
        model,
        list(data.sequences),
        list(data.labels),
        optimizer=optimizer,
        epochs=s.epochs if optimizer == "adam" else 10**9,
        lr=s.lr,
        pb_lr=s.pb_lr,
        input_noise=s.input_noise,
        seed=s.model_seed,
        max_seconds=None if optimizer == "adam" else s.paper_max_seconds,
        stop_on_divergence=True,
        progress=not quiet,
    )
    return model, result


def _recognise(model: HPRNNPB, data: SequenceDataset, s: Settings) -> tuple[PB, np.ndarray]:
    pb, history = recognize(
        model,
        list(data.sequences),
        iterations=s.recognition_iterations,
        lr=s.recognition_lr,
        method="adam",  # many small steps: the PB traces of the paper's recognition figure
        tol=None,
        return_history=True,
    )
    return pb, lecun_tanh(torch.as_tensor(history)).numpy()  # rho -> PB activations


@dataclass(frozen=True)
class Core:
    """Items 1-3 of one run: the trained model and what the figures need."""

    R: dict[str, Any]
    model: HPRNNPB
    trained: np.ndarray
    history: np.ndarray
    predictions: dict[str, np.ndarray]
    loss: list[float]


def learn_recognise_predict(
    optimizer: str, train: SequenceDataset, test: SequenceDataset, s: Settings, quiet: bool
) -> Core:
    """Items 1-3: learning (PB self-organisation), recognition, prediction."""
    model, result = _train(train, optimizer, s, quiet)
    trained = result.pb.numpy()
    R: dict[str, Any] = {
        "training": {
            "epochs": result.epochs,
            "final_loss": result.final_loss,
            "lowest_loss": min(result.loss_history, default=float("nan")),
            "seconds": result.seconds,
            "stopped_early": result.stopped_early,
            "diverged": result.diverged,
        }
    }
    # 1. Learning: PB self-organisation.
    R["pb_separation"] = pb_separation(trained, train.labels)
    R["pb_separation_within"] = conditional_separation(trained, train.labels)
    R["trained_pb"] = {c: trained[np.array(train.labels) == c].tolist() for c in CLASSES}
    # 2. Recognition of new trajectories.
    pb, history = _recognise(model, test, s)
    recognised = pb.numpy()
    guess = nearest_centroid(trained, train.labels, recognised)
    R["recognition_accuracy"] = float(
        np.mean([g == t for g, t in zip(guess, test.labels, strict=True)])
    )
    R["recognition"] = {
        t: {"pb": v.tolist(), "nearest_class": g}
        for t, v, g in zip(test.labels, recognised, guess, strict=True)
    }
    # 3. Prediction from the recognised PB and the first step.
    predictions = {
        label: generate(model, pb[i], x[:1], len(x) - 1)
        for i, (x, label) in enumerate(zip(test.sequences, test.labels, strict=True))
    }
    R["prediction_error"] = {
        label: per_unit_mse(predictions[label], x[1:]).tolist()
        for x, label in zip(test.sequences, test.labels, strict=True)
    }
    R["goals"] = goals(R)
    return Core(R, model, trained, history, predictions, result.loss_history)


def seed_sweep(
    seeds: Sequence[int],
    train: SequenceDataset,
    test: SequenceDataset,
    s: Settings,
    quiet: bool,
    main_run: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Items 1-3 with Adam for several model seeds: how robust the headline result is.

    ``main_run`` (the Adam record made with ``s.model_seed``) is reused, not recomputed.
    """
    rows = []
    for seed in tqdm(seeds, desc="seeds", disable=quiet, leave=False):
        if main_run is not None and seed == s.model_seed:
            R = main_run
        else:
            run_settings = dataclasses.replace(s, model_seed=seed)
            R = learn_recognise_predict("adam", train, test, run_settings, True).R
        rows.append(
            {
                "seed": seed,
                "colour": R["pb_separation"]["colour"],
                "movement": R["pb_separation"]["movement"],
                "within": R["pb_separation_within"],
                "recognition_accuracy": R["recognition_accuracy"],
                "worst_prediction_cell": max(max(v) for v in R["prediction_error"].values()),
                "goals": R["goals"],
            }
        )
    return rows


def run_one(
    optimizer: str,
    train: SequenceDataset,
    test: SequenceDataset,
    circle: SequenceDataset,
    coarse: SequenceDataset,
    s: Settings,
    report: Report | None,
    quiet: bool,
) -> dict[str, Any]:
    """Items 1-5 for one optimizer; returns the JSON record R (figures when ``report``)."""
    t0 = time.perf_counter()
    core = learn_recognise_predict(optimizer, train, test, s, quiet)
    R, model, trained = core.R, core.model, core.trained
    # 4. Generalisation: circles.
    circle_pb = recognize(
        model,
        list(circle.sequences),
        iterations=s.recognition_iterations,
        lr=s.recognition_lr,
        method="adam",
    ).numpy()
    R["generalisation"] = generalisation(trained, train.labels, circle_pb, circle.labels, R)
    # 5. Coarse sampling.
    _, coarse_result = _train(coarse, optimizer, s, quiet)
    coarse_pb = coarse_result.pb.numpy()
    R["coarse_sampling"] = {
        "dt": coarse.dt,
        "steps": int(coarse.lengths[0]),
        "final_loss": coarse_result.final_loss,
        "pb_separation": pb_separation(coarse_pb, coarse.labels),
        "mean_abs_pb": np.abs(coarse_pb).mean(0).tolist(),
        "mean_abs_pb_main": np.abs(trained).mean(0).tolist(),
        "trained_pb": {c: coarse_pb[np.array(coarse.labels) == c].tolist() for c in CLASSES},
    }
    R["seconds"] = time.perf_counter() - t0
    if report is not None:
        _figures(report, optimizer, (train, test, circle, coarse), core, circle_pb, coarse_pb)
    return R


def generalisation(
    trained: np.ndarray,
    labels: Sequence[str],
    circle_pb: np.ndarray,
    circle_labels: Sequence[str],
    R: dict[str, Any],
) -> dict[str, Any]:
    """Where recognised circles fall relative to the trained cosine and square classes.

    Signs are taken relative to the centre of the trained PB (the paper's PB are centred on
    0); ``movement_coordinate`` is the position along the movement unit with cosine's
    centroid (same colour) at 0 and square's at 1.
    """
    lab = np.asarray(labels)
    centre = trained.mean(0)
    unit = ("pb_d", "pb_v").index(R["pb_separation"]["movement"]["unit"])
    rows = []
    for label, v in zip(circle_labels, circle_pb, strict=True):
        colour = label.split(",")[1]
        cen = {m: trained[lab == f"{m},{colour}"].mean(0) for m in ("cosine", "square")}
        signs = {
            m: bool(np.all(np.sign(v - centre) == np.sign(cen[m] - centre)))
            for m in ("cosine", "square")
        }
        span = cen["square"][unit] - cen["cosine"][unit]
        rows.append(
            {
                "label": label,
                "pb": v.tolist(),
                "signs_match": signs,
                "movement_coordinate": float((v[unit] - cen["cosine"][unit]) / span),
                "nearest_class": nearest_centroid(trained, labels, v[None])[0],
            }
        )
    return {
        "circles": rows,
        "signs_as_square": float(np.mean([r["signs_match"]["square"] for r in rows])),
        "signs_as_cosine": float(np.mean([r["signs_match"]["cosine"] for r in rows])),
        "closer_to_square": float(np.mean([r["movement_coordinate"] > 0.5 for r in rows])),
    }


def goals(R: dict[str, Any]) -> dict[str, bool]:
    """The issue's goals for one run."""
    sep = R["pb_separation"]
    out = {
        "colour_and_movement_on_different_units": sep["colour"]["unit"] != sep["movement"]["unit"],
        "separation_scores_above_1": sep["colour"]["score"] > 1 and sep["movement"]["score"] > 1,
        "recognition_accuracy_1": R["recognition_accuracy"] == 1.0,
        "prediction_cells_within_paper_max": all(
            v <= P.PREDICTION_ERROR_MAX for row in R["prediction_error"].values() for v in row
        ),
    }
    return out


# ---------------------------------------------------------------------------- figures
MARK = {"cosine": "^", "square": "s", "circle": "o"}
COL = {"yellow": "#d4b000", "green": "#2a9d3a"}


def _scatter(ax: plt.Axes, values: np.ndarray, labels: Sequence[str], hollow: bool = False) -> None:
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


def _figures(
    report: Report,
    optimizer: str,
    sets: tuple[SequenceDataset, ...],
    core: Core,
    circle_pb: np.ndarray,
    coarse_pb: np.ndarray,
) -> None:
    """The run's PNGs: PB map, recognition traces, prediction, loss, circles + speeds."""
    train, test, circle, coarse = sets
    trained, history, predictions = core.trained, core.history, core.predictions
    fig, ax = plt.subplots(figsize=(5, 4.2))
    _scatter(ax, trained, train.labels)
    ax.set_title(f"PB after training ({optimizer}); ^ cosine, ■ square")
    report.figure(fig, f"{optimizer}_pb")

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for j, ax in enumerate(axes):
        for i, label in enumerate(test.labels):
            m, c = label.split(",")
            ax.plot(history[:, i, j], color=COL[c], ls="-" if m == "cosine" else "--", label=label)
        ax.set_xlabel("recognition iteration")
        ax.set_ylabel(["PB$^d$", "PB$^v$"][j])
    axes[0].legend(fontsize=8)
    fig.suptitle(f"PB during recognition ({optimizer})")
    report.figure(fig, f"{optimizer}_recognition")

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    unit_colours = ["#d4b000", "#d62728", "#2a9d3a", "#17becf"]
    for ax, (x, label) in zip(
        axes.flat, zip(test.sequences, test.labels, strict=True), strict=True
    ):
        pred = predictions[label]
        for k in range(x.shape[1]):
            ax.plot(np.arange(1, len(x)), x[1:, k], ".", color=unit_colours[k], ms=3)
            ax.plot(
                np.arange(1, len(x)),
                pred[:, k],
                "-",
                color=unit_colours[k],
                lw=1,
                label=f"unit {k + 1}",
            )
        ax.set_title(label)
    axes[0, 0].legend(fontsize=8, ncol=4)
    fig.suptitle(
        f"Generated (lines) vs true (dots), from the recognised PB and step 1 ({optimizer})"
    )
    report.figure(fig, f"{optimizer}_prediction")

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.semilogy(core.loss)
    ax.set_xlabel("epoch")
    ax.set_ylabel("C (Eq. energy)")
    ax.set_title(f"training cost ({optimizer})")
    report.figure(fig, f"{optimizer}_loss")

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    _scatter(axes[0], trained, train.labels, hollow=True)
    _scatter(axes[0], circle_pb, circle.labels)
    axes[0].set_title("circles (filled ●) among the trained PB")
    _scatter(axes[1], coarse_pb, coarse.labels)
    axes[1].set_title(f"PB after training, sampling {coarse.dt:.1f} s")
    report.figure(fig, f"{optimizer}_generalisation_speed")


# ---------------------------------------------------------------------------- report
def _sweep_table(rows: list[dict[str, Any]]) -> list[str]:
    met = sum(all(r["goals"].values()) for r in rows)
    body = [
        [
            r["seed"],
            f"{r['colour']['unit']} / {r['colour']['score']:.2f}",
            f"{r['movement']['unit']} / {r['movement']['score']:.2f}",
            _unit_score(r["within"], "colour"),
            _unit_score(r["within"], "movement"),
            f"{r['recognition_accuracy']:.2f}",
            f"{r['worst_prediction_cell']:.2e}",
            all(r["goals"].values()),
        ]
        for r in rows
    ]
    header = [
        "model seed",
        "colour unit / score",
        "movement unit / score",
        "colour within movement",
        "movement within colour",
        "recognition",
        "worst prediction cell",
        "all goals",
    ]
    return [
        "## Robustness over model seeds (Adam, items 1-3)",
        "",
        md_table(header, body),
        "",
        f"All goals met for {met} of {len(rows)} seeds.",
        "",
    ]


def _comparison(sim: dict[str, Any], analytic: dict[str, Any]) -> list[str]:
    """Simulated-robot numbers next to the analytic ones (Adam, same settings)."""

    def row(name: str, R: dict[str, Any]) -> list[str]:
        worst = max(max(v) for v in R["prediction_error"].values())
        return [
            name,
            _unit_score(R["pb_separation"], "colour"),
            _unit_score(R["pb_separation"], "movement"),
            f"{R['recognition_accuracy']:.2f}",
            f"{worst:.2e}",
            f"{R['training']['final_loss']:.3g}",
        ]

    header = [
        "data",
        "colour unit / score",
        "movement unit / score",
        "recognition",
        "worst prediction cell",
        "final C",
    ]
    return [
        "## Simulated robot vs analytic camera model (Adam)",
        "",
        md_table(header, [row("sim (rendered + OpenCV)", sim), row("analytic", analytic)]),
        "",
    ]


def _unit_score(sep: dict[str, Any], prop: str) -> str:
    return f"{sep[prop]['unit']} / {sep[prop]['score']:.2f}"


def _markdown(payload: dict[str, Any], report: Report) -> str:
    meta = payload["meta"]
    lines = [
        "# Reproducing the HP-RNNPB paper",
        "",
        f"Source: **{meta['source']}**; {meta['train_sequences']} training sequences of "
        f"{meta['train_steps']} steps (sampling {meta['train_dt']:.1f} s, resampled from the "
        f"paper's 0.2 s timing); {meta['mode']} run; {meta['date']}.",
        "",
    ]
    for opt, R in payload["runs"].items():
        sep = R["pb_separation"]
        lines += [
            f"## Optimizer: {opt}",
            "",
            f"Training: {R['training']['epochs']} epochs, "
            f"final C = {R['training']['final_loss']:.4g} (lowest "
            f"{R['training']['lowest_loss']:.4g}), {R['training']['seconds']:.1f} s"
            + (
                " (the cost diverged; the lowest-cost epoch is kept)."
                if R["training"]["diverged"]
                else "."
            ),
            "",
            "### 1. Learning: PB self-organisation",
            "",
            f"![PB]({report.name}_{opt}_pb.png) ![loss]({report.name}_{opt}_loss.png)",
            "",
            md_table(
                [
                    "property",
                    "best unit",
                    "score",
                    "score pb_d",
                    "score pb_v",
                    "within the other property: unit / score",
                ],
                [
                    [
                        p,
                        sep[p]["unit"],
                        f"{sep[p]['score']:.2f}",
                        f"{sep[p]['scores']['pb_d']:.2f}",
                        f"{sep[p]['scores']['pb_v']:.2f}",
                        _unit_score(R["pb_separation_within"], p),
                    ]
                    for p in ("colour", "movement")
                ],
            ),
            "",
            "score = |mean_A - mean_B| / largest within-class std along the unit (the issue's "
            "goal); the last column scores each property within every value of the other "
            "(the worst one, 0 unless the unit orders the classes alike in all of them).",
            "",
            "### 2. Recognition",
            "",
            f"Nearest-centroid accuracy: **{R['recognition_accuracy']:.2f}**",
            "",
            f"![recognition]({report.name}_{opt}_recognition.png)",
            "",
            "### 3. Prediction (closed loop from the recognised PB and the first step)",
            "",
            f"![prediction]({report.name}_{opt}_prediction.png)",
            "",
            md_table(
                ["MSE", "unit 1", "unit 2", "unit 3", "unit 4", "paper (units 1-4)"],
                [
                    [c]
                    + [f"{v:.2e}" for v in R["prediction_error"][c]]
                    + [", ".join(f"{v:.2e}" for v in P.PREDICTION_ERROR[c])]
                    for c in CLASSES
                ],
            ),
            "",
        ]
        g = R["generalisation"]
        lines += [
            "### 4. Generalisation: circles",
            "",
            f"![generalisation]({report.name}_{opt}_generalisation_speed.png)",
            "",
            md_table(
                [
                    "circle",
                    "PB",
                    "signs as square",
                    "signs as cosine",
                    "movement coord.",
                    "nearest class",
                ],
                [
                    [
                        r["label"],
                        np.round(r["pb"], 3).tolist(),
                        r["signs_match"]["square"],
                        r["signs_match"]["cosine"],
                        f"{r['movement_coordinate']:.2f}",
                        r["nearest_class"],
                    ]
                    for r in g["circles"]
                ],
            ),
            "",
            "Signs relative to the centre of the trained PB; movement coordinate: 0 at the "
            "cosine centroid of the same colour, 1 at the square one. Circles closer to "
            f"square: {g['closer_to_square']:.2f} (the paper: circle PB signs resemble "
            "square's).",
            "",
        ]
        c = R["coarse_sampling"]
        lines += [
            f"### 5. Coarse sampling ({c['dt']:.1f} s, {c['steps']} steps)",
            "",
            md_table(
                [
                    "",
                    "mean abs PB^d",
                    "mean abs PB^v",
                    "colour unit / score",
                    "movement unit / score",
                ],
                [
                    [
                        "main",
                        *[f"{v:.3f}" for v in c["mean_abs_pb_main"]],
                        f"{sep['colour']['unit']} / {sep['colour']['score']:.2f}",
                        f"{sep['movement']['unit']} / {sep['movement']['score']:.2f}",
                    ],
                    [
                        "coarse",
                        *[f"{v:.3f}" for v in c["mean_abs_pb"]],
                        _unit_score(c["pb_separation"], "colour"),
                        _unit_score(c["pb_separation"], "movement"),
                    ],
                ],
            ),
            "",
        ]
        lines += [
            "### Goals",
            "",
            md_table(["goal", "met"], [[k, v] for k, v in R["goals"].items()]),
            "",
        ]
    if "seed_sweep" in payload:
        lines += _sweep_table(payload["seed_sweep"])
    if "analytic_comparison" in payload:
        lines += _comparison(payload["runs"]["adam"], payload["analytic_comparison"]["adam"])
    lines += ["## Settings", "", "```", str(meta["settings"]), "```", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.reproduce_paper", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="Adam only, under 2 minutes")
    parser.add_argument("--source", choices=("analytic", "sim"), default="analytic")
    parser.add_argument(
        "--optimizer",
        choices=("adam", "paper", "both"),
        default=None,
        help="default: adam with --quick, both otherwise",
    )
    parser.add_argument("--out", default="reports")
    parser.add_argument("--seed", type=int, default=None, help="model seed (default 2)")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--paper-seconds", type=float, default=None, help="time cap of 'paper'")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument(
        "--seeds", type=int, default=5, help="full run: Adam model seeds 0..N-1 for robustness"
    )
    parser.add_argument("--per-class", type=int, default=None, help="training sequences per class")
    parser.add_argument(
        "--sim-vision",
        choices=("render", "analytic"),
        default="render",
        help="vision of the simulator's recorder (render = camera + OpenCV)",
    )
    parser.add_argument(
        "--no-compare", action="store_true", help="with --source sim: skip the analytic run"
    )
    args = parser.parse_args(argv)

    torch.set_num_threads(1)  # tiny matrices: one thread is fastest here (see DESIGN.md)
    s = Settings()
    overrides = {}
    if args.seed is not None:
        overrides["model_seed"] = args.seed
    if args.epochs is not None:
        overrides["epochs"] = args.epochs
    if args.per_class is not None:
        overrides["per_class"] = args.per_class
    if args.paper_seconds is not None:
        overrides["paper_max_seconds"] = args.paper_seconds
    s = dataclasses.replace(s, **overrides)
    choice = args.optimizer or ("adam" if args.quick else "both")
    optimizers = ["adam", "paper"] if choice == "both" else [choice]

    t0 = time.perf_counter()
    sets = experiment_data(args.source, s, quiet=args.quiet, sim_vision=args.sim_vision)
    data_seconds = time.perf_counter() - t0
    report = Report("reproduce_paper", args.out)
    runs = {opt: run_one(opt, *sets.splits(), s, report, args.quiet) for opt in optimizers}
    payload: dict[str, Any] = {
        "meta": {
            **machine_meta(),
            "source": args.source,
            "sim_vision": args.sim_vision if args.source == "sim" else None,
            "mode": "quick" if args.quick else "full",
            "settings": s.__dict__,
            "train_sequences": len(sets.train),
            "train_steps": int(sets.train.lengths[0]),
            "train_dt": sets.train.dt,
            "recorded_dt": sets.recorded_dt,
            "recorded_steps": sets.recorded_steps,
            "data_seconds": data_seconds,
            "paper_prediction_error": P.PREDICTION_ERROR,
        },
        "runs": runs,
    }
    if not args.quick and args.seeds > 0:
        sweep = seed_sweep(
            range(args.seeds), sets.train, sets.test, s, args.quiet, runs.get("adam")
        )
        payload["seed_sweep"] = sweep
        payload["seed_sweep_summary"] = {
            "seeds": len(sweep),
            "all_goals_met": sum(all(r["goals"].values()) for r in sweep),
            "per_goal_met": {g: sum(r["goals"][g] for r in sweep) for g in sweep[0]["goals"]},
        }
    if args.source == "sim" and not args.no_compare:
        analytic = experiment_data("analytic", s, quiet=True)
        payload["analytic_comparison"] = {
            "adam": run_one("adam", *analytic.splits(), s, None, args.quiet)
        }
    report.write_json(payload)
    md = report.write_markdown(_markdown(payload, report))
    for opt, R in runs.items():
        print(
            f"[{opt}] separation colour {_unit_score(R['pb_separation'], 'colour')}, "
            f"movement {_unit_score(R['pb_separation'], 'movement')}"
        )
        print(
            f"[{opt}] recognition accuracy {R['recognition_accuracy']:.2f}; worst prediction cell "
            f"{max(max(v) for v in R['prediction_error'].values()):.2e}; goals {R['goals']}"
        )
    for name, R in payload.get("analytic_comparison", {}).items():
        print(
            f"[analytic {name}] separation colour {_unit_score(R['pb_separation'], 'colour')}, "
            f"movement {_unit_score(R['pb_separation'], 'movement')}; recognition "
            f"{R['recognition_accuracy']:.2f}"
        )
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Training seeds: how much of the occlusion benchmark's comparison is the seed a network was
trained from.

    python -m benchmarks.model_seeds [--quick] [--seeds 1-5] [--episodes N]
                                     [--timings paper smooth] [--family-models]
                                     [--ensembles [K ...]] [--out reports/]

``benchmarks.occlusion`` compares one file of each network: the HP-RNNPB the wrapper loads by
default and the Elman and GRU files trained on its data. Each is one draw from its training
seed. Here every network is trained again from each seed of ``--seeds`` with the shipped
forward model's own recipe (the network, fit settings and data its checkpoint records), by
:func:`~nao_observe_env.training.pretrain.pretrain` with ``baselines=True``: the three
networks on the same recordings with the same settings, the recordings made once per timing.
Each HP-RNNPB gets the shipped model's recognition record (``set_recognition``). Every
network is then scored as ``benchmarks.occlusion`` scores it, on its test episodes (seeds
10000 + i, head still, analytic vision): ``hprnnpb``, ``elman``, ``gru`` and the weighed
``elman_hold`` and ``gru_hold``; the shipped files beside them.

- By default the recipe is the paper-data models' (``forward_<timing>.pt``), scored on the
  paper's movements (``--episodes`` default 10).
- ``--family-models``: the family models' (``forward_family_<timing>.pt``, trained on the
  members of a movement family, with the family's recordings), scored on the occlusion
  benchmark's held-out movements, which no network was trained on (its novel part:
  ``benchmarks.common.movements.held_out_movements``; ``--episodes`` default 4, of which
  the novel part scores the first 2).

``--ensembles K ...`` (default: every seed) scores as well, for each K, the ensemble of the
first K seeds' networks of every method, side by side on the same stream with their
predictions averaged: the HP-RNNPBs through one
:class:`~hprnnpb.inference.ensemble.EnsembleRecognizer`, as the env wrapper runs several
forward models, and each baseline as the mean of its networks
(:class:`~benchmarks.common.trackers.MeanTracker`). Both get the same members' count, so an
ensemble of ours meets an ensemble of theirs.

Nothing is chosen here. The report gives each seed's hidden and one-step visible RMSE, their
mean and standard deviation, and how often an HP-RNNPB seed beats a GRU seed (every pair, the
better of ``gru`` and ``gru_hold`` for each GRU seed, as the occlusion goals compare).

Writes ``model_seeds.json``, ``model_seeds.md`` and ``model_seeds_<timing>.png``.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.fill_in import (
    EPISODE_LOOPS,
    EPISODE_SEEDS,
    FIRST_SEED,
    Scores,
    draw_episode,
    rmse,
    score,
)
from benchmarks.common.grids import parse_seeds
from benchmarks.common.models import Recipe, model_paths
from benchmarks.common.movements import NOVEL_EPISODE_SEEDS, held_out_movements
from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.common.streams import Stream, record_stream
from benchmarks.common.trackers import ensemble_trackers
from hpcommon.options import argument_type, command_parser, int_type
from hpcommon.progress import progress_bar
from hprnnpb import load, read_metadata
from hprnnpb.baselines.files import load_predictor
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.training.pretrain import data_path

__all__ = ["METHODS", "main", "markdown", "run", "run_timing", "superiority"]

#: The networks scored for every seed, in report order.
METHODS: tuple[str, ...] = ("hprnnpb", "elman", "gru", "elman_hold", "gru_hold")


def _scores(
    members: Sequence[dict[str, Path]], streams: list[Stream], dt: float
) -> dict[str, Scores]:
    """The squared errors of every learned method over every stream: of one set of files, as
    :mod:`benchmarks.occlusion` runs them, or the ensemble of several (each method the mean
    of its networks; :func:`ensemble_trackers`, which gives one set's own numbers)."""

    def models(paths: dict[str, Path]) -> dict[str, Any]:
        return {"hprnnpb": load(paths["hprnnpb"])} | {
            kind: load_predictor(paths[kind]) for kind in ("elman", "gru")
        }

    loaded = [models(paths) for paths in members]
    trackers = ensemble_trackers(loaded)
    found = {name: Scores.empty() for name in trackers}
    for stream in streams:
        for name, tracker in trackers.items():
            score(tracker, stream, dt, found[name])
    return found


def _rmse(scores: dict[str, Scores]) -> dict[str, dict[str, float]]:
    """Hidden and one-step visible RMSE (px) of each method."""
    return {
        name: {"hidden_px": rmse(sc.hidden), "visible_px": rmse(sc.visible)}
        for name, sc in scores.items()
    }


def _streams(
    timing: str, n_episodes: int, primitives: Sequence[str] | None = None
) -> tuple[list[Stream], float]:
    """The occlusion benchmark's head-still test episodes of ``timing`` (seeds from 10000),
    every primitive (the env's, or ``primitives``) x colour, recorded once."""
    extra = {} if primitives is None else {"primitives": tuple(primitives)}
    env = NaoObserveEnv(vision="analytic", timing=timing, loops=EPISODE_LOOPS[timing], **extra)
    streams = []
    try:
        for i in range(n_episodes):
            for prim in env.primitives:
                for colour in env.colours:
                    options = draw_episode(env, FIRST_SEED + i, prim, colour)
                    stream = record_stream(env, FIRST_SEED + i, options, None)
                    streams.append(stream)
        return streams, env.dt
    finally:
        env.close()


def superiority(ours: Sequence[float], theirs: Sequence[float]) -> float:
    """The share of pairs (our seed, their seed) in which ours has the lower error (ties
    count half): the probability that a seed of ours beats a seed of theirs."""
    a, b = np.asarray(ours, float)[:, None], np.asarray(theirs, float)[None, :]
    return float(((a < b) + 0.5 * (a == b)).mean())


def run_timing(
    timing: str,
    seeds: Sequence[int],
    n_episodes: int,
    work: Path,
    *,
    quick: bool = False,
    family: bool = False,
    ensembles: Sequence[int] = (),
) -> dict[str, Any]:
    """Train every network from each seed with the shipped recipe of ``timing`` and score it:
    the paper-data models' recipe on the paper's movements, or with ``family`` the family
    models' recipe on the held-out movements. Each size k of ``ensembles`` scores too the
    ensemble of the first k seeds' networks of every method (:func:`ensemble_trackers`)."""
    _check_ensembles(ensembles, seeds)
    paths = model_paths(timing, family=family)
    shipped = paths["hprnnpb"]
    meta = read_metadata(shipped)
    recipe = Recipe.of(meta)
    movements: list[str] | None = None  # None: the env's own, the paper's movements
    if family:
        if recipe.family is None:
            raise ValueError(f"{shipped} records no movement family")
        movements = held_out_movements(recipe.family.name)
    if quick:  # fewer recordings, and the exact projection instead of the rendered camera
        recipe = recipe.quick()
        if movements is not None:
            movements = movements[:2]
    streams, dt = _streams(timing, n_episodes, movements)
    per_seed: dict[str, dict[str, list[float]]] = {"hidden_px": {}, "visible_px": {}}
    seconds: list[float] = []
    recordings: Path | None = None
    trained_on: dict[str, Any] = {}
    trained: list[dict[str, Path]] = []
    for seed in progress_bar(list(seeds), desc=f"seeds[{timing}]"):
        out = work / timing / f"seed{seed}" / f"forward_{timing}.pt"
        result = recipe.train(
            out, seed, recordings=recordings, baselines=True, command="benchmarks.model_seeds"
        )
        if recordings is None:  # the first seed's: the same recordings for every seed
            trained_on = read_metadata(out)["data"]
        recordings = data_path(out)
        assert result.fit_result is not None
        seconds.append(result.fit_result.seconds)
        trained.append({"hprnnpb": out, **result.baselines})  # what pretrain wrote
        for key, value in _rmse(_scores(trained[-1:], streams, dt)).items():
            for metric in per_seed:
                per_seed[metric].setdefault(key, []).append(value[metric])
    ensembled: dict[str, dict[str, Any]] = {}
    for k in progress_bar(list(ensembles), desc=f"ensembles[{timing}]"):
        found = _rmse(_scores(trained[:k], streams, dt))
        ensembled[str(k)] = {"seeds": list(seeds[:k])} | {
            metric: {m: v[metric] for m, v in found.items()} for metric in per_seed
        }
    # the shipped files, once: on the episodes benchmarks.occlusion scores (the first
    # EPISODE_SEEDS seeds, or NOVEL_EPISODE_SEEDS in its novel part), then on the rest
    own = NOVEL_EPISODE_SEEDS if movements is not None else EPISODE_SEEDS
    split = len(streams) // n_episodes * min(own, n_episodes)
    first, rest = _scores([paths], streams[:split], dt), _scores([paths], streams[split:], dt)
    every = {
        m: Scores(first[m].hidden + rest[m].hidden, first[m].visible + rest[m].visible, {}, {})
        for m in first
    }
    hidden = per_seed["hidden_px"]

    def better(kind: str) -> list[float]:  # the better of the plain and the weighed network
        return [min(a, b) for a, b in zip(hidden[kind], hidden[f"{kind}_hold"], strict=True)]

    return {
        "forward_model": shipped.name,
        "movements": movements,
        "occlusion_episode_seeds": [FIRST_SEED, FIRST_SEED + min(own, n_episodes) - 1],
        "command": recipe.command,
        "network": recipe.network,
        "recognition": recipe.recognition,
        "epochs": recipe.config.epochs,
        "data": trained_on,
        "episodes": len(streams),
        "per_seed": per_seed,
        "mean": {m: {k: float(np.mean(v)) for k, v in d.items()} for m, d in per_seed.items()},
        "sd": {
            m: {k: float(np.std(v, ddof=1)) if len(v) > 1 else 0.0 for k, v in d.items()}
            for m, d in per_seed.items()
        },
        "shipped": _rmse(every),
        "shipped_occlusion_episodes": _rmse(first),
        "hprnnpb_train_seconds": seconds,
        "p_hprnnpb_beats_gru": superiority(hidden["hprnnpb"], better("gru")),
        "p_hprnnpb_beats_elman": superiority(hidden["hprnnpb"], better("elman")),
        "hprnnpb_over_gru": float(np.mean(hidden["hprnnpb"]) / np.mean(better("gru"))),
        "ensembles": ensembled,
        "hprnnpb_ensemble_over_gru": {
            k: E["hidden_px"]["hprnnpb"] / min(E["hidden_px"]["gru"], E["hidden_px"]["gru_hold"])
            for k, E in ensembled.items()
        },
    }


def _check_ensembles(ensembles: Sequence[int], seeds: Sequence[int]) -> None:
    """Refuse an ensemble size that is not 1 to the number of training seeds."""
    bad = [k for k in ensembles if not 1 <= k <= len(seeds)]
    if bad:
        raise ValueError(f"ensemble sizes must be 1 to the {len(seeds)} training seeds, got {bad}")


def run(
    seeds: Sequence[int],
    n_episodes: int,
    timings: Sequence[str],
    *,
    quick: bool = False,
    family: bool = False,
    ensembles: Sequence[int] = (),
) -> dict[str, Any]:
    """The payload of model_seeds.json: :func:`run_timing` for each timing (each checks
    ``ensembles`` before it trains anything)."""
    with tempfile.TemporaryDirectory(prefix="model_seeds_") as work:
        found = {
            t: run_timing(
                t, seeds, n_episodes, Path(work), quick=quick, family=family, ensembles=ensembles
            )
            for t in timings
        }
    return {
        "meta": machine_meta(),
        "quick": quick,
        "family_models": family,
        "seeds": list(seeds),
        "ensembles": list(ensembles),
        "episode_seeds": [FIRST_SEED, FIRST_SEED + n_episodes - 1],
        "timings": found,
    }


def _figure(report: Report, timing: str, T: dict[str, Any], seeds: Sequence[int]) -> str:
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for i, method in enumerate(METHODS):
        values = T["per_seed"]["hidden_px"][method]
        x = i + np.linspace(-0.15, 0.15, len(values)) if len(values) > 1 else [i]
        ax.scatter(
            x, values, s=22, color="C0", zorder=3, label="a training seed" if i == 0 else None
        )
        ax.hlines(np.mean(values), i - 0.3, i + 0.3, color="C0", lw=2)
        ax.scatter(
            [i],
            [T["shipped"][method]["hidden_px"]],
            marker="*",
            s=120,
            color="C3",
            zorder=4,
            label="the shipped file" if i == 0 else None,
        )
        if T.get("ensembles"):
            k, E = list(T["ensembles"].items())[-1]
            ax.scatter(
                [i + 0.3],
                [E["hidden_px"][method]],
                marker="D",
                s=40,
                color="C2",
                zorder=4,
                label=f"the ensemble of {k} seeds" if i == 0 else None,
            )
    ax.set_xticks(range(len(METHODS)), METHODS)
    ax.set_ylabel("hidden RMSE (px)")
    ax.set_title(f"{timing} timing: {len(seeds)} training seeds, {T['episodes']} episodes")
    ax.legend(fontsize=8)
    return report.figure(fig, timing)


def _ensemble_text(T: dict[str, Any]) -> list[str]:
    """The ensembles' table of one timing, and how the HP-RNNPB's compares with the GRU's."""
    ensembles = T.get("ensembles") or {}
    if not ensembles:
        return []
    sizes = list(ensembles)
    rows = []
    for m in METHODS:
        alone = T["per_seed"]["hidden_px"][m]
        cells = []
        for k in sizes:
            h = ensembles[k]["hidden_px"][m]
            mean_alone = float(np.mean(alone[: int(k)]))
            cells.append(
                f"{h:.2f} ({ensembles[k]['visible_px'][m]:.2f}; {h / mean_alone - 1:+.0%})"
            )
        rows.append([m, *cells])
    largest = sizes[-1]
    ratio = T["hprnnpb_ensemble_over_gru"][largest]
    return [
        "",
        "Ensembles: each method's networks of the first k seeds, run side by side on the same "
        "stream and their predictions averaged (the HP-RNNPB's through `EnsembleRecognizer`, "
        "as `ForwardModelObservation(model=[...])` runs them; each baseline's as the mean of "
        "its networks). Hidden px (one-step visible px; the change against the mean of the "
        "same seeds alone):",
        "",
        md_table(["method", *[f"{k} seeds" for k in sizes]], rows),
        "",
        f"The HP-RNNPB ensemble of {largest} is {ratio:.2f}x the better GRU ensemble of "
        f"{largest} (`gru` or `gru_hold`).",
    ]


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of model_seeds.md."""
    seeds = payload["seeds"]
    first, last = payload["episode_seeds"]
    family = payload.get("family_models", False)
    own_first, own_last = next(iter(payload["timings"].values()))["occlusion_episode_seeds"]
    occ = f"shipped, seeds {own_first}-{own_last}"
    if family:
        movements = next(iter(payload["timings"].values()))["movements"]
        what = (
            "the family models' recipe (`nao-observe pretrain --family`) and data, and scored "
            "on the occlusion benchmark's held-out movements ("
            + ", ".join(f"`{m}`" for m in movements)
            + f"; none is in any network's training data), test episodes of seeds {first}-"
            f"{last} (head still, analytic vision; the novel part of `occlusion.md` scores "
            f"seeds {own_first}-{own_last} of them)"
        )
    else:
        what = (
            "the shipped forward model's recipe and data, and scored on the occlusion "
            f"benchmark's test episodes of seeds {first}-{last} (the paper's movements, head "
            f"still, analytic vision; `occlusion.md` scores seeds {own_first}-{own_last} of "
            "them)"
        )
    lines = [
        "# Training seeds: the occlusion comparison, seed by seed"
        + (" (the family models, held-out movements)" if family else ""),
        "",
        f"`python -m benchmarks.model_seeds{' --family-models' if family else ''}` "
        f"({payload['meta']['date']}"
        + (", **quick run**" if payload["quick"] else "")
        + "): every network retrained from seeds "
        + ", ".join(map(str, seeds))
        + f" with {what}. "
        "Hidden RMSE in px at 160x120, one-step visible RMSE in brackets. *mean ± sd*: over "
        "the seeds; *shipped*: the files `benchmarks.occlusion` compares, on these episodes "
        "and on its own. Nothing is chosen on these episodes.",
    ]
    for timing, T in payload["timings"].items():
        header = ["method", *[f"seed {s}" for s in seeds], "mean ± sd", "shipped", occ]
        rows = []
        for m in METHODS:
            h, v = T["per_seed"]["hidden_px"][m], T["per_seed"]["visible_px"][m]
            rows.append(
                [
                    m,
                    *[f"{a:.2f} ({b:.2f})" for a, b in zip(h, v, strict=True)],
                    f"{T['mean']['hidden_px'][m]:.2f} ± {T['sd']['hidden_px'][m]:.2f}",
                    f"{T['shipped'][m]['hidden_px']:.2f} ({T['shipped'][m]['visible_px']:.2f})",
                    f"{T['shipped_occlusion_episodes'][m]['hidden_px']:.2f}",
                ]
            )
        ensemble_lines = _ensemble_text(T)
        secs = T["hprnnpb_train_seconds"]
        recognition = ", ".join(f"{k} {v:g}" for k, v in (T["recognition"] or {}).items())
        lines += [
            "",
            f"## {timing} timing ({T['episodes']} episodes)",
            "",
            f"Recipe: `{T['forward_model']}`'s (`{T['command']}`), {T['epochs']} epochs; "
            f"recognition: {recognition or 'the defaults'}; the HP-RNNPB trained in "
            f"{np.mean(secs):.0f} s a seed.",
            "",
            md_table(header, rows),
            "",
            f"An HP-RNNPB seed beats a GRU seed (the better of `gru` and `gru_hold`) in "
            f"**{T['p_hprnnpb_beats_gru']:.0%}** of the {len(seeds) ** 2} pairs, and an Elman "
            f"seed in {T['p_hprnnpb_beats_elman']:.0%}. The HP-RNNPB's mean is "
            f"{T['hprnnpb_over_gru']:.2f}x the GRU's"
            + (" (the held-out goal asks for at most 0.8x)." if family else "."),
            *ensemble_lines,
            "",
            f"![{timing}]({figs[timing]})",
        ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.model_seeds", __doc__)
    parser.add_argument("--quick", action="store_true", help="short training, one episode seed")
    parser.add_argument(
        "--seeds", type=argument_type(parse_seeds), default="1-5", help="training seeds"
    )
    parser.add_argument(
        "--episodes",
        type=int_type(1),
        default=None,
        help="episode seeds (default: 10, with --family-models 4; quick: 1)",
    )
    parser.add_argument(
        "--family-models",
        action="store_true",
        help="the family models' recipe (forward_family_<timing>.pt), scored on the held-out "
        "movements",
    )
    parser.add_argument(
        "--timings", nargs="+", choices=("paper", "smooth"), default=["paper", "smooth"]
    )
    parser.add_argument(
        "--ensembles",
        type=int_type(1),
        nargs="*",
        default=None,
        metavar="K",
        help="also score the ensemble of the first K seeds' networks of every method, for each "
        "K given (default: every seed, where there are several; none: no ensembles)",
    )
    parser.add_argument("--out", default="reports", help="output folder")
    args: argparse.Namespace = parser.parse_args(argv)
    episodes = args.episodes or (1 if args.quick else 4 if args.family_models else 10)
    ensembles = args.ensembles
    if ensembles is None:
        ensembles = [len(args.seeds)] if len(args.seeds) > 1 else []
    try:
        _check_ensembles(ensembles, args.seeds)
    except ValueError as err:
        parser.error(f"--ensembles: {err}")
    torch.set_num_threads(1)
    payload = run(
        args.seeds,
        episodes,
        args.timings,
        quick=args.quick,
        family=args.family_models,
        ensembles=ensembles,
    )
    report = Report("model_seeds", args.out)
    figs = {t: _figure(report, t, T, args.seeds) for t, T in payload["timings"].items()}
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

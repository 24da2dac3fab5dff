"""An ensemble of forward models: a tracking id's forward model trained again from several
seeds, with the networks' predictions averaged.

    python -m benchmarks.ensemble [--quick] [--env-id NaoObserveTrackingLong-v0]
                                  [--seeds 1 3 4] [--episodes 40] [--out reports/]

On a movement it never saw, each network fills in wrong in its own way
(:mod:`hprnnpb.inference.ensemble`). This benchmark measures what the mean of several networks
(:class:`~hprnnpb.inference.ensemble.EnsembleRecognizer`, the env wrapper's
``model=[...]``) buys there, and what it costs. **Development data only**: nothing may be
chosen on the test episodes, and nothing here is.

1. **The members.** The id's default forward model (its shipped file), and the same recipe
   trained again from each of ``--seeds`` (:class:`benchmarks.common.models.Recipe`: the
   network, fit settings, data and recognition its checkpoint records; the same recordings,
   only the fit seed differs). A seed equal to the shipped model's own is refused.
2. **In the env** (``--env-id``, development seeds from 20100): ``p_forward`` (the
   proportional controller on the forward model's prediction) with each model alone, and
   with the ensembles of the first k models, the shipped one first (k = 2 .. K).
3. **The cost**: the recogniser's step, median ms over a stream of the first member's
   training recordings with the ball hidden for a third of it, for every ensemble size, in
   the same run.

Writes ``ensemble.json``, ``ensemble.md`` and ``ensemble_sizes.png``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.episodes import DEV_FIRST_SEED, metrics, run_episode
from benchmarks.common.models import Recipe
from benchmarks.common.report import Report, machine_meta, md_table, plt
from hpcommon.options import command_parser, int_type
from hpcommon.progress import progress_bar
from hprnnpb import load, read_metadata
from hprnnpb.inference.ensemble import recognizer_of
from hprnnpb.inference.online import OnlineRecognizer
from nao_observe_env.policies.tracking import LONG_ENV_ID, TRACKING_IDS, make_tracking_env
from nao_observe_env.policies.tracking import load_policy as load_tracking_policy
from nao_observe_env.training.pretrain import data_path, env_settings
from nao_observe_env.wrappers.pretrained import find_forward_model

__all__ = ["main", "markdown", "run", "step_ms", "tracked", "train_members"]

#: The metrics the report shows, with their headers.
SHOWN: dict[str, str] = {
    "hidden_deg": "hidden (deg)",
    "hidden_end_deg": "hidden, last step (deg)",
    "visible_px": "visible (px)",
    "anticipation": "anticipation",
}
#: ``--quick``: a family model's training members cut to this.
QUICK_MOVEMENTS = 6
#: Rows of the timing stream, and every how many rows a hidden stretch of a third starts.
_STREAM_ROWS, _HIDDEN_EVERY = 600, 30


def train_members(
    shipped: Path, seeds: Sequence[int], work: Path, *, quick: bool = False
) -> tuple[list[Path], list[float]]:
    """The shipped model's recipe trained from each seed (:meth:`Recipe.train`, on the same
    recordings): the files and their training seconds. ``quick``: :meth:`Recipe.quick`, with
    :data:`QUICK_MOVEMENTS` family members.

    :raises ValueError: for a seed that is the shipped model's own, or one given twice.
    """
    recipe = Recipe.of(read_metadata(shipped))
    own = recipe.config.seed
    if own in seeds:
        raise ValueError(f"seed {own} is the one {shipped.name} was trained from; give others")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must differ, got {list(seeds)}")
    if quick:
        recipe = recipe.quick(movements=QUICK_MOVEMENTS)
    files: list[Path] = []
    seconds: list[float] = []
    recordings: Path | None = None
    for seed in progress_bar(list(seeds), desc="members"):
        out = work / f"seed{seed}" / shipped.name
        result = recipe.train(out, seed, recordings=recordings, command="benchmarks.ensemble")
        assert result.fit_result is not None
        recordings = data_path(out)
        files.append(out)
        seconds.append(result.fit_result.seconds)
    return files, seconds


def tracked(env_id: str, models: Sequence[Path], episodes: int) -> dict[str, float]:
    """``p_forward``'s metrics (:func:`benchmarks.common.episodes.metrics`) on ``episodes``
    development episodes of ``env_id``, with one model or an ensemble of several."""
    policy = load_tracking_policy("p_forward", env_id)
    env = make_tracking_env("p_forward", env_id, forward_model=list(models), recognition={})
    try:
        return metrics([run_episode(policy, env, DEV_FIRST_SEED + i) for i in range(episodes)])
    finally:
        env.close()


def step_ms(models: Sequence[Path], recordings: Path) -> float:
    """The median ms of one step of the recogniser of ``models`` (an ensemble for more than
    one) over :data:`_STREAM_ROWS` rows of ``recordings`` (a pretraining data file), hidden
    for a third of every :data:`_HIDDEN_EVERY` rows."""
    with np.load(recordings, allow_pickle=False) as data:
        rows = np.asarray(data["sequences"][:_STREAM_ROWS], dtype=np.float64)
    rec = recognizer_of([OnlineRecognizer.from_checkpoint(load(path)) for path in models])
    times = []
    for t, row in enumerate(rows):
        seen = t % _HIDDEN_EVERY < 2 * _HIDDEN_EVERY // 3
        start = time.perf_counter()
        rec.step(row if seen else None)
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times[_HIDDEN_EVERY:]))


def run(
    env_id: str = LONG_ENV_ID,
    seeds: Sequence[int] = (1, 3, 4),
    *,
    episodes: int = 40,
    quick: bool = False,
) -> dict[str, Any]:
    """The three parts of the module's docstring."""
    shipped = find_forward_model(env_settings(env_id))
    meta = read_metadata(shipped)
    with tempfile.TemporaryDirectory(prefix="ensemble-") as work:
        trained, seconds = train_members(shipped, seeds, Path(work), quick=quick)
        models = [shipped, *trained]
        own = [meta["fit"]["seed"], *seeds]
        single = [
            {"model": path.name, "seed": seed, **tracked(env_id, [path], episodes)}
            for seed, path in zip(progress_bar(own, desc="alone"), models, strict=True)
        ]
        sizes = list(range(2, len(models) + 1))
        together = [
            {"size": k, **tracked(env_id, models[:k], episodes)}
            for k in progress_bar(sizes, desc="ensembles")
        ]
        recordings = data_path(trained[0])
        cost = {str(k): step_ms(models[:k], recordings) for k in range(1, len(models) + 1)}
    return {
        "meta": machine_meta(),
        "env_id": env_id,
        "model": shipped.name,
        "command": meta.get("command"),
        "model_seed": meta["fit"]["seed"],
        "seeds": list(seeds),
        "quick": quick,
        "first_seed": DEV_FIRST_SEED,
        "episodes": episodes,
        "train_seconds": seconds,
        "single": single,
        "ensemble": together,
        "step_ms": cost,
    }


def _figure(report: Report, payload: dict[str, Any]) -> str:
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    single = [m["hidden_deg"] for m in payload["single"]]
    sizes = [1] + [m["size"] for m in payload["ensemble"]]
    a.scatter(np.ones(len(single)), single, color="grey", label="each model alone")
    a.plot(
        sizes,
        [single[0]] + [m["hidden_deg"] for m in payload["ensemble"]],
        "o-",
        label="ensemble of the first k",
    )
    a.axhline(float(np.mean(single)), color="grey", ls=":", label="mean alone")
    a.set_xticks(sizes)
    a.set_xlabel("networks (k)")
    a.set_ylabel("hidden error (deg)")
    a.set_title(f"{payload['env_id']}, {payload['episodes']} dev episodes", fontsize=9)
    a.legend(fontsize=8)
    ks = sorted(payload["step_ms"], key=int)
    b.plot([int(k) for k in ks], [payload["step_ms"][k] for k in ks], "o-")
    b.set_xticks([int(k) for k in ks])
    b.set_xlabel("networks (k)")
    b.set_ylabel("recogniser step, median ms")
    b.set_ylim(bottom=0)
    return report.figure(fig, "sizes")


def markdown(payload: dict[str, Any], fig: str) -> str:
    """The report's text."""
    first, n = payload["first_seed"], payload["episodes"]
    single = payload["single"]
    names = [f"`{single[0]['model']}` (shipped, seed {single[0]['seed']})"] + [
        f"its recipe, seed {m['seed']}" for m in single[1:]
    ]
    rows = [[name] + [f"{m[k]:.2f}" for k in SHOWN] for name, m in zip(names, single, strict=True)]
    rows.append(
        ["mean of the models alone"] + [f"{np.mean([m[k] for m in single]):.2f}" for k in SHOWN]
    )
    rows += [
        [f"ensemble of the first {m['size']}"] + [f"{m[k]:.2f}" for k in SHOWN]
        for m in payload["ensemble"]
    ]
    base = payload["step_ms"]["1"]
    cost = [[k, f"{v:.3f}", f"{v / base:.2f}x"] for k, v in payload["step_ms"].items()]
    return "\n".join(
        [
            "# An ensemble of forward models",
            "",
            f"`python -m benchmarks.ensemble` ({payload['meta']['date']})"
            + (", **quick run**" if payload["quick"] else "")
            + f". The members: `{payload['model']}` (made by `{payload['command']}`) and "
            f"its recipe trained again from seeds {', '.join(map(str, payload['seeds']))} on "
            f"the same recordings ({', '.join(f'{s:.0f}' for s in payload['train_seconds'])} "
            "s of training). Development data only; nothing is chosen here.",
            "",
            f"## `p_forward` on `{payload['env_id']}`",
            "",
            f"Seeds {first}-{first + n - 1} (development), analytic vision; the proportional "
            "controller on the forward model's next-step prediction; means over the episodes. "
            "An ensemble's prediction is the mean of its members' "
            "(`hprnnpb.inference.ensemble.EnsembleRecognizer`).",
            "",
            md_table(["forward model", *SHOWN.values()], rows),
            "",
            "## The recogniser's step",
            "",
            f"Median over {_STREAM_ROWS} rows of training recordings, a third of them hidden, "
            "one thread, in this run.",
            "",
            md_table(["networks", "ms", "against one"], cost),
            "",
            f"![sizes]({fig})",
            "",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.ensemble", __doc__)
    parser.add_argument(
        "--quick", action="store_true", help="short training, one member, one episode"
    )
    parser.add_argument("--env-id", choices=TRACKING_IDS, default=LONG_ENV_ID, help="tracking id")
    parser.add_argument(
        "--seeds",
        type=int_type(0),
        nargs="+",
        default=[1, 3, 4],
        help="fit seeds of the members trained again (default: 1 3 4)",
    )
    parser.add_argument("--episodes", type=int_type(1), default=40, help="development episodes")
    parser.add_argument("--out", default="reports", help="output folder")
    args: argparse.Namespace = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.quick:
        args.seeds, args.episodes = args.seeds[:1], 1
    try:
        payload = run(args.env_id, args.seeds, episodes=args.episodes, quick=args.quick)
    except ValueError as err:  # seeds the members cannot be trained from
        parser.error(str(err))
    Report("ensemble", args.out).publish(payload, _figure, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

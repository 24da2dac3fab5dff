"""Where a forward model's fill-in is lost: recognising the movement, or the closed loop.

    python -m benchmarks.fill_in_parts [--quick] [--env-id NaoObserveTrackingLong-v0]
                                       [--model PATH] [--every 6] [--seen 10 20 30]
                                       [--ahead 15] [--episodes 40] [--out reports/]

The long tracking id's hidden error is limited by the fill-in of its forward model
(``docs/results/design_notes.md``, "What the visible history allows on the long id"). This
benchmark splits that fill-in into its two parts, on **development data only**: nothing may
be chosen on the test episodes, and nothing here is.

1. **Offline, on the model's own training recordings** (recorded again from its checkpoint's
   data record, :func:`~nao_observe_env.training.pretrain.record_training_data`; one
   sequence in ``--every``). Each sequence is teacher-forced on its first P rows (``--seen``;
   the loop's length in rows is in the report), and the next ``--ahead`` rows are filled in:
   - ``own PB``: the closed loop from the sequence's own learned PB row, the PB a perfect
     recognition would find (:func:`hprnnpb.generate`);
   - ``recogniser``: :meth:`OnlineRecognizer.from_checkpoint
     <hprnnpb.inference.online.OnlineRecognizer.from_checkpoint>`, as the env wrapper builds
     it, fed the P rows and then ``None``;
   - ``whole table``: the same with every row of the PB table in the bank (the wrapper's bank
     holds :data:`~hprnnpb.inference.online.MAX_TABLE` of them);
   - ``no mixture``: the same with ``mixture=None`` (the working PB's prediction alone);
   - ``hold last``: the last seen row, for scale.

   The gap between ``own PB`` and ``recogniser`` is what recognition from P rows costs; what
   ``own PB`` leaves is the closed loop's own error.
2. **In the env** (``--env-id``, development seeds from 20100): ``p_forward`` (the
   proportional controller on the model's prediction) on the id's own movements, and on the
   family members the model was trained on (``gym.make(..., primitives=...)``). Beside it the
   history-only references of :mod:`benchmarks.common.floors` (``family_gaussian``,
   ``family_kinds``; their priors from the recordings of the id's default forward model) and
   ``oracle_curve``. A model that generalised badly would do much better on its own training
   members than on new ones.

Writes ``fill_in_parts.json``, ``fill_in_parts.md`` and ``fill_in_parts_parts.png``.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.episodes import DEV_FIRST_SEED, metrics, run_episode
from benchmarks.common.fill_in import rmse, squared_px
from benchmarks.common.floors import floors
from benchmarks.common.report import Report, machine_meta, md_table, plt
from hpcommon.encoding import decode
from hpcommon.options import command_parser, int_type
from hprnnpb import generate, load
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.nn.pb import PB
from nao_observe_env.geometry.family import member_kind
from nao_observe_env.policies.tracking import LONG_ENV_ID, TRACKING_IDS, make_tracking_env
from nao_observe_env.policies.tracking import load_policy as load_tracking_policy
from nao_observe_env.training.pretrain import env_settings, record_training_data
from nao_observe_env.wrappers.pretrained import find_forward_model, read_metadata

__all__ = [
    "DEV_FIRST_SEED",
    "OFFLINE_METHODS",
    "env_part",
    "main",
    "markdown",
    "offline_part",
    "training_members",
]

#: The offline part's fill-ins, in the report's order (see the module's docstring).
OFFLINE_METHODS: tuple[str, ...] = (
    "own PB",
    "recogniser",
    "whole table",
    "no mixture",
    "hold last",
)
#: The env part's references from :mod:`benchmarks.common.floors`.
_REFERENCES: tuple[str, ...] = ("family_gaussian", "family_kinds", "oracle_curve")


def _recognisers(checkpoint: Any) -> dict[str, OnlineRecognizer]:
    table = len(checkpoint.fit_result.pb)
    return {
        "recogniser": OnlineRecognizer.from_checkpoint(checkpoint),
        "whole table": OnlineRecognizer.from_checkpoint(checkpoint, max_table=table),
        "no mixture": OnlineRecognizer.from_checkpoint(checkpoint, mixture=None),
    }


def _filled(rec: OnlineRecognizer, seen: np.ndarray, ahead: int) -> np.ndarray:
    rec.reset()
    for row in seen:
        rec.step(row)
    return np.array([rec.step(None).estimate for _ in range(ahead)])


def _squared_px(estimate: np.ndarray, truth: np.ndarray) -> list[float]:
    """Each row's squared error in px, on the layer that shows the ball (as the occlusion
    benchmark scores)."""
    layers = decode(truth)[1]
    return [squared_px(e, t, k) for e, t, k in zip(estimate, truth, layers, strict=True)]


def offline_part(
    model_path: str | Path, *, every: int = 6, seen: Sequence[int] = (10, 20, 30), ahead: int = 15
) -> dict[str, Any]:
    """Part 1 (see the module's docstring): ``{"sequences", "every", "seen", "ahead",
    "loop_rows", "rmse_px": {method: {P: px}}}``.

    :raises ValueError: when no recording is long enough for the largest P plus ``ahead``.
    """
    checkpoint = load(model_path)
    meta = checkpoint.metadata
    data = record_training_data(meta)
    table = checkpoint.fit_result.pb
    if len(table) != len(data.sequences):
        raise ValueError(
            f"{model_path}: the PB table has {len(table)} rows for {len(data.sequences)} "
            "recordings; the data record no longer makes this model's data"
        )
    picked = [
        i
        for i in range(0, len(data.sequences), every)
        if len(data.sequences[i]) >= max(seen) + ahead
    ]
    if not picked:
        raise ValueError(f"no recording has {max(seen)} + {ahead} rows")
    recognisers = _recognisers(checkpoint)
    errors: dict[str, dict[int, list[float]]] = {m: {p: [] for p in seen} for m in OFFLINE_METHODS}
    for i in picked:
        x = np.asarray(data.sequences[i], dtype=np.float64)
        own = PB(table.rho_d[i : i + 1], table.rho_v[i : i + 1])
        for p in seen:
            truth = x[p : p + ahead]
            filled = {
                "own PB": generate(checkpoint.model, own, x[:p], ahead),
                "hold last": np.repeat(x[p - 1 : p], ahead, axis=0),
            }
            filled |= {name: _filled(rec, x[:p], ahead) for name, rec in recognisers.items()}
            for name, est in filled.items():
                errors[name][p] += _squared_px(est, truth)
    loop_s = env_settings(meta["env_id"], meta.get("env_kwargs")).schedule.loop_s
    return {
        "sequences": len(picked),
        "of": len(data.sequences),
        "every": every,
        "seen": list(seen),
        "ahead": ahead,
        "loop_rows": loop_s / data.dt,
        "rmse_px": {m: {str(p): rmse(v) for p, v in by.items()} for m, by in errors.items()},
    }


def training_members(model_path: str | Path, metadata: Mapping[str, Any]) -> list[str]:
    """The movement family's members the forward model at ``model_path`` (whose checkpoint
    metadata is ``metadata``) was trained on.

    :raises ValueError: for a model trained on none (the env part has no training set then).
    """
    members = [p for p in metadata["env"]["primitives"] if member_kind(p)]
    if not members:
        raise ValueError(f"{model_path} was trained on no movement family's member")
    return members


def env_part(
    env_id: str,
    model_path: str | Path,
    members: Sequence[str],
    *,
    episodes: int = 40,
    references: bool = True,
) -> dict[str, Any]:
    """Part 2 (see the module's docstring): ``{"first_seed", "episodes", "training_members",
    "sets": {"held_out" | "training": {method: metrics}}}``, each with the means of
    :func:`benchmarks.common.episodes.metrics` over the episodes.

    :param members: the family members the model was trained on (:func:`training_members`),
        the env's movements in the ``"training"`` set.
    """
    policy = load_tracking_policy("p_forward", env_id)
    sets: dict[str, dict[str, Any]] = {}
    for name, kwargs in (("held_out", {}), ("training", {"primitives": tuple(members)})):
        env = make_tracking_env(
            "p_forward", env_id, forward_model=model_path, recognition={}, **kwargs
        )
        try:
            eps = [run_episode(policy, env, DEV_FIRST_SEED + i) for i in range(episodes)]
        finally:
            env.close()
        row: dict[str, Any] = {"p_forward": metrics(eps)}
        if references:
            found = floors(env_id, episodes, DEV_FIRST_SEED, **kwargs)
            row |= {
                k: {m: v for m, v in found[k].items() if m not in ("iqm", "ci95")}
                for k in _REFERENCES
                if k in found
            }
        sets[name] = row
    return {
        "first_seed": DEV_FIRST_SEED,
        "episodes": episodes,
        "training_members": len(members),
        "sets": sets,
    }


def run(
    env_id: str = LONG_ENV_ID,
    model: str | Path | None = None,
    *,
    every: int = 6,
    seen: Sequence[int] = (10, 20, 30),
    ahead: int = 15,
    episodes: int = 40,
    references: bool = True,
) -> dict[str, Any]:
    """Both parts for ``model`` (default: ``env_id``'s default forward model)."""
    path = Path(model) if model is not None else find_forward_model(env_settings(env_id))
    meta = read_metadata(path)
    members = training_members(path, meta)  # refused before the offline part's minute
    return {
        "meta": machine_meta(),
        "env_id": env_id,
        "model": path.name,
        "command": meta.get("command"),
        "offline": offline_part(path, every=every, seen=seen, ahead=ahead),
        "env": env_part(env_id, path, members, episodes=episodes, references=references),
    }


def _figure(report: Report, payload: dict[str, Any]) -> str:
    off, env = payload["offline"], payload["env"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for method, by in off["rmse_px"].items():
        a.plot(off["seen"], [by[str(p)] for p in off["seen"]], "o-", label=method)
    a.set_xlabel("rows seen before the fill-in")
    a.set_ylabel(f"RMS px over the next {off['ahead']} rows")
    a.set_title("training recordings (offline)")
    a.legend(fontsize=8)
    sets = list(env["sets"])
    methods = list(env["sets"][sets[0]])
    width = 0.8 / len(sets)
    for j, name in enumerate(sets):
        values = [env["sets"][name].get(m, {}).get("hidden_deg", np.nan) for m in methods]
        b.bar(np.arange(len(methods)) + j * width, values, width, label=name.replace("_", " "))
    b.set_xticks(np.arange(len(methods)) + width * (len(sets) - 1) / 2, methods, fontsize=8)
    b.set_ylabel("hidden error (deg)")
    b.set_title(f"{payload['env_id']}, {env['episodes']} development episodes")
    b.legend(fontsize=8)
    return report.figure(fig, "parts")


def markdown(payload: dict[str, Any], fig: str) -> str:
    """The report's text."""
    off, env = payload["offline"], payload["env"]
    lines = [
        "# Where the fill-in is lost: recognition or the closed loop",
        "",
        f"`python -m benchmarks.fill_in_parts` ({payload['meta']['date']}), model "
        f"`{payload['model']}` (made by `{payload['command']}`). Development data only; "
        "nothing is chosen here.",
        "",
        "## Offline, on the model's training recordings",
        "",
        f"{off['sequences']} of its {off['of']} recordings (one in {off['every']}), recorded "
        f"again from its data record. Each is teacher-forced on its first P rows (a loop is "
        f"{off['loop_rows']:.1f} rows), then the next {off['ahead']} rows are filled in. RMS "
        "px at 160x120 on the ball's layer. *own PB*: the closed loop from the recording's own "
        "learned PB row (a perfect recognition); *recogniser*: `OnlineRecognizer."
        "from_checkpoint`, as the env wrapper builds it; *whole table*: with every PB row in "
        "its bank; *no mixture*: the working PB's prediction alone.",
        "",
        md_table(
            ["fill-in"] + [f"P = {p}" for p in off["seen"]],
            [
                [m] + [f"{off['rmse_px'][m][str(p)]:.2f}" for p in off["seen"]]
                for m in OFFLINE_METHODS
            ],
        ),
        "",
        f"## In the env: `{payload['env_id']}`",
        "",
        f"Seeds {env['first_seed']}-{env['first_seed'] + env['episodes'] - 1} (development), "
        "analytic vision. *held out*: the id's own movements; *training*: the "
        f"{env['training_members']} family members the model was trained on. `p_forward` is "
        "the proportional controller on the model's prediction; the references "
        "(`benchmarks.common.floors`) steer with the same controller. Means over the episodes.",
        "",
    ]
    rows = []
    for name, by in env["sets"].items():
        for method, m in by.items():
            rows.append(
                [
                    name.replace("_", " "),
                    f"`{method}`",
                    f"{m['hidden_deg']:.2f}",
                    f"{m['visible_px']:.2f}",
                    f"{m['anticipation']:.2f}",
                ]
            )
    lines += [
        md_table(["movements", "method", "hidden (deg)", "visible (px)", "anticipation"], rows),
        "",
        f"![parts]({fig})",
        "",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.fill_in_parts", __doc__)
    parser.add_argument(
        "--quick",
        action="store_true",
        help="4 recordings, P = 10, 5 rows ahead, 1 episode, no references",
    )
    parser.add_argument(
        "--env-id",
        choices=TRACKING_IDS,
        default=LONG_ENV_ID,
        help="tracking id; the model must have been trained on a movement family (the long "
        "id's default is; for the other, give --model)",
    )
    parser.add_argument("--model", default=None, help="forward model (default: the id's)")
    parser.add_argument("--every", type=int_type(1), default=6, help="one recording in N")
    parser.add_argument(
        "--seen", type=int_type(1), nargs="+", default=[10, 20, 30], help="rows seen (P)"
    )
    parser.add_argument("--ahead", type=int_type(1), default=15, help="rows filled in")
    parser.add_argument("--episodes", type=int_type(1), default=40, help="env episodes a set")
    parser.add_argument("--out", default="reports", help="output folder")
    args: argparse.Namespace = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.quick:
        args.every, args.seen, args.ahead, args.episodes = 51, [10], 5, 1
    if args.model is not None and not Path(args.model).is_file():
        parser.error(f"--model {args.model}: no such file")
    try:
        payload = run(
            args.env_id,
            args.model,
            every=args.every,
            seen=args.seen,
            ahead=args.ahead,
            episodes=args.episodes,
            references=not args.quick,
        )
    except ValueError as err:  # a model or settings the parts cannot run with
        parser.error(str(err))
    Report("fill_in_parts", args.out).publish(payload, _figure, markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

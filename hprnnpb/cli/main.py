"""Command line: ``hprnnpb train | recognize | predict`` over ``.npz`` datasets, and
``hprnnpb info`` on a checkpoint.

Examples::

    hprnnpb train data.npz --out model.pt --epochs 2000
    hprnnpb train data.npz --out model.pt --checkpoint-every 100   # killed? add --resume
    hprnnpb recognize model.pt test.npz --out pb.json
    hprnnpb predict model.pt test.npz --out prediction.npz
    hprnnpb info model.pt            # how it was made: network, training, recorded commands

``train``'s options are built from :class:`~hprnnpb.HPConfig` and :class:`~hprnnpb.FitConfig`
(:mod:`hpcommon.options`): every field is an option with the library's default and help.
Errors (bad files, bad values) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict

import numpy as np

from hpcommon.files import atomic_write_bytes
from hpcommon.options import (
    HelpFormatter,
    add_config_options,
    command_parser,
    config_from_args,
    float_type,
    int_type,
    run_quietly_piped,
)
from hprnnpb import __version__
from hprnnpb.baselines.files import load_predictor
from hprnnpb.data.dataset import SequenceDataset
from hprnnpb.data.errors import CheckpointError, DatasetError
from hprnnpb.evaluation.metrics import nearest_centroid, per_unit_mse
from hprnnpb.evaluation.scores import assignment_rank, block_scores, where_what
from hprnnpb.inference.prediction import generate
from hprnnpb.inference.recognition import METHODS, recognize
from hprnnpb.io.checkpoint import load, save
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.fit import checkpoint_keywords, fit

__all__ = ["build_parser", "check_features", "checkpoint_info", "main", "pb_summary"]


def check_features(data: SequenceDataset, data_path: object, metadata: dict, model_path: object):
    """Refuse a dataset whose colour layers differ from the ones the model was trained on."""
    trained = metadata.get("features")
    if trained is not None and tuple(trained) != tuple(data.features):
        raise DatasetError(
            f"{data_path} has features {list(data.features)} but {model_path} was trained on "
            f"{list(trained)} (names and order must agree)"
        )


def _recognise_dataset(args: argparse.Namespace, data: SequenceDataset):
    checkpoint = load(args.checkpoint)
    model, result = checkpoint
    if data.n_features != model.config.n_features:
        raise DatasetError(
            f"{args.data} has {data.n_features} features, the model {model.config.n_features}"
        )
    check_features(data, args.data, checkpoint.metadata, args.checkpoint)
    pb = recognize(
        model,
        list(data.sequences),
        window=args.window,
        iterations=args.iterations,
        lr=args.lr,
        method=args.method,
        progress=not args.quiet,
    )
    return model, result, pb


def cmd_train(args: argparse.Namespace) -> int:
    if args.n_pb is not None:
        args.n_pb_dorsal = args.n_pb_ventral = args.n_pb
    fit_config = config_from_args(FitConfig, args)  # every setting checked before any work
    config_from_args(HPConfig, args, n_features=1)
    data = SequenceDataset.load(args.data)
    config = config_from_args(HPConfig, args, n_features=data.n_features)
    model = HPRNNPB(config, seed=args.seed)
    result = fit(
        model,
        list(data.sequences),
        list(data.labels),
        fit_config,
        progress=not args.quiet,
        workers=args.workers,
        **checkpoint_keywords(args.out, args.checkpoint_every, args.resume),
    )
    metadata = {
        "features": list(data.features),
        "dt": data.dt,
        "data": str(args.data),
        "command": "hprnnpb " + " ".join(sys.argv[1:] if args.argv is None else args.argv),
    }
    save(args.out, model, result, metadata=metadata)
    print(
        f"trained {result.epochs} epochs ({result.optimizer}) in {result.seconds:.1f} s, "
        f"final C = {result.final_loss:.5g}; wrote {args.out}"
    )
    print(pb_summary(result.pb.numpy(), result.labels, model.config.n_pb_dorsal))
    return 0


def pb_summary(pb_values: np.ndarray, labels: Sequence[str] | None, n_dorsal: int) -> str:
    """What the trained PB self-organised by: for labels ``"where,what"`` (e.g.
    ``"cosine,yellow"``), each property's separation score on PB^d and PB^v
    (:func:`hprnnpb.evaluation.scores.block_scores`) and whether "what" went to PB^d and
    "where" to PB^v, as the architecture means them to."""
    if where_what(labels) is None:
        return (
            "PB: labels do not read 'where,what' with two values each (e.g. 'cosine,yellow'), "
            "so no assignment of the properties to PB^d / PB^v is reported"
        )
    s = block_scores(pb_values, labels, n_dorsal)
    rank = assignment_rank(pb_values, labels, n_dorsal)
    verdict = {
        0: "what (the colour) on PB^d and where (the movement) on PB^v, both scores above 1",
        1: "what on PB^d and where on PB^v, but a score is at most 1 (weakly separated)",
        2: "NOT the intended assignment (what on PB^d, where on PB^v); try another --seed",
    }[rank]
    return (
        f"PB separation scores (class gap / spread): what {s['what', 'd']:.2f} on PB^d, "
        f"{s['what', 'v']:.2f} on PB^v; where {s['where', 'v']:.2f} on PB^v, "
        f"{s['where', 'd']:.2f} on PB^d: {verdict}"
    )


def cmd_recognize(args: argparse.Namespace) -> int:
    data = SequenceDataset.load(args.data)
    _, result, pb = _recognise_dataset(args, data)
    values = pb.numpy()
    guess = (
        nearest_centroid(result.pb.numpy(), result.labels, values)
        if result.labels
        else [None] * len(values)
    )
    rows = [
        {"label": label, "pb": [float(x) for x in v], "nearest_class": g}
        for label, v, g in zip(data.labels, values, guess, strict=True)
    ]
    for r in rows:
        print(f"{r['label']:>16}  PB = {np.round(r['pb'], 4)}  nearest: {r['nearest_class']}")
    if args.out:
        atomic_write_bytes(args.out, json.dumps({"sequences": rows}, indent=2).encode())
        print(f"wrote {args.out}")
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    data = SequenceDataset.load(args.data)
    shortest = int(data.lengths.min())
    longest_prefix = shortest - (2 if args.out else 1)  # a saved prediction needs 2 rows
    if not 1 <= args.prefix <= longest_prefix:
        raise ValueError(
            f"--prefix must be in [1, {longest_prefix}] for sequences of {shortest} steps"
            + (" when --out saves the predictions" if args.out else "")
            + f", got {args.prefix}"
        )
    model, _, pb = _recognise_dataset(args, data)
    predictions = []
    for i, x in enumerate(data.sequences):
        gen = generate(model, pb[i], x[: args.prefix], len(x) - args.prefix)
        mse = per_unit_mse(gen, x[args.prefix :])
        predictions.append(gen.astype(np.float32))
        print(f"{data.labels[i]:>16}  per-unit MSE {np.array2string(mse, precision=3)}")
    if args.out:
        out = SequenceDataset(tuple(predictions), data.labels, data.features, data.dt).save(
            args.out
        )
        print(f"wrote {out}")
    return 0


def checkpoint_info(path: str) -> dict[str, object]:
    """What a checkpoint says about itself, as plain data: its network (``HPConfig``) and
    parameter count, what training did (:class:`~hprnnpb.training.result.FitResult`, without
    the loss history but with its last value) and its metadata (the commands that made it
    included, e.g. ``metadata["command"]`` and ``metadata["recognition_commands"]`` for the
    forward models ``nao-observe pretrain`` writes). Loaded safely (:func:`load`).

    A learned baseline's file (:func:`~hprnnpb.baselines.files.load_predictor`, the Elman and
    GRU networks ``nao-observe pretrain --baselines`` writes) gives the same keys, with its
    ``PredictorConfig`` as the network, what its metadata records of its training, and
    ``"kind"`` (``"elman"`` or ``"gru"``; ``"hprnnpb"`` for an HP-RNNPB)."""
    try:
        checkpoint = load(path)
    except CheckpointError as err:
        try:
            module, meta = load_predictor(path)
        except CheckpointError:
            raise err from None
        fit_meta = meta.get("fit") if isinstance(meta.get("fit"), dict) else {}
        return {
            "file": str(path),
            "kind": module.config.kind,
            "network": asdict(module.config),
            "parameters": module.config.parameter_count(),
            "fit": {
                "epochs": fit_meta.get("epochs"),
                "optimizer": fit_meta.get("optimizer"),
                "final_loss": meta.get("final_loss"),
                "seconds": meta.get("seconds"),
                "stopped_early": None,
                "diverged": None,
                "labels": None,
                "config": fit_meta or None,
            },
            "metadata": meta,
        }
    model, result = checkpoint
    history = result.loss_history
    return {
        "file": str(path),
        "kind": "hprnnpb",
        "network": model.config.to_dict(),
        "parameters": sum(p.numel() for p in model.parameters()),
        "fit": {
            "epochs": result.epochs,
            "optimizer": result.optimizer,
            "final_loss": float(history[-1]) if history else None,
            "seconds": result.seconds,
            "stopped_early": result.stopped_early,
            "diverged": result.diverged,
            "labels": result.labels,
            "config": None if result.config is None else result.config.to_dict(),
        },
        "metadata": checkpoint.metadata,
    }


def _short(value: object, width: int = 100) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= width else text[: width - 3] + "..."


def cmd_info(args: argparse.Namespace) -> int:
    info = checkpoint_info(args.checkpoint)
    if args.json:
        print(json.dumps(info, indent=2, default=str))
        return 0
    fit_, meta = info["fit"], info["metadata"]
    assert isinstance(fit_, dict) and isinstance(meta, dict)
    print(f"{info['file']}: {info['kind']}, {info['parameters']:,} parameters")
    print(f"  network   {_short(info['network'], 200)}")
    loss, seconds = fit_["final_loss"], fit_["seconds"]
    epochs, optimizer = (("-" if v is None else v) for v in (fit_["epochs"], fit_["optimizer"]))
    print(
        f"  training  {epochs} epochs ({optimizer}), final loss "
        f"{'-' if loss is None else f'{loss:.4g}'}, "
        f"{'-' if seconds is None else f'{seconds:.0f}'} s"
        + (", stopped early" if fit_["stopped_early"] else "")
        + (", diverged" if fit_["diverged"] else "")
    )
    if fit_["labels"] is not None:
        print(f"  labels    {_short(fit_['labels'])}")
    commands = {k: v for k, v in meta.items() if k == "command" or k.endswith("_command")}
    histories = {k: v for k, v in meta.items() if k.endswith("_commands")}
    rest = {k: v for k, v in meta.items() if k not in commands and k not in histories}
    for key, value in rest.items():
        print(f"  {key:<9} {_short(value)}")
    for key, value in commands.items():
        print(f"  {key}:\n    {value}")
    for key, value in histories.items():
        lines = value if isinstance(value, list) else [value]
        print(f"  {key} (oldest first):" + "".join(f"\n    {c}" for c in lines))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = command_parser("hprnnpb", __doc__, version=__version__)
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser(
        "train",
        help="learning mode: fit weights and PB to a dataset",
        description="Learning mode. --seed also seeds the weight initialisation.",
        formatter_class=HelpFormatter,
    )
    train.add_argument("data", help="training set (.npz)")
    train.add_argument("--out", required=True, help="checkpoint to write (.pt)")
    sizes = train.add_argument_group("network (HPConfig)")
    add_config_options(sizes, HPConfig, skip=("n_features",))
    sizes.add_argument(
        "--n-pb",
        type=int_type(1),
        default=None,
        help="PB units per stream (sets both n-pb options)",
    )
    add_config_options(train.add_argument_group("training (FitConfig)"), FitConfig)
    run = train.add_argument_group("run")
    run.add_argument(
        "--checkpoint-every",
        type=int_type(1),
        default=None,
        metavar="N",
        help="every N epochs write a training checkpoint beside --out (MODEL.resume.pt)",
    )
    run.add_argument(
        "--resume", action="store_true", help="continue from MODEL.resume.pt beside --out"
    )
    run.add_argument(
        "--workers",
        type=int_type(1),
        default=None,
        metavar="N",
        help="processes that train the restarts (default: the usable cores, capped by "
        "--restarts); the result is the same for any N",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=cmd_train)

    for name, func, text in (
        ("recognize", cmd_recognize, "recognition mode: PB of each sequence"),
        ("predict", cmd_predict, "prediction mode: recognise, then generate closed loop"),
    ):
        p = sub.add_parser(name, help=text, formatter_class=HelpFormatter)
        p.add_argument("checkpoint", help="checkpoint written by `hprnnpb train`")
        p.add_argument("data", help="sequences to recognise (.npz)")
        p.add_argument(
            "--window",
            type=int_type(2),
            default=None,
            metavar="A",
            help="recognise from the last A targets of each sequence only (default: all of them)",
        )
        p.add_argument("--iterations", type=int_type(1), default=300, help="maximum updates")
        p.add_argument(
            "--lr", type=float_type(0.0, above=True), default=0.05, help="step size of gd / adam"
        )
        p.add_argument(
            "--method",
            choices=METHODS,
            default="adam",
            help="optimizer (adam: the paper reproduction's recognition, which puts every "
            "training sequence in its class; lbfgs is faster but can stop in the wrong basin)",
        )
        p.add_argument("--out", default=None, help="write results here (.json / .npz)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.set_defaults(func=func)
        if name == "predict":
            p.add_argument("--prefix", type=int_type(1), default=1, help="teacher-forced steps")
    info = sub.add_parser(
        "info",
        help="what a checkpoint says about itself: network, training, the commands that made it",
        formatter_class=HelpFormatter,
    )
    info.add_argument("checkpoint", help="checkpoint (.pt) written by hprnnpb or nao-observe")
    info.add_argument("--json", action="store_true", help="everything, as JSON")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hprnnpb`` console script."""
    args = build_parser().parse_args(argv)
    args.argv = None if argv is None else list(argv)
    return run_quietly_piped(lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    try:  # the modes set their own torch threads (hprnnpb.nn.threads)
        return args.func(args)
    except BrokenPipeError:
        raise  # the reader went away: run_quietly_piped
    except (DatasetError, CheckpointError, OSError, ValueError, TypeError) as exc:
        print(f"hprnnpb {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())

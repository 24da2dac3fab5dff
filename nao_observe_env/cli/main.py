"""``nao-observe``: command-line entry point of the simulated scene.

Commands:

- ``nao-observe record --out FILE.npz``: the paper's data set from the simulator, in the
  model's ``.npz`` layout (:mod:`hprnnpb.data.dataset`);
- ``nao-observe pretrain --env-id ID --out MODEL.pt``: a forward model for an env
  (:mod:`nao_observe_env.training.pretrain`), with resumable training checkpoints;
- ``nao-observe speed``: env steps per second.

Choices (timings, visions, primitives, colours) come from the package's registries, and the
training options from :class:`hprnnpb.FitConfig`. Errors print one line and exit with 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import gymnasium

from hpcommon.options import (
    HelpFormatter,
    add_config_options,
    command_line,
    command_parser,
    config_from_args,
    float_type,
    int_type,
    run_quietly_piped,
)
from hprnnpb import FitConfig
from hprnnpb.data.errors import CheckpointError, DatasetError
from hprnnpb.inference.posterior import RECOGNITION_DEFAULTS
from nao_observe_env import ENV_IDS, __version__
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.policies.tracking import TRACKING_IDS, policy_name
from nao_observe_env.training.pretrain import BASELINE_SIZES
from nao_observe_env.training.train_tracker import ALGOS

__all__ = ["main"]


def _json_object(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"not valid JSON ({err}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {text!r}")
    return value


def _env_id(text: str) -> str:
    """A registered Gymnasium id (``nao_observe_env``'s ids are registered on import)."""
    if text not in gymnasium.registry:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a registered env id; this package's ids: {', '.join(ENV_IDS)}"
        )
    return text


def _recipe_note(name: str) -> str:
    """A FitConfig field's default in ``nao-observe pretrain``: the recipe's value for the
    env's timing (nao_observe_env.training.pretrain.RECIPES)."""
    from nao_observe_env.training.pretrain import RECIPES

    values = {timing: getattr(recipe, name) for timing, (recipe, _) in RECIPES.items()}
    if len(set(map(repr, values.values()))) == 1:
        return f"{next(iter(values.values()))}, the recipe's for every timing"
    return "the recipe's: " + ", ".join(f"{v} ({t} timing)" for t, v in values.items())


def _parser() -> argparse.ArgumentParser:
    from nao_observe_env.geometry.family import FAMILIES
    from nao_observe_env.training.pretrain import FAMILY_MOVEMENTS, LOOPS, PER_CLASS

    parser = command_parser("nao-observe", __doc__, version=__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser(
        "record",
        help="record the paper's data set from the simulator",
        formatter_class=HelpFormatter,
    )
    rec.add_argument("--out", required=True, help="output .npz file")
    rec.add_argument("--per-class", type=int_type(1), default=5, help="recordings per class")
    add_config_options(
        rec.add_argument_group("the env's settings (EnvSettings)"),
        EnvSettings,
        only=("primitives", "colours", "timing", "dt", "loops", "vision", "resolution"),
    )
    rec.add_argument("--seed", type=int_type(0), default=0, help="seed of the recordings")
    rec.add_argument("--quiet", action="store_true", help="no progress bar")

    pre = sub.add_parser(
        "pretrain",
        help="record an env's episodes and train a forward model for it",
        description="Record head-still, occlusion-free episodes with the env's settings, "
        "train an HP-RNNPB on them and save it with metadata (the wrapper checks it).",
        formatter_class=HelpFormatter,
    )
    pre.add_argument("--env-id", type=_env_id, default="NaoObserve-v0", help="registered env id")
    pre.add_argument(
        "--env-kwargs",
        type=_json_object,
        default={},
        help='env keywords as JSON, e.g. \'{"vision": "analytic"}\'',
    )
    pre.add_argument("--per-class", type=int_type(1), default=PER_CLASS, help="episodes per class")
    pre.add_argument("--loops", type=int_type(1), default=LOOPS, help="loops per episode")
    pre.add_argument("--data-seed", type=int_type(0), default=0, help="seed of the recordings")
    pre.add_argument("--out", required=True, help="checkpoint to write (.pt)")
    pre.add_argument(
        "--baselines",
        action="store_true",
        help="also train the Elman and GRU baselines (same data and settings), beside --out",
    )
    pre.add_argument(
        "--baselines-only",
        nargs="*",
        choices=tuple(BASELINE_SIZES),
        default=None,
        metavar="KIND",
        help="train only these baselines (elman, gru; none named: both), beside --out (not "
        "written), with the same data and settings; with --seed, a baseline's own seed",
    )
    pre.add_argument(
        "--checkpoint-every",
        type=int_type(1),
        default=None,
        metavar="N",
        help="every N epochs write OUT.resume.pt (default: none)",
    )
    pre.add_argument("--resume", action="store_true", help="continue from OUT.resume.pt")
    pre.add_argument(
        "--event-time",
        choices=("auto", "on", "off"),
        default="auto",
        help="train on the waypoints of a move-then-hold timing learned from the data "
        "(hprnnpb.inference.timing): auto where the data have a dwell, on (required), off",
    )
    pre.add_argument(
        "--family",
        choices=FAMILIES,
        default=None,
        help="also train on members of this movement family (nao_observe_env.geometry.family); "
        "the model then serves envs with any primitive",
    )
    pre.add_argument(
        "--movements",
        type=int_type(1),
        default=FAMILY_MOVEMENTS,
        help="--family: training members (seeds 0..N-1)",
    )
    pre.add_argument(
        "--family-per-class",
        type=int_type(1),
        default=1,
        help="--family: episodes per member x colour",
    )
    pre.add_argument(
        "--network",
        type=_json_object,
        default=None,
        help="HPConfig fields as JSON, e.g. '{\"n_pb_ventral\": 3}' (default: the recipe's)",
    )
    pre.add_argument("--quiet", action="store_true", help="no progress bars")
    add_config_options(
        pre.add_argument_group("training (FitConfig)"),
        FitConfig,
        unset_note=_recipe_note,
    )

    tt = sub.add_parser(
        "train-tracker",
        help="train a tracking-head policy (SB3) on a tracking id",
        description="Stable-Baselines3 (and sb3-contrib's RecurrentPPO) with the rl-zoo3 "
        "hyperparameters in nao_observe_env/hyperparams/ (SubprocVecEnv for several envs, a "
        "learning curve of tracking metrics on development episodes, CheckpointCallback). "
        "Policies: ppo / sac [--no-forward-model], recurrent_ppo, ppo --frame-stack K "
        "(ppo_stack). SB3 zips are pickles: load them only from trusted sources.",
        formatter_class=HelpFormatter,
    )
    tt.add_argument("--algo", choices=ALGOS, default="ppo", help="algorithm")
    tt.add_argument(
        "--forward-model",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="observe through ForwardModelObservation (default: with, for ppo and sac "
        "without --frame-stack; without otherwise)",
    )
    tt.add_argument(
        "--forward-ensemble",
        action="store_true",
        help="with the forward model: the default's shipped ensemble (several networks, their "
        "predictions averaged; nao_observe_env.wrappers.pretrained.shipped_ensemble), "
        "recorded in the policy's record",
    )
    tt.add_argument(
        "--frame-stack",
        type=int_type(2),
        default=None,
        metavar="K",
        help="PPO on the last K plain observations (ppo_stack; its YAML's K is 16)",
    )
    tt.add_argument("--env-id", choices=TRACKING_IDS, default=TRACKING_IDS[0], help="tracking id")
    tt.add_argument(
        "--timesteps", type=int_type(1), default=None, help="env steps (default: the YAML's)"
    )
    tt.add_argument("--seed", type=int_type(0), default=0, help="seed")
    tt.add_argument(
        "--n-envs", type=int_type(1), default=None, help="parallel envs (default: the YAML's)"
    )
    tt.add_argument("--out", default=None, help="run folder (default: runs/POLICY)")
    tt.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    tt.add_argument(
        "--ship",
        action="store_true",
        help="also copy the policy (and its record) into the package's models folder",
    )
    tt.add_argument("--quiet", action="store_true", help="no progress bar")

    means = sub.add_parser(
        "add-stream-means",
        help="record the streams' mean outputs (what a lesion holds) in pretrain's checkpoints",
        description="Re-record each checkpoint's training data from its metadata and store "
        "the dorsal and ventral streams' mean outputs over them, and the rows' mean what and "
        "where for a lesion in event time (metadata['stream_means']), the weights unchanged. "
        "Checkpoints made by nao-observe pretrain since it records them need nothing.",
        formatter_class=HelpFormatter,
    )
    means.add_argument("checkpoints", nargs="+", help="forward-model checkpoints (.pt)")

    recog = sub.add_parser(
        "set-recognition",
        help="record the recogniser settings chosen for pretrain's checkpoints",
        description="Store in each checkpoint's metadata['recognition'] the online "
        "recogniser's settings chosen for its model on development episodes; the env wrapper "
        "and OnlineRecognizer.from_checkpoint take them as defaults. The weights are unchanged.",
        formatter_class=HelpFormatter,
    )
    recog.add_argument("checkpoints", nargs="+", help="forward-model checkpoints (.pt)")
    recog.add_argument(
        "--mixture",
        type=_mixture_type,
        default=argparse.SUPPRESS,
        help="fill in with the PB bank's posterior mean, its likelihood tempered by this many "
        "steps (hprnnpb.inference.posterior.bank_weights); 'none' for off (default: as "
        "recorded)",
    )
    recog.add_argument(
        "--hold",
        type=_mixture_type,
        default=argparse.SUPPRESS,
        help="weigh the network's predictions against the object's holding still, tempered "
        "by this many steps (hprnnpb.inference.hold); 'none' for off (default: as recorded)",
    )
    recog.add_argument(
        "--ekf-noise",
        type=float_type(0.0, above=True),
        default=argparse.SUPPRESS,
        help="the EKF's observation noise std, image units (> 0; default: as recorded, else "
        f"the recogniser's {RECOGNITION_DEFAULTS['ekf_noise']:g})",
    )
    recog.add_argument(
        "--ekf-drift",
        type=float_type(0.0),
        default=argparse.SUPPRESS,
        help="the EKF's random walk of the PB per step (>= 0; default: as recorded, else the "
        f"recogniser's {RECOGNITION_DEFAULTS['ekf_drift']:g})",
    )

    speed = sub.add_parser(
        "speed", help="measure env steps per second", formatter_class=HelpFormatter
    )
    speed.add_argument(
        "--steps", type=int_type(1), default=500, help="rendered steps; analytic x10"
    )
    return parser


def _mixture_type(text: str) -> float | None:
    if text.lower() == "none":
        return None
    return float_type(0.0, above=True)(text)


def _record(args: argparse.Namespace) -> None:
    if Path(args.out).suffix != ".npz":
        raise ValueError(f"--out must end in .npz, got {args.out!r}")
    from nao_observe_env.training.record import record_dataset

    data = record_dataset(
        primitives=tuple(args.primitives),
        colours=tuple(args.colours),
        per_class=args.per_class,
        timing=args.timing,
        dt=args.dt,
        loops=args.loops,
        vision=args.vision,
        resolution=args.resolution,
        seed=args.seed,
        progress=not args.quiet,
    )
    path = data.save(args.out)
    print(f"wrote {len(data)} sequences ({int(data.lengths.sum())} samples) to {path}")


def _pretrain(args: argparse.Namespace, argv: Sequence[str] | None) -> None:
    from nao_observe_env.training.pretrain import RECIPES, FamilySpec, env_settings, pretrain

    recipe = RECIPES[env_settings(args.env_id, args.env_kwargs).timing][0]
    only = args.baselines_only  # None: not given; []: every kind
    result = pretrain(
        args.env_id,
        args.env_kwargs,
        out=args.out,
        per_class=args.per_class,
        loops=args.loops,
        data_seed=args.data_seed,
        config=config_from_args(FitConfig, args, base=recipe),
        baselines=args.baselines if only is None else (tuple(only) or True),
        forward=only is None,
        checkpoint_every=args.checkpoint_every,
        resume=args.resume,
        progress=not args.quiet,
        command=command_line("nao-observe", argv),
        event_time={"auto": None, "on": True, "off": False}[args.event_time],
        network=args.network,
        family=None
        if args.family is None
        else FamilySpec(args.family, args.movements, args.family_per_class),
    )
    r = result.fit_result
    episodes = f"{len(result.data)} episodes ({int(result.data.lengths.sum())} steps)"
    if r is None:
        print(f"recorded {episodes}; trained the baselines only")
    else:
        print(
            f"trained on {episodes}: {r.epochs} epochs in {r.seconds:.0f} s, "
            f"final C = {r.final_loss:.4g}; wrote {result.path}"
        )
    for kind, path in result.baselines.items():
        print(f"baseline {kind}: wrote {path}")


def _train_tracker(args: argparse.Namespace, argv: Sequence[str] | None) -> None:
    from nao_observe_env.training.train_tracker import TrainConfig, train_tracker

    forward = args.forward_model
    if forward is None:
        forward = args.algo in ("ppo", "sac") and args.frame_stack is None
    name = policy_name(args.algo, forward, args.frame_stack)
    config = TrainConfig(
        algo=args.algo,
        forward_model=forward,
        forward_ensemble=args.forward_ensemble,
        env_id=args.env_id,
        frame_stack=args.frame_stack,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out=args.out or f"runs/{name}",
        resume=args.resume,
        progress=not args.quiet,
        ship=args.ship,
    )
    path = train_tracker(config, command=command_line("nao-observe", argv))
    record = json.loads((path.parent / "run.json").read_text())
    final = record["final_evaluation"]
    print(
        f"trained {record['policy']} for {record['timesteps']} env steps in "
        f"{record['train_minutes']:.1f} min (resumed from step {record['resumed_from_steps']}, "
        f"{record['redone_steps']} steps trained again); "
        f"final evaluation over {final['episodes']} episodes: mean reward "
        f"{final['mean_reward']:.2f} +- {final['std_reward']:.2f}, {final['mean_length']:.0f} "
        "steps each"
    )
    curve = record.get("learning_curve")
    if curve:
        best = max(range(len(curve["mean_reward"])), key=curve["mean_reward"].__getitem__)
        print(
            f"best evaluation during training: {curve['mean_reward'][best]:.2f} at "
            f"{curve['timesteps'][best]} steps (best_model.zip beside it)"
        )
    print(f"wrote {path}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (2 for a usage error, as argparse's own)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2), already printed
        return int(exc.code or 0)
    return run_quietly_piped(lambda: _run(args, argv))


def _run(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    try:
        if args.command == "record":
            _record(args)
        elif args.command == "pretrain":
            _pretrain(args, argv)
        elif args.command == "train-tracker":
            _train_tracker(args, argv)
        elif args.command == "add-stream-means":
            from nao_observe_env.training.pretrain import add_stream_means

            command = command_line("nao-observe", argv)
            for path in args.checkpoints:
                means = add_stream_means(path, command=command)
                print(f"{path}: stream means recorded ({len(means['x_d'])} outputs each)")
        elif args.command == "set-recognition":
            from nao_observe_env.training.pretrain import set_recognition

            chosen = {k: getattr(args, k) for k in RECOGNITION_DEFAULTS if hasattr(args, k)}
            if not chosen:
                options = ", ".join("--" + k.replace("_", "-") for k in RECOGNITION_DEFAULTS)
                raise ValueError(f"set-recognition needs at least one of {options}")
            command = command_line("nao-observe", argv)
            for path in args.checkpoints:
                settings = set_recognition(path, command=command, **chosen)
                print(f"{path}: recognition {settings}")
        else:
            from nao_observe_env.cli.speed import env_steps_per_s

            for vision, n in (("render", args.steps), ("analytic", 10 * args.steps)):
                print(f"{vision}: {env_steps_per_s(vision, n):.0f} steps/s")
    except BrokenPipeError:
        raise  # the reader went away: run_quietly_piped
    except (
        ValueError,
        TypeError,
        DatasetError,
        CheckpointError,
        OSError,
        gymnasium.error.Error,
    ) as err:
        print(f"nao-observe {args.command}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``nao-observe``: command-line entry point of the simulated scene.

``nao-observe record --out FILE.npz`` records the paper's data set from the simulator in the
model's ``.npz`` layout (:mod:`hprnnpb.data`); ``nao-observe speed`` prints env steps/s.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]


def _resolution(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"resolution must look like 160x120, got {text!r}"
        ) from None
    return width, height


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nao-observe", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record the paper's data set from the simulator")
    rec.add_argument("--out", required=True, help="output .npz file")
    rec.add_argument("--per-class", type=int, default=5, help="recordings per class (5)")
    rec.add_argument("--primitives", nargs="+", default=["cosine", "square"])
    rec.add_argument("--colours", nargs="+", default=["yellow", "green"])
    rec.add_argument("--timing", choices=["paper", "smooth"], default="paper")
    rec.add_argument("--dt", type=float, default=0.2, help="sampling period in s (0.2)")
    rec.add_argument("--loops", type=int, default=1)
    rec.add_argument("--vision", choices=["render", "analytic"], default="render")
    rec.add_argument("--resolution", type=_resolution, default=(160, 120), help="WxH, 4:3")
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--quiet", action="store_true", help="no progress bar")
    speed = sub.add_parser("speed", help="measure env steps per second")
    speed.add_argument("--steps", type=int, default=500)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "record":
            if Path(args.out).suffix != ".npz":
                raise ValueError(f"--out must end in .npz, got {args.out!r}")
            from nao_observe_env.record import record_dataset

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
        else:
            from nao_observe_env.benchmark import env_steps_per_s

            for vision, n in (("render", args.steps), ("analytic", 10 * args.steps)):
                print(f"{vision}: {env_steps_per_s(vision, n):.0f} steps/s")
    except ValueError as err:
        print(f"nao-observe: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

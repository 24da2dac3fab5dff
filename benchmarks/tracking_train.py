"""Train every learned tracking policy with several seeds on every tracking id (the runs
``benchmarks.tracking --runs`` evaluates).

    python -m benchmarks.tracking_train [--out runs/tracking] [--seeds 0 1 2]
        [--timesteps N] [--ids ID ...] [--policies NAME ...] [--workers 2]

Each run is one ``nao-observe train-tracker`` process writing ``OUT/ID/NAME/seedS/``. The
runs go in priority order (every policy's first seed on each id, then the second seeds, ...),
``--workers`` at a time, so a partial job already holds comparable results. A finished run
(its ``run.json`` has the budget) is skipped; an interrupted one continues from its last
checkpoint (``--resume``). Every run of one job gets the same env-step budget. Each run's
output goes to ``train.log`` in its folder; ``OUT/status.json`` says what is done.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hpcommon.files import atomic_write_bytes
from hpcommon.options import command_parser
from nao_observe_env.policies.tracking import LEARNED, TRACKING_IDS, train_flags

__all__ = ["DEFAULT_POLICIES", "Run", "main", "plan"]

#: What one job trains by default: the forward-model policy, the two memory baselines and
#: the memoryless one (SAC is slower per env step; name it with --policies).
DEFAULT_POLICIES: tuple[str, ...] = ("ppo_forward", "recurrent_ppo", "ppo_stack", "ppo")


class Run:
    """One training run: a policy, an id, a seed and its folder."""

    def __init__(self, root: Path, env_id: str, name: str, seed: int) -> None:
        self.env_id, self.name, self.seed = env_id, name, seed
        self.folder = root / env_id / name / f"seed{seed}"

    def done(self, timesteps: int | None) -> bool:
        """Whether a finished record with at least ``timesteps`` env steps is there."""
        try:
            record = json.loads((self.folder / "run.json").read_text())
        except (OSError, ValueError):
            return False
        return timesteps is None or int(record.get("timesteps", 0)) >= timesteps

    def command(self, timesteps: int | None) -> list[str]:
        """The ``nao-observe train-tracker`` command line."""
        words = [sys.executable, "-m", "nao_observe_env.cli", "train-tracker"]
        words += [
            *train_flags(self.name, self.env_id),
            "--env-id",
            self.env_id,
            "--seed",
            str(self.seed),
        ]
        words += ["--out", str(self.folder), "--quiet"]
        if timesteps is not None:
            words += ["--timesteps", str(timesteps)]
        if any((self.folder / "checkpoints").glob("checkpoint_*_steps.zip")):
            words.append("--resume")
        return words

    def __str__(self) -> str:
        return f"{self.env_id} {self.name} seed {self.seed}"


def plan(
    root: Path, ids: Sequence[str], policies: Sequence[str], seeds: Sequence[int]
) -> list[Run]:
    """The runs in priority order: seed by seed, id by id, policy by policy."""
    return [Run(root, i, p, s) for s in seeds for i in ids for p in policies]


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.tracking_train", __doc__, out="runs/tracking")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="train seeds")
    parser.add_argument(
        "--timesteps", type=int, default=None, help="env steps per run (default: the YAML's)"
    )
    parser.add_argument("--ids", nargs="+", default=list(TRACKING_IDS), choices=TRACKING_IDS)
    parser.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES), choices=LEARNED)
    parser.add_argument("--workers", type=int, default=2, help="runs at a time")
    args = parser.parse_args(argv)
    if args.workers < 1 or (args.timesteps is not None and args.timesteps < 1):
        parser.error("--workers and --timesteps must be at least 1")
    if any(s < 0 for s in args.seeds):
        parser.error("--seeds must be at least 0")
    root = Path(args.out)
    runs = plan(root, args.ids, args.policies, args.seeds)
    todo = [r for r in runs if not r.done(args.timesteps)]
    print(f"{len(runs)} runs, {len(runs) - len(todo)} done, {len(todo)} to train", flush=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # small networks: one thread per process
    active: list[tuple[Run, subprocess.Popen, float]] = []
    finished: list[dict] = []
    while todo or active:
        while todo and len(active) < args.workers:
            run = todo.pop(0)
            run.folder.mkdir(parents=True, exist_ok=True)
            log = (run.folder / "train.log").open("a")
            proc = subprocess.Popen(
                run.command(args.timesteps), stdout=log, stderr=subprocess.STDOUT, env=env
            )
            active.append((run, proc, time.monotonic()))
            print(f"started {run}", flush=True)
        time.sleep(2)
        for item in list(active):
            run, proc, t0 = item
            if proc.poll() is None:
                continue
            active.remove(item)
            minutes = (time.monotonic() - t0) / 60
            finished.append({"run": str(run), "rc": proc.returncode, "minutes": minutes})
            print(f"{'finished' if proc.returncode == 0 else 'FAILED'} {run} ({minutes:.1f} min)")
            status = {"finished": finished, "left": [str(r) for r in todo]}
            atomic_write_bytes(root / "status.json", json.dumps(status, indent=1).encode())
    return 0 if all(f["rc"] == 0 for f in finished) else 1


if __name__ == "__main__":
    raise SystemExit(main())

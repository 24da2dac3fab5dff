"""Predictive tracking: every head policy, every trained seed, on the same seeded episodes of
each tracking id.

    python -m benchmarks.tracking [--quick] [--out reports/] [--episodes N]
        [--vision render|analytic] [--runs runs/tracking] [--ids ID ...] [--ship]
        [--policies NAME ...] [--merge tracking.json] [--no-gif] [--checkpoint final|best]

Policies (:mod:`nao_observe_env.policies.tracking`): ``p_centroid`` (proportional control on
the detected centroid), ``p_forward`` (the same on the forward model's next-step
prediction), ``ppo`` / ``ppo_forward`` / ``sac`` / ``sac_forward`` (plain vs forward-model
observation), and the memory baselines ``recurrent_ppo`` (an LSTM) and ``ppo_stack`` (the
last K observations). With ``--runs`` (the folder of ``python -m benchmarks.tracking_train``)
every seed found there is evaluated; otherwise each shipped policy (one seed). ``--ship``
copies each policy's median seed (by hidden error) into the package. Episode seeds start at
30000 (never used in training or in choosing anything).

``--checkpoint best`` evaluates each run's ``best_model.zip`` (the checkpoint at the best mean
reward on the learning curve's development episodes) instead of its final model; it works
without ``--ship`` and ``--merge``, and ``meta["checkpoint"]`` records it.

``--policies`` evaluates only the policies named. With ``--merge PREVIOUS`` (a tracking.json
of the same episodes and vision) every other policy's row, on every id, is kept from
PREVIOUS, so retraining one policy does not need every other policy's run folders again. A
kept row is checked first: its median seed (the shipped policy, or the controller) is run
again on the same episodes and must give the stored numbers; otherwise the merge is refused
(the episodes, the env or the policy changed since PREVIOUS was written). A learned row
whose median seed the package does not ship (it ships another run, e.g. a longer one that
``--ship`` kept) cannot be re-run; it is kept and listed as unchecked. A learned policy
named in ``--policies`` without seeds in ``--runs`` keeps its row too. An id not in
``--ids`` keeps its rows (checked) and its figures, copied from PREVIOUS's folder.

Metrics, from the TRUE ball position:

- ``visible_px``: mean distance (px at 160x120) of the ball from the image centre while it
  is visible;
- ``hidden_deg``: mean angle between the camera's optical axis and the true ball direction
  while the ball is hidden;
- ``hidden_end_deg``: that angle at the last hidden step of each occlusion;
- ``reacquire_steps``: steps from the ball's reappearance until it is on target (|e| < 0.1,
  e the ball's offset from the centre in half-image units), averaged over reappearances (an
  episode's end counts as reacquired then);
- ``anticipation``: the share of reappearances whose first visible step is already on
  target (von Hofsten's measure of predictive tracking);
- ``on_target``: share of all steps with |e| < 0.1.

Each is also given as the IQM over seeds x episodes with a 95 % stratified bootstrap
interval (:mod:`benchmarks.common.rl_stats`).

Each id also gets its floors (:mod:`benchmarks.common.floors`), two privileged references
on the same episodes: the controller of ``p_forward`` aimed at the ball's true next position
(``oracle_next``) and at its next position without the presenter's noise (``oracle_curve``, a
perfect model of the movement); an id whose movements are held-out members of a family also
gets ``family_gaussian`` and ``family_kinds``, aimed where a linear-Gaussian model of the
forward model's training recordings (one Gaussian, or one per kind of curve) expects the ball
from the visible history alone. The report sets the hidden goal's target beside
``oracle_curve`` and the better of the family references.

Writes ``tracking.json``: ``{"ids": {ID: {"policies": {name: {metrics..., "train_minutes",
"env_steps", "seeds": [...], "iqm": {...}, "ci95": {...}}}, "episodes": n, "goals": {...},
"floors": {"oracle_next" | "oracle_curve" | "family_gaussian" | "family_kinds": {metrics...,
"iqm": {...}, "ci95": {...}}}}},
"policies", "episodes", "train_minutes", "goals", "meta"}`` (the top-level ``policies`` ...
``goals`` are ``NaoObserveTracking-v0``'s, as before), ``tracking.md``, and per id (prefix
``tracking_`` for ``NaoObserveTracking-v0``, ``tracking_long_`` for the long id)
``gaze.png``, ``learning.png`` and ``ppo_forward.gif`` (not with ``--no-gif``), and
``tracking_iqm.png``. Each seed's record keeps the command that trained it (``command``,
from its ``run.json``) and ``meta["command"]`` the one that wrote the report.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.episodes import metrics, run_episode
from benchmarks.common.floors import FAMILY_PRIVILEGES, FAMILY_REFERENCES, floors
from benchmarks.common.report import COUNTS, Report, machine_meta, md_table, plt, write_gif
from benchmarks.common.rl_stats import iqm_table
from hpcommon.checks import check_choice
from hpcommon.files import atomic_write_bytes
from hpcommon.options import command_line, command_parser
from hpcommon.progress import progress_bar
from nao_observe_env.policies.tracking import (
    ENV_ID,
    LEARNED,
    LONG_ENV_ID,
    POLICIES,
    TRACKING_IDS,
    forward_model_for,
    forward_recognition_for,
    load_policy,
    make_tracking_env,
    policy_metadata,
    policy_path,
    uses_forward_model,
)
from nao_observe_env.training.pretrain import env_settings
from nao_observe_env.wrappers.pretrained import find_forward_model

__all__ = [
    "FIRST_SEED",
    "METRICS",
    "check_previous",
    "evaluate",
    "figures",
    "goals",
    "main",
    "markdown",
    "run",
    "sources",
]

FIRST_SEED = 30_000
#: The per-episode metrics (keys of every result).
METRICS: tuple[str, ...] = (
    "visible_px",
    "hidden_deg",
    "hidden_end_deg",
    "reacquire_steps",
    "anticipation",
    "on_target",
)
#: The memory baselines the forward-model policy is judged against.
MEMORY_BASELINES: tuple[str, ...] = ("recurrent_ppo", "ppo_stack")
#: The hidden goal: ``ppo_forward``'s hidden IQM at most this times the better baseline's.
HIDDEN_GOAL_RATIO = 0.5
_PREFIX = {ENV_ID: "", LONG_ENV_ID: "long_"}
#: Which file of a finished run is evaluated (``--checkpoint``): the final model, or the
#: checkpoint saved at the best mean reward on the learning curve's development episodes.
CHECKPOINTS: dict[str, str] = {"final": "final_model.zip", "best": "best_model.zip"}


def sources(
    env_id: str, runs: str | Path | None = None, checkpoint: str = "final"
) -> dict[str, list[dict[str, Any]]]:
    """What to evaluate for each policy on ``env_id``: ``{name: [{"seed", "path", "record",
    "folder"}]}``. A controller has one entry without a path; a learned policy has every
    finished seed under ``runs/ENV_ID/NAME/seed*/`` or, when there are none, its shipped
    policy (left out when neither exists).

    :param checkpoint: A key of :data:`CHECKPOINTS`: the file of each finished run to
        evaluate (``"best"``: its ``best_model.zip``; a run without one is left out).
    """
    filename = CHECKPOINTS[check_choice("checkpoint", checkpoint, tuple(CHECKPOINTS))]
    found: dict[str, list[dict[str, Any]]] = {}
    for name in POLICIES:
        if name not in LEARNED:
            found[name] = [{"seed": None, "path": None, "record": {}, "folder": None}]
            continue
        entries = []
        if runs is not None:
            for folder in sorted(Path(runs, env_id, name).glob("seed*")):
                zip_path, record = folder / filename, folder / "run.json"
                # a finished run has its final model and record, whichever file is evaluated
                if all(f.is_file() for f in (folder / CHECKPOINTS["final"], zip_path, record)):
                    data = json.loads(record.read_text())
                    seed = data.get("seed")
                    entries.append(
                        {"seed": seed, "path": zip_path, "record": data, "folder": folder}
                    )
        if not entries and policy_path(name, env_id).exists():
            data = policy_metadata(name, env_id)
            entries.append({"seed": data.get("seed"), "path": None, "record": data, "folder": None})
        if entries:
            found[name] = entries
    return found


def evaluate(
    name: str,
    entry: dict[str, Any],
    env_id: str,
    n: int,
    vision: str,
    frames: list | None = None,
) -> list[dict[str, np.ndarray]]:
    """``n`` seeded episodes (from :data:`FIRST_SEED`) of one policy seed."""
    if entry["path"] is not None:
        policy = load_policy(entry["path"])
    else:
        policy = load_policy(name, env_id)
    stack = entry["record"].get("frame_stack") if name == "ppo_stack" else None
    # a run's seed runs with the forward model its own record names (the shipped one's may
    # differ), checked against the weights it records
    record = entry["record"] if entry["path"] else None
    model = forward_model_for(name, env_id, record)
    env = make_tracking_env(
        name,
        env_id,
        frame_stack=stack,
        forward_model=model,
        recognition=forward_recognition_for(name, env_id, record),
        vision=vision,
        render_mode="rgb_array",
    )
    try:
        return [
            run_episode(policy, env, FIRST_SEED + i, frames if i == 0 else None) for i in range(n)
        ]
    finally:
        env.close()


def _summary(name: str, entries: list[dict[str, Any]], per_seed: list[list[dict]]) -> dict:
    """One policy's result: pooled metrics, per-seed metrics, IQM and 95 % intervals."""
    seeds = []
    for entry, episodes in zip(entries, per_seed, strict=True):
        record = entry["record"]
        seeds.append(
            {
                "seed": entry["seed"],
                **metrics(episodes),
                "train_minutes": float(record.get("train_minutes") or 0.0),
                "env_steps": int(record.get("timesteps") or 0),
                "command": record.get("command"),  # what trained this seed (None: unknown)
            }
        )
        curve = _curves(entry)
        if curve:  # kept so that a later --merge can draw this seed's learning
            seeds[-1]["learning_curve"] = {k: curve[k] for k in ("timesteps", "hidden_deg")}
    pooled = metrics([ep for episodes in per_seed for ep in episodes])
    each = [[metrics([ep]) for ep in episodes] for episodes in per_seed]  # once per episode
    iqm, ci = iqm_table({key: np.array([[m[key] for m in row] for row in each]) for key in METRICS})
    order = np.argsort([s["hidden_deg"] for s in seeds], kind="stable")
    median = int(order[(len(order) - 1) // 2])
    return {
        **pooled,
        "train_minutes": float(np.mean([s["train_minutes"] for s in seeds])),
        "env_steps": int(np.mean([s["env_steps"] for s in seeds])),
        "seeds": seeds,
        "iqm": iqm,
        "ci95": ci,
        "median_seed": seeds[median]["seed"],
        "_median_index": median,
    }


def _best_memory(results: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The memory baseline's row with the lowest hidden IQM (``None`` if none was run)."""
    baselines = [results[b] for b in MEMORY_BASELINES if b in results]
    return min(baselines, key=lambda r: r["iqm"]["hidden_deg"]) if baselines else None


def goals(env_id: str, results: dict[str, dict[str, Any]]) -> dict[str, bool]:
    """The issue's goals for one id, where the policies they compare were evaluated:
    ``ppo_forward``'s hidden IQM at most half the better memory baseline's with the 95 %
    intervals apart, its visible IQM at most 1.1x the better baseline's, and (long id) its
    anticipation at least 0.9."""
    if "ppo_forward" not in results:
        return {}
    f = results["ppo_forward"]
    found = {}
    best_hidden = _best_memory(results)
    if best_hidden:
        best_visible = min(
            results[b]["iqm"]["visible_px"] for b in MEMORY_BASELINES if b in results
        )
        found["hidden_iqm_le_half_memory"] = (
            f["iqm"]["hidden_deg"] <= HIDDEN_GOAL_RATIO * best_hidden["iqm"]["hidden_deg"]
        )
        found["hidden_ci_apart"] = f["ci95"]["hidden_deg"][1] < best_hidden["ci95"]["hidden_deg"][0]
        found["visible_le_1.1_memory"] = f["iqm"]["visible_px"] <= 1.1 * best_visible
    if env_id == LONG_ENV_ID:
        found["anticipation_ge_0.9"] = f["iqm"]["anticipation"] >= 0.9
    return found


def check_previous(previous: dict[str, Any], n: int, vision: str) -> None:
    """Refuse to merge with a tracking.json of other episodes or checkpoints: its episode
    count, vision and first episode seed must be this run's, and its rows final models (a
    merge keeps only those: :func:`run`).

    :raises ValueError: naming what differs.
    """
    if not (
        isinstance(previous, dict)
        and isinstance(previous.get("ids"), dict)
        and isinstance(previous.get("meta"), dict)
    ):
        raise ValueError("the file to merge is not a tracking.json: it has no 'ids' and 'meta'")
    meta = previous["meta"]
    theirs = {"episodes": previous.get("episodes"), "vision": meta.get("vision"),
              "first_seed": meta.get("first_seed"),
              "checkpoint": meta.get("checkpoint", "final")}  # fmt: skip
    ours = {"episodes": n, "vision": vision, "first_seed": FIRST_SEED, "checkpoint": "final"}
    differ = [f"{k} {theirs[k]!r} (this run: {ours[k]!r})" for k in ours if theirs[k] != ours[k]]
    if differ:
        raise ValueError(
            "the file to merge was made on other episodes, its rows cannot be kept: "
            + ", ".join(differ)
        )
    for env_id, part in previous["ids"].items():
        if env_id not in TRACKING_IDS:
            raise ValueError(f"the file to merge has an id this benchmark does not run: {env_id}")
        unknown = sorted(set(part.get("policies", {})) - set(POLICIES))
        if unknown:
            raise ValueError(f"the file to merge has policies that no longer exist: {unknown}")


def _kept(
    name: str, row: dict[str, Any], env_id: str, n: int, vision: str, gif: bool = True
) -> tuple[dict[str, Any], list[dict[str, np.ndarray]], list, bool]:
    """Check a row kept from an earlier run: its median seed, run again on the same ``n``
    episodes, must give the numbers stored for it.

    A learned policy's median seed is re-run from the package, so it can be checked only
    where the package ships that run (same seed and env steps). The package can ship another
    run (e.g. ``--ship`` keeps a longer-trained policy over a shorter median seed); such a
    row is kept unchecked, and its one episode for the figures is the shipped run's.

    :return: The entry that was run (as :func:`sources` gives it), its episodes, for
        ``ppo_forward`` the first episode's frames (none without ``gif``), and whether the
        row was checked.
    :raises ValueError: where the row has no result for its median seed, a learned policy is
        not shipped at all, or the numbers differ.
    """
    seed = row.get("median_seed")
    stored = next((s for s in row.get("seeds", []) if s.get("seed") == seed), None)
    if stored is None:
        raise ValueError(f"{env_id} {name}: the kept row has no result for its median seed {seed}")
    record: dict[str, Any] = {}
    if name in LEARNED:
        if not policy_path(name, env_id).exists():
            raise ValueError(f"{env_id} {name}: no shipped policy to check the kept row with")
        record = policy_metadata(name, env_id)
    checked = name not in LEARNED or (
        record.get("seed") == seed and int(record.get("timesteps") or 0) == stored["env_steps"]
    )
    entry = {"seed": record.get("seed", seed), "path": None, "record": record, "folder": None}
    frames: list | None = [] if gif and name == "ppo_forward" else None
    episodes = evaluate(name, entry, env_id, n if checked else 1, vision, frames)
    now = metrics(episodes)
    for key in METRICS if checked else ():
        was = np.nan if stored.get(key) is None else float(stored[key])  # JSON's null is NaN
        if not np.isclose(now[key], was, rtol=1e-6, atol=1e-9, equal_nan=True):
            raise ValueError(
                f"{env_id} {name} seed {seed}: {key} is {now[key]:.6g} on the same episodes, "
                f"but the file to merge says {was:.6g}; the env, the episodes or the "
                f"policy changed since it was written, so evaluate {name} again (--policies)"
            )
    return entry, episodes, frames or [], checked


def _example_label(name: str, entry: dict[str, Any], unchecked: bool) -> str:
    """The gaze figure's name for a policy's episode: an unchecked kept row's episode is the
    shipped run's, and says so."""
    if not unchecked:
        return name
    steps = int(entry["record"].get("timesteps") or 0)
    return f"{name} (shipped: seed {entry['seed']}, {steps / 1000:.0f}k)"


def _curve_list(entries: list[dict[str, Any]], row: dict[str, Any] | None = None) -> list[dict]:
    """The learning curves to draw for one policy: each seed's, as stored in a kept ``row``
    or else from the runs' records (a row kept from a file without them: its median seed's)."""
    stored = [s["learning_curve"] for s in (row or {}).get("seeds", []) if "learning_curve" in s]
    return stored or [c for c in (_curves(e) for e in entries) if c]


def _kept_rows(
    env_id: str,
    keep: dict[str, dict[str, Any]],
    n: int,
    vision: str,
    date: str | None,
    gif: bool = True,
) -> tuple[dict[str, dict], dict[str, list], dict[str, dict], list, list[str]]:
    """Each kept row of one id, checked (:func:`_kept`).

    :param date: When the merged file was written: a row's ``evaluated`` where it has none
        (a row kept through several merges keeps its own).
    :return: The rows, the entries that were run, each one's first episode, ``ppo_forward``'s
        frames (if it was kept) and the names kept unchecked.
    """
    results, entries, shown, frames, unchecked = {}, {}, {}, [], []
    for name in progress_bar(list(keep), desc=f"checking {env_id}'s kept rows"):
        entry, episodes, record, checked = _kept(name, keep[name], env_id, n, vision, gif)
        entries[name] = [entry]
        results[name] = {**keep[name], "evaluated": keep[name].get("evaluated") or date}
        shown[name], frames = episodes[0], record or frames
        if not checked:
            unchecked.append(name)
    return results, entries, shown, frames, unchecked


def _evaluated_rows(
    env_id: str, found: dict[str, list[dict[str, Any]]], n: int, vision: str, gif: bool = True
) -> tuple[dict[str, dict], dict[str, dict], list]:
    """Every seed of each policy in ``found`` (as :func:`sources` gives them) on one id.

    :return: The rows (:func:`_summary`), each policy's first episode of its median seed, and
        that episode's frames for ``ppo_forward`` (none without ``gif``).
    """
    jobs = [(name, i) for name, entries in found.items() for i in range(len(entries))]
    per_seed: dict[str, list] = {name: [] for name in found}
    first_frames: dict[tuple[str, int], list] = {}
    for name, i in progress_bar(jobs, desc=f"tracking {env_id}"):
        record = [] if gif and name == "ppo_forward" else None
        per_seed[name].append(evaluate(name, found[name][i], env_id, n, vision, record))
        if record is not None:
            first_frames[(name, i)] = record
    results, shown, frames = {}, {}, []
    for name, entries in found.items():
        results[name] = _summary(name, entries, per_seed[name])
        median = results[name].pop("_median_index")
        shown[name] = per_seed[name][median][0]
        frames = first_frames.get((name, median), frames)
    return results, shown, frames


def run(
    n: int,
    vision: str = "render",
    quick: bool = False,
    *,
    runs: str | Path | None = None,
    ids: Sequence[str] = TRACKING_IDS,
    policies: Sequence[str] | None = None,
    previous: dict[str, Any] | None = None,
    gif: bool = True,
    checkpoint: str = "final",
) -> dict[str, Any]:
    """Every policy (and seed) on ``n`` seeded episodes of each id: the payload of
    tracking.json.

    :param policies: Evaluate only these (default: all).
    :param previous: A tracking.json payload (see :func:`check_previous`) whose rows are kept,
        each checked (:func:`_kept`), for every policy and id this run does not evaluate.
    :param gif: Whether to record ``ppo_forward``'s frames for the GIF (rendering each step).
    :param checkpoint: Which file of each run in ``runs`` to evaluate (:data:`CHECKPOINTS`).
        A kept row is checked against the shipped (final) model, so ``"best"`` cannot merge.
    :return: The payload, with ``_examples`` (per id, each policy's first episode of its
        median seed), ``_frames`` (per id, that episode of ``ppo_forward``), ``_curves``
        (per id and policy, the learning curves) and ``_sources`` (per id, what was
        evaluated or kept) for :func:`figures` and ``--ship``; not JSON, :func:`main` drops
        them before writing.
    """
    t0 = time.perf_counter()
    check_choice("checkpoint", checkpoint, tuple(CHECKPOINTS))
    if previous is not None:
        if checkpoint != "final":
            raise ValueError(
                f"checkpoint {checkpoint!r} cannot merge: kept rows are checked against the "
                "shipped final models"
            )
        check_previous(previous, n, vision)
    stored_ids = previous["ids"] if previous is not None else {}
    previous_date = previous["meta"].get("date") if previous is not None else None
    out: dict[str, Any] = {}
    examples: dict[str, dict] = {}
    frames: dict[str, list] = {}
    curves: dict[str, dict] = {}
    found_all: dict[str, dict] = {}
    kept_all: dict[str, list[str]] = {}
    unchecked_all: dict[str, list[str]] = {}
    every_id = [*ids, *(i for i in stored_ids if i not in ids)]
    rank = {env_id: k for k, env_id in enumerate(TRACKING_IDS)}
    for env_id in sorted(every_id, key=lambda i: rank.get(i, len(rank))):  # the ids' own order
        found = sources(env_id, runs, checkpoint) if env_id in ids else {}
        if policies is not None:
            found = {name: e for name, e in found.items() if name in policies}
        stored = stored_ids.get(env_id, {})
        for name in [k for k in found if k in LEARNED and k in stored.get("policies", {})]:
            if not any(e["folder"] for e in found[name]):  # the shipped fallback: keep the row
                del found[name]
        keep = {k: r for k, r in stored.get("policies", {}).items() if k not in found}
        # the kept rows first: a refused merge fails before the long evaluation
        results, entries, shown, frames[env_id], unchecked = _kept_rows(
            env_id, keep, n, vision, previous_date, gif
        )
        new, new_shown, new_frames = _evaluated_rows(env_id, found, n, vision, gif)
        results.update(new)
        shown.update(new_shown)
        frames[env_id] = new_frames or frames[env_id]
        entries.update(found)
        order = [name for name in POLICIES if name in results]
        results = {name: results[name] for name in order}
        examples[env_id] = {
            _example_label(name, entries[name][0], name in unchecked): shown[name] for name in order
        }
        curves[env_id] = {}
        for name in order:
            # an unchecked row's shipped run is none of its seeds: only stored curves are drawn
            drawn = _curve_list([] if name in unchecked else entries[name], keep.get(name))
            alone = name in keep and not any("learning_curve" in s for s in keep[name]["seeds"])
            curves[env_id][f"{name}, median seed" if alone and drawn else name] = drawn
        found_all[env_id], kept_all[env_id] = {k: entries[k] for k in order}, list(keep)
        if unchecked:
            unchecked_all[env_id] = unchecked
        setting = _setting(env_id, found)
        for key in ("forward_models", "memory"):
            kept_setting = {k: v for k, v in stored.get(key, {}).items() if k in keep}
            merged = {**kept_setting, **setting[key]}
            setting[key] = {k: merged[k] for k in order if k in merged}
        out[env_id] = {
            "policies": results,
            "episodes": n,
            "goals": goals(env_id, results),
            **setting,
        }
        # the floors depend on the episodes only: run for an evaluated id, else kept
        found_floors = floors(env_id, n, FIRST_SEED) if env_id in ids else stored.get("floors")
        if found_floors:
            out[env_id]["floors"] = found_floors
    main_id = out.get(ENV_ID, {"policies": {}, "goals": {}})
    meta = {
        **machine_meta(),
        "vision": vision,
        "first_seed": FIRST_SEED,
        "runs": None if runs is None else str(runs),
        "checkpoint": checkpoint,
        "seconds": time.perf_counter() - t0,
        "mode": "quick" if quick else "full",
        "policies": None if policies is None else list(policies),  # None: every policy
    }
    for part in out.values():
        for result in part["policies"].values():
            result.setdefault("evaluated", meta["date"])
    if previous is not None:
        meta["merged"] = {
            "date": previous["meta"].get("date"),
            "runs": previous["meta"].get("runs"),
            "kept": {env_id: names for env_id, names in kept_all.items() if names},
            "unchecked": unchecked_all,
            "whole": [i for i in stored_ids if i not in ids],  # rows and figures kept
            "earlier": previous["meta"].get("merged"),  # where PREVIOUS kept rows, if it did
        }
    return {
        "ids": out,
        "policies": main_id["policies"],
        "episodes": n,
        "train_minutes": {
            name: r["train_minutes"] for name, r in main_id["policies"].items() if name in LEARNED
        },
        "goals": main_id["goals"],
        "meta": meta,
        "_examples": examples,
        "_frames": frames,
        "_curves": curves,
        "_sources": found_all,
    }


def _setting(env_id: str, found: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """What an id's episodes show and which forward models its policies ran with:
    ``movements`` (the env's primitives), ``forward_models`` (policy -> the checkpoint
    files of its seeds; ``p_forward`` the wrapper's default for the id, which also serves a run
    whose record names no file) and ``memory`` (the memory baselines' sizes as their seeds'
    records say: ``ppo_stack``'s K, ``recurrent_ppo``'s minibatch)."""
    settings = env_settings(env_id, {"vision": "analytic"})
    default = find_forward_model(settings).name
    # a run whose record names no file is evaluated with the id's default
    unnamed = f"{default} (the default: the record names none)"
    models: dict[str, list[str]] = {}
    for name, entries in found.items():
        if name == "p_forward":
            models[name] = [default]
        elif name in LEARNED and uses_forward_model(name):
            files = {str(e["record"].get("forward_model_file") or unnamed) for e in entries}
            models[name] = sorted(files)
    memory: dict[str, dict[str, list[int]]] = {}
    for name, key, source in (
        ("ppo_stack", "frame_stack", None),
        ("recurrent_ppo", "batch_size", "hyperparams"),
    ):
        records = [e["record"] for e in found.get(name, [])]
        values = {((r.get(source) or {}) if source else r).get(key) for r in records}
        if values - {None}:
            memory[name] = {key: sorted(int(v) for v in values - {None})}
    return {"movements": list(settings.primitives), "forward_models": models, "memory": memory}


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _movements(names: Sequence[str]) -> str:
    """The movements of an id in a few words: all names when few, else count and range."""
    if len(names) <= 4:
        return ", ".join(f"`{n}`" for n in names)
    return f"{len(names)} movements, `{names[0]}` to `{names[-1]}`"


def _gaze_figure(report: Report, env_id: str, examples: dict[str, dict[str, np.ndarray]]) -> str:
    fig, axes = plt.subplots(len(examples), 1, figsize=(10, 2.1 * len(examples)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (name, ep) in zip(axes, examples.items(), strict=True):
        t = np.arange(len(ep["gaze"])) * 0.2
        ax.plot(t, ep["ball"], "k-", lw=1, label="ball direction")
        ax.plot(t, ep["gaze"], "C0-", lw=1.2, label="gaze (optical axis)")
        h = ep["hidden"]
        for start in np.flatnonzero(h & ~np.r_[False, h[:-1]]):
            end = start + int(np.argmax(~h[start:])) if (~h[start:]).any() else len(h)
            ax.axvspan(start * 0.2, end * 0.2, color="0.9", zorder=0)
        ax.set_ylabel(f"{name}\nazimuth (deg, left +)")
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time (s); grey: ball hidden")
    fig.suptitle(f"{env_id}: gaze and ball direction over one episode (same seed for every policy)")
    return report.figure(fig, f"{_PREFIX[env_id]}gaze")


def _curves(entry: dict[str, Any]) -> dict[str, list] | None:
    curve = entry["record"].get("learning_curve") or {}
    return curve if curve.get("hidden_deg") else None


def _learning_figure(report: Report, env_id: str, curves: dict[str, list[dict]]) -> str:
    """Hidden-phase error on the development episodes against env steps: the mean over seeds
    and the band from the best to the worst seed."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    drawn = False
    for name, seed_curves in curves.items():
        if not seed_curves:
            continue
        length = min(len(c["timesteps"]) for c in seed_curves)
        steps = np.array(seed_curves[0]["timesteps"][:length])
        values = np.array([c["hidden_deg"][:length] for c in seed_curves], dtype=float)
        policy = name.split(",")[0]  # a kept row's curve may be "NAME, median seed"
        colour = f"C{POLICIES.index(policy) % 10}"  # a policy's colour in every report
        label = f"{name} ({_seeds(len(seed_curves))})"
        ax.plot(steps, values.mean(0), color=colour, label=label)
        if len(seed_curves) > 1:
            ax.fill_between(steps, values.min(0), values.max(0), color=colour, alpha=0.2)
        drawn = True
    ax.set_xlabel("env steps")
    ax.xaxis.set_major_formatter(COUNTS)
    ax.set_ylabel("hidden-phase gaze error (deg)")
    ax.set_title(f"{env_id}: learning (development episodes; band: seeds' range)", fontsize=9)
    if drawn:
        ax.legend(fontsize=8)
    return report.figure(fig, f"{_PREFIX[env_id]}learning")


def _iqm_figure(report: Report, payload: dict[str, Any]) -> str:
    """Hidden-phase error IQM with its 95 % interval, per policy and id."""
    ids = list(payload["ids"])
    fig, axes = plt.subplots(1, len(ids), figsize=(5.2 * len(ids), 3.6), squeeze=False)
    for ax, env_id in zip(axes[0], ids, strict=True):
        results = payload["ids"][env_id]["policies"]
        names = list(results)
        points = np.array([results[n]["iqm"]["hidden_deg"] for n in names])
        bounds = np.array([results[n]["ci95"]["hidden_deg"] for n in names])
        err = np.abs(np.stack([points - bounds[:, 0], bounds[:, 1] - points]))
        colours = ["C3" if n.endswith("_forward") else "C0" for n in names]
        ax.barh(names, points, xerr=err, color=colours, capsize=3)
        ax.invert_yaxis()
        ax.set_xlabel("hidden-phase error, IQM (deg); red: with the forward model")
        ax.set_title(env_id, fontsize=9)
    fig.suptitle("IQM over seeds x episodes, 95 % stratified bootstrap interval", fontsize=10)
    return report.figure(fig, "iqm")


def _figure_files(env_id: str) -> dict[str, str]:
    """The figure files :func:`figures` writes for one id, by key."""
    stem = f"tracking_{_PREFIX[env_id]}"
    return {
        f"{env_id}:gaze": f"{stem}gaze.png",
        f"{env_id}:learning": f"{stem}learning.png",
        f"{env_id}:gif": f"{stem}ppo_forward.gif",
    }


def figures(
    report: Report,
    payload: dict[str, Any],
    previous_dir: str | Path | None = None,
    gif: bool = True,
) -> dict[str, str]:
    """Per id the gaze, learning and (where ``ppo_forward`` ran) GIF files, keyed
    ``"ID:gaze"``, ``"ID:learning"``, ``"ID:gif"``, and ``"iqm"``; needs the payload's
    private keys.

    :param previous_dir: The folder of the merged tracking.json (default: ``report``'s): an
        id this run did not evaluate (every row kept) keeps its figures from there, copied
        where ``report`` writes elsewhere.
    :raises FileNotFoundError: where such an id's figure is not there.
    """
    names = {}
    whole = payload["meta"].get("merged", {}).get("whole", [])
    for env_id in payload["ids"]:
        if env_id in whole:
            for key, file in _figure_files(env_id).items():
                if key.endswith(":gif") and not gif:
                    continue
                target, source = report.out / file, Path(previous_dir or report.out) / file
                if not source.is_file():
                    if key.endswith(":gif"):  # an id without ppo_forward has none
                        continue
                    raise FileNotFoundError(f"{env_id} is kept whole, but {source} is missing")
                if source.resolve() != target.resolve():
                    atomic_write_bytes(target, source.read_bytes())
                names[key] = file
            continue
        names[f"{env_id}:gaze"] = _gaze_figure(report, env_id, payload["_examples"][env_id])
        names[f"{env_id}:learning"] = _learning_figure(report, env_id, payload["_curves"][env_id])
        if gif and payload["_frames"][env_id]:
            path = report.out / _figure_files(env_id)[f"{env_id}:gif"]
            write_gif(path, payload["_frames"][env_id])
            names[f"{env_id}:gif"] = path.name
    names["iqm"] = _iqm_figure(report, payload)
    return names


def _ci(result: dict[str, Any], key: str, digits: int) -> str:
    """The IQM with its interval; a single seed's interval (resampling one run) is only the
    point, so it is left out. A floor has no seeds: its interval is over the episodes."""
    point = f"{result['iqm'][key]:.{digits}f}"
    if "seeds" in result and len(result["seeds"]) < 2:
        return point
    lo, hi = result["ci95"][key]
    return f"{point} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _kept_text(merged: dict[str, Any], env_id: str, results: dict[str, Any]) -> list[str]:
    """The report's lines on an id's rows kept by ``--merge`` (none where it kept none)."""
    kept = merged.get("kept", {}).get(env_id)
    if not kept:
        return []
    whole = env_id in merged.get("whole", [])
    unchecked = merged.get("unchecked", {}).get(env_id, [])
    checked = [k for k in kept if k not in unchecked]
    dates: dict[str, list[str]] = {}
    for name in kept:
        dates.setdefault(results[name].get("evaluated") or merged["date"], []).append(name)
    runs = "; ".join(
        f"the run of {date}" + ("" if whole and len(dates) == 1 else ": ")
        + ("" if whole and len(dates) == 1 else ", ".join(f"`{k}`" for k in names))
        for date, names in dates.items()
    )  # fmt: skip
    text = f"Every row and figure kept from {runs}" if whole else f"Kept from {runs}"
    if checked:
        text += (
            ". Checked: " + ", ".join(f"`{k}`" for k in checked) + " (the median seed, run "
            "again on the same episodes, gave the stored numbers)"
        )
    if unchecked:
        text += (
            ". Not checked: " + ", ".join(f"`{k}`" for k in unchecked) + " (the package ships "
            "another run of them, so the row's own seeds cannot be run again"
            + ("" if whole else "; their gaze panel shows the shipped run")
            + ("" if whole or "ppo_forward" not in unchecked else ", and so does the GIF")
            + ")"
        )
    if not whole:
        text += (
            ". The learning figure shows a kept row's stored per-seed curves, or its median "
            "seed's alone where the earlier file stored none"
        )
    return [text + ".", ""]


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of tracking.md; ``figs`` as :func:`figures` returns them."""
    meta = payload["meta"]
    lines = [
        "# Predictive tracking",
        "",
        f"{payload['episodes']} seeded episodes per policy and seed (seeds from {FIRST_SEED}, "
        f"{meta['vision']} vision), {meta['date']}. *visible*: px of the ball from the image "
        "centre while seen; *hidden*: angle (deg) between the optical axis and the true ball "
        "while hidden, and at the last hidden step of each occlusion; *reacquire*: steps from "
        "reappearance to |e| < 0.1; *anticipation*: share of reappearances already at "
        "|e| < 0.1; *on target*: share of steps with |e| < 0.1. IQM over seeds x episodes "
        "with its 95 % stratified bootstrap interval (a single seed has no interval).",
        "",
    ]
    if meta.get("command"):
        lines += [
            f"Made by `{meta['command']}`; the command that trained each seed is its "
            "`command` in tracking.json.",
            "",
        ]
    if meta.get("checkpoint", "final") == "best":
        lines += [
            "Each seed is its run's `best_model.zip` (`--checkpoint best`): the checkpoint at "
            "the best mean reward on the learning curve's development episodes, not the final "
            "model. Env steps and minutes are the whole run's.",
            "",
        ]
    if meta.get("policies") is not None and "merged" not in meta:
        named = ", ".join(f"`{name}`" for name in meta["policies"])
        lines += [f"Only {named} were evaluated (`--policies`); the others are left out.", ""]
    for env_id, part in payload["ids"].items():
        results = part["policies"]
        rows = [
            [
                name,
                len(r["seeds"]),
                _ci(r, "hidden_deg", 2),
                _ci(r, "visible_px", 2),
                f"{r['iqm']['hidden_end_deg']:.2f}",
                f"{r['iqm']['reacquire_steps']:.2f}",
                _ci(r, "anticipation", 2),
                f"{r['iqm']['on_target']:.3f}",
                f"{r['env_steps'] / 1000:.0f}k" if name in LEARNED else "-",
                f"{r['train_minutes']:.1f}" if name in LEARNED else "-",
            ]
            for name, r in results.items()
        ]
        lines += [f"## {env_id}", ""]
        lines += _kept_text(meta.get("merged", {}), env_id, results)
        if "movements" in part:
            models = "; ".join(
                f"`{name}`: {', '.join(f'`{f}`' for f in files)}"
                for name, files in part["forward_models"].items()
            )
            words = {"frame_stack": "K =", "batch_size": "minibatch"}
            memory = "; ".join(
                f"`{name}`: {words[key]} {', '.join(map(str, values))}"
                for name, sizes in part.get("memory", {}).items()
                for key, values in sizes.items()
            )
            lines += [
                f"Movements: {_movements(part['movements'])}. Forward models: {models}."
                + (f" Memory baselines: {memory}." if memory else ""),
                "",
            ]
        lines += [
            md_table(
                [
                    "policy",
                    "seeds",
                    "hidden (deg)",
                    "visible (px)",
                    "last hidden step (deg)",
                    "reacquire (steps)",
                    "anticipation",
                    "on target",
                    "env steps",
                    "training (min)",
                ],
                rows,
            ),
            "",
        ]
        per_seed = [
            [name, s["seed"], f"{s['hidden_deg']:.2f}", f"{s['visible_px']:.2f}",
             f"{s['anticipation']:.2f}", f"{s['train_minutes']:.1f}"]
            for name, r in results.items()
            if name in LEARNED
            for s in r["seeds"]
        ]  # fmt: skip
        if per_seed:
            lines += [
                "Per seed (means over the episodes):",
                "",
                md_table(
                    ["policy", "seed", "hidden (deg)", "visible (px)", "anticipation", "min"],
                    per_seed,
                ),
                "",
            ]
        if part["goals"]:
            lines += [md_table(["goal", "met"], [[g, v] for g, v in part["goals"].items()]), ""]
        if part.get("floors"):
            lines += _floor_text(part)
        lines += [f"![gaze]({figs[f'{env_id}:gaze']})", ""]
        lines += [f"![learning]({figs[f'{env_id}:learning']})", ""]
        if f"{env_id}:gif" in figs:
            lines += [f"![ppo_forward]({figs[f'{env_id}:gif']})", ""]
    lines += [f"![iqm]({figs['iqm']})", ""]
    return "\n".join(lines)


def _floor_text(part: dict[str, Any]) -> list[str]:
    """The floors' table of one id, and the hidden goal's target beside the noise floor and,
    on a family id, beside what the visible history allows."""
    rows = [
        [f"`{name}`", *(_ci(r, key, 2) for key in ("hidden_deg", "visible_px", "anticipation"))]
        for name, r in part["floors"].items()
    ]
    lines = [
        "Floors, on the same episodes (`benchmarks.common.floors`; references, not policies: "
        "the proportional controller of `p_forward` aimed at the ball's true next position, "
        "`oracle_next`, or at its next position without the presenter's noise, "
        "`oracle_curve`: a perfect model of the movement, blind to the noise"
        + (
            "; `family_gaussian`: at the next position that the linear-Gaussian model of the "
            "forward model's training recordings predicts from the visible ball, a linear "
            "predictor from the family's mean and covariance; `family_kinds`: the same with "
            "one Gaussian per kind of curve, mixed by their posterior; both see the ball as a "
            "policy does, in the image and the head's pose, are not told where in its loop the "
            f"movement is, and are given {FAMILY_PRIVILEGES})"
            if set(FAMILY_REFERENCES) & set(part["floors"])
            else ")"
        )
        + ":",
        "",
        md_table(["reference", "hidden (deg)", "visible (px)", "anticipation"], rows),
        "",
    ]
    best = _best_memory(part["policies"])
    curve = part["floors"].get("oracle_curve")
    if best and curve:
        target = HIDDEN_GOAL_RATIO * best["iqm"]["hidden_deg"]
        floor = curve["iqm"]["hidden_deg"]
        text = (
            f"The hidden goal asks for at most {target:.2f} deg (half the better memory "
            f"baseline's IQM), {target / floor:.2f}x what `oracle_curve` reaches "
            f"({floor:.2f} deg)."
        )
        if target < floor:
            text += " Only a policy that predicts the presenter's noise could meet it."
        family = {k: part["floors"][k] for k in FAMILY_REFERENCES if k in part["floors"]}
        if family:
            best_name = min(family, key=lambda k: family[k]["iqm"]["hidden_deg"])
            seen = family[best_name]["iqm"]["hidden_deg"]
            text += (
                f" From the visible ball, `{best_name}` reaches {seen:.2f} deg "
                f"(the target is {target / seen:.2f}x that), with anticipation "
                f"{family[best_name]['iqm']['anticipation']:.2f}"
                + (
                    ": the visible history holds enough for the hidden goal."
                    if seen <= target
                    else ". It does not meet the goal; it is not a bound."
                )
            )
        lines += [text, ""]
    return lines


def _ship_median(name: str, env_id: str, entries: list[dict], seed: int | None) -> None:
    """Ship the median seed's run, unless the shipped policy was trained for more env steps
    (a longer run is not replaced by a shorter one; say so)."""
    from nao_observe_env.training.train_tracker import ship_run

    median = next(e for e in entries if e["seed"] == seed)
    if median["folder"] is None:
        return
    shipped = policy_metadata(name, env_id).get("timesteps") or 0
    if shipped > int(median["record"].get("timesteps") or 0):
        print(f"  kept the shipped {name} ({shipped} env steps) over seed {seed}'s shorter run")
        return
    print(f"  shipped seed {seed}: {ship_run(median['folder'])}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.tracking", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="3 episodes per policy and seed")
    parser.add_argument(
        "--episodes", type=int, default=None, help="per policy and seed (20; quick 3)"
    )
    parser.add_argument("--vision", choices=("render", "analytic"), default="render")
    parser.add_argument("--runs", default=None, help="runs of benchmarks.tracking_train")
    parser.add_argument("--ids", nargs="+", choices=TRACKING_IDS, default=list(TRACKING_IDS))
    parser.add_argument(
        "--ship", action="store_true", help="ship each policy's median seed from --runs"
    )
    parser.add_argument(
        "--policies", nargs="+", choices=POLICIES, default=None, help="evaluate only these"
    )
    parser.add_argument(
        "--merge",
        default=None,
        metavar="TRACKING_JSON",
        help="keep every other policy's row from this earlier tracking.json (checked first)",
    )
    parser.add_argument(
        "--checkpoint",
        choices=tuple(CHECKPOINTS),
        default="final",
        help="which model of each run in --runs: final (default) or best (on the development "
        "episodes)",
    )
    parser.add_argument(
        "--no-gif",
        action="store_true",
        help="write no GIF (a second report on the same episodes would only repeat it)",
    )
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.ship and args.runs is None:
        parser.error("--ship needs --runs (the seeds to choose the median from)")
    if args.checkpoint != "final" and args.ship:  # run refuses a merge of it likewise
        parser.error(
            f"--checkpoint {args.checkpoint} cannot --ship: the package ships final models"
        )
    n = args.episodes or (3 if args.quick else 20)
    previous = None
    if args.merge is not None:
        try:
            previous = json.loads(Path(args.merge).read_text())
        except (OSError, ValueError) as err:  # JSONDecodeError is a ValueError
            parser.error(f"--merge {args.merge}: {err}")
    torch.set_num_threads(1)
    try:  # run checks the merged file first (check_previous), then its kept rows
        payload = run(
            n,
            args.vision,
            quick=args.quick,
            runs=args.runs,
            ids=args.ids,
            policies=args.policies,
            previous=previous,
            gif=not args.no_gif,
            checkpoint=args.checkpoint,
        )
    except ValueError as err:
        if previous is None:
            raise
        parser.error(f"--merge {args.merge}: {err}")  # other episodes, or a row that does not hold
    payload["meta"]["command"] = command_line("python -m benchmarks.tracking", words)
    report = Report("tracking", args.out)
    previous_dir = None if args.merge is None else Path(args.merge).parent
    figs = figures(report, payload, previous_dir, gif=not args.no_gif)
    found = payload.pop("_sources")
    for key in ("_examples", "_frames", "_curves"):
        payload.pop(key)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    for env_id, part in payload["ids"].items():
        for name, r in part["policies"].items():
            print(
                f"{env_id} {name:>13}: "
                + ", ".join(f"{k} {r['iqm'][k]:.3f}" for k in METRICS)
                + f" ({_seeds(len(r['seeds']))})"
            )
            kept = payload["meta"].get("merged", {}).get("kept", {}).get(env_id, [])
            if args.ship and name in LEARNED and name not in kept:
                _ship_median(name, env_id, found[env_id][name], r["median_seed"])
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

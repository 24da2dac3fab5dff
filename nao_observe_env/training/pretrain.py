"""Pretraining a forward model for an env: record its episodes, train, save with metadata.

The data are head-still, occlusion-free episodes of the env's own settings (timing, dt,
speed, colours, layout, vision), several loops each so that the wrap from one loop to the
next is learned, recorded at the env's step. With the head still at the reference pose the
image IS the reference frame the wrapper works in (:mod:`nao_observe_env.geometry.gaze`).

:data:`RECIPES` holds the training recipe of each timing preset (measured on development
seeds); the same settings train the learned baselines (an Elman network without PB, a GRU)
when asked, so the benchmarks compare equal budgets.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from hpcommon.checks import check_choice, check_int
from hpcommon.files import atomic_write_bytes
from hpcommon.options import command_line
from hprnnpb import HPRNNPB, FitConfig, FitResult, HPConfig, SequenceDataset, fit, load, save
from hprnnpb.baselines.files import save_predictor
from hprnnpb.baselines.fit import fit_predictor
from hprnnpb.baselines.predictor import PredictorConfig, RecurrentPredictor
from hprnnpb.inference.lesion import stream_means
from hprnnpb.inference.posterior import RECOGNITION_KEY, check_recognition, recognition_of
from hprnnpb.inference.timing import METADATA_KEY, DwellTiming, dwell_timing_of, fit_dwell_timing
from hprnnpb.nn.threads import torch_threads
from hprnnpb.training.fit import checkpoint_keywords
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.geometry.family import FAMILIES, member_names
from nao_observe_env.training.record import record_dataset

__all__ = [
    "BASELINE_SIZES",
    "FAMILY_MOVEMENTS",
    "RECIPES",
    "FamilySpec",
    "PretrainResult",
    "add_stream_means",
    "baseline_out",
    "data_path",
    "env_settings",
    "family_of",
    "pretrain",
    "record_forward_data",
    "record_training_data",
    "set_recognition",
]

#: The forward models' training recipes, per timing preset: Adam, 3000 full-batch epochs,
#: teacher forcing, noise 0.05 on the present inputs, the paper's 50 + 50 hidden and 1 + 1 PB
#: units; the paper timing adds biases and trains in event time (:func:`pretrain`). Fit's
#: self-organisation defaults (the prior on rho, the restarts, the annealed rates) are off.
#: How the recipes were chosen: ``docs/results/design_notes.md`` ("Forward-model recipes").
_FORWARD = FitConfig(
    epochs=3000,
    lr=3e-3,
    pb_lr=0.1,
    seed=1,
    pb_decay=0.0,
    pb_decorrelation=0.0,
    lr_anneal=0.0,
    restarts=1,
    input_noise=0.05,
)  # every field that differs from fit's defaults is spelled out
RECIPES: dict[str, tuple[FitConfig, dict[str, Any]]] = {
    "paper": (_FORWARD, {"bias": True}),
    "smooth": (_FORWARD, {}),
}
#: The learned baselines: an Elman network of the same hidden size as the HP-RNNPB (100
#: units) and a GRU of about its parameter count (40 units: 5,644 against 5,900).
BASELINE_SIZES: dict[str, int] = {"elman": 100, "gru": 40}
#: Episodes recorded per primitive x colour, and loops per episode.
PER_CLASS, LOOPS = 3, 3
#: Training members of a movement family in ``nao-observe pretrain --family`` by default.
FAMILY_MOVEMENTS = 24


def env_settings(env_id: str, env_kwargs: dict[str, Any] | None = None) -> EnvSettings:
    """The settings of ``gym.make(env_id, **env_kwargs)`` (made, read and closed)."""
    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        base = env.unwrapped
        if not isinstance(base, NaoObserveEnv):
            raise ValueError(f"{env_id} is not a NaoObserveEnv (got {type(base).__name__})")
        return base.settings
    finally:
        env.close()


@dataclass(frozen=True)
class FamilySpec:
    """Pretraining on a movement family (:mod:`nao_observe_env.geometry.family`).

    :param name: one of :data:`~nao_observe_env.geometry.family.FAMILIES`.
    :param movements: how many training members (seeds 0..movements-1) join the env's own
        primitives (the paper's cosine and square by default).
    :param per_class: episodes recorded per member x colour.
    """

    name: str
    movements: int = FAMILY_MOVEMENTS
    per_class: int = 1

    def __post_init__(self) -> None:
        check_choice("family", self.name, FAMILIES)
        check_int("movements", self.movements, 1)
        check_int("family per_class", self.per_class, 1)

    @property
    def members(self) -> tuple[str, ...]:
        """The training members' primitive names."""
        return member_names(self.name, self.movements, use="train")

    def to_dict(self) -> dict[str, Any]:
        """JSON form, as recorded in a checkpoint's ``metadata["data"]["family"]``."""
        return {"name": self.name, "movements": self.movements, "per_class": self.per_class}


def record_forward_data(
    settings: EnvSettings,
    *,
    per_class: int = PER_CLASS,
    loops: int = LOOPS,
    seed: int = 0,
    progress: bool = True,
    family: FamilySpec | None = None,
) -> SequenceDataset:
    """Head-still, occlusion-free episodes of every primitive x colour of ``settings``, and
    with ``family`` also ``family.per_class`` of every training member x colour (seeded by
    ``seed + 1``)."""

    def record(primitives: tuple[str, ...], count: int, data_seed: int) -> SequenceDataset:
        return record_dataset(
            primitives=primitives,
            colours=settings.colours,
            per_class=count,
            timing=settings.timing,
            dt=settings.dt,
            loops=loops,
            vision=settings.vision,
            resolution=settings.resolution,
            seed=data_seed,
            progress=progress,
            env_kwargs={
                "speed": settings.speed,
                "noise_std": settings.noise_std,
                "layout": settings.layout,
                "presenter": settings.presenter,
            },
        )

    data = record(settings.primitives, per_class, seed)
    if family is not None:
        data = data.concat(record(family.members, family.per_class, seed + 1))
    return data


def add_stream_means(path: str | os.PathLike, command: str | None = None) -> dict[str, Any]:
    """Record ``stream_means`` in a forward model made by :func:`pretrain` before they were
    recorded: its training data are recorded again from its metadata (the same settings and
    seed, so the same episodes), and the streams' mean outputs over them are stored with the
    weights unchanged. Returns the means.

    :raises ValueError: for a checkpoint that :func:`pretrain` did not make.
    """
    checkpoint, meta = _forward_checkpoint(path)
    if not isinstance(meta.get("data"), dict):
        raise ValueError(f"{path} was not made by nao-observe pretrain (metadata['data'])")
    data = record_training_data(meta)
    timing = dwell_timing_of(meta)
    rows = [s if timing is None else timing.event_rows(s) for s in data.sequences]
    expected = meta["data"].get("trained_rows", meta["data"].get("steps"))
    if sum(len(r) for r in rows) != expected:
        raise ValueError(f"{path}: its training data could not be recorded again as they were")
    means = stream_means(checkpoint.model, rows, checkpoint.fit_result.pb)
    _rewrite_metadata(path, checkpoint, meta, "stream_means", means, command)
    return means


#: :func:`set_recognition`'s default: leave the setting as the checkpoint records it.
KEEP: Any = type("Keep", (), {"__repr__": lambda self: "KEEP"})()


def set_recognition(
    path: str | os.PathLike,
    *,
    mixture: float | None = KEEP,
    hold: float | None = KEEP,
    ekf_noise: float = KEEP,
    ekf_drift: float = KEEP,
    command: str | None = None,
) -> dict[str, Any]:
    """Record in a forward model's checkpoint the recogniser settings chosen for it
    (``metadata["recognition"]``, which :meth:`OnlineRecognizer.from_checkpoint
    <hprnnpb.inference.online.OnlineRecognizer.from_checkpoint>` and the wrapper take as
    defaults), with the command that set them; the weights are unchanged and the file is
    rewritten atomically. A setting not given (:data:`KEEP`) stays as recorded. Returns the
    settings now recorded.

    :param mixture: the bank's posterior mean while hidden, tempered by this many steps
        (:func:`hprnnpb.inference.posterior.bank_weights`), or ``None`` (off).
    :param hold: weigh the network's predictions against the hold hypothesis, tempered by
        this many steps (:mod:`hprnnpb.inference.hold`), or ``None`` (off).
    :param ekf_noise: the EKF's observation noise std (image units; the recogniser's
        ``ekf_noise``).
    :param ekf_drift: the EKF's random walk of rho per step (the recogniser's ``ekf_drift``).
    :raises ValueError: for a bad value, no setting given, or a checkpoint that
        :func:`pretrain` did not make.
    """
    chosen = {"mixture": mixture, "hold": hold, "ekf_noise": ekf_noise, "ekf_drift": ekf_drift}
    given = {k: v for k, v in chosen.items() if v is not KEEP}
    if not given:
        raise ValueError(f"set_recognition needs at least one setting ({', '.join(chosen)})")
    settings = {k: check_recognition(k, v) for k, v in given.items()}
    checkpoint, meta = _forward_checkpoint(path)
    recorded = recognition_of(meta) | settings
    _rewrite_metadata(path, checkpoint, meta, RECOGNITION_KEY, recorded, command)
    return dict(recorded)


def _forward_checkpoint(path: str | os.PathLike) -> tuple[Any, dict[str, Any]]:
    """A checkpoint :func:`pretrain` made, and a copy of its metadata to change.

    :raises ValueError: for any other checkpoint.
    """
    checkpoint = load(path)
    meta = dict(checkpoint.metadata)
    if meta.get("kind") != "forward_model":
        raise ValueError(f"{path} was not made by nao-observe pretrain (metadata['kind'])")
    return checkpoint, meta


def _rewrite_metadata(
    path: str | os.PathLike,
    checkpoint: Any,
    meta: dict[str, Any],
    key: str,
    value: Any,
    command: str | None,
) -> None:
    """Save ``checkpoint`` to ``path`` (atomically) with ``meta[key] = value``, the command
    that set it as ``meta[key + "_command"]`` and every command that set it, oldest first,
    as ``meta[key + "_commands"]`` (settings that are merged, as the recognition's, need the
    whole history to be made again); the weights are unchanged."""
    command = command or command_line()
    kept = meta.get(f"{key}_commands")
    # none kept yet (or not a list of commands): start from the last command
    history = list(kept) if isinstance(kept, list) and all(isinstance(c, str) for c in kept) else []
    last = meta.get(f"{key}_command")
    if isinstance(last, str) and last and (not history or history[-1] != last):
        history.append(last)  # set by a version that kept the last command only
    meta[key] = value
    meta[f"{key}_command"] = command
    meta[f"{key}_commands"] = [*history, command]
    save(path, checkpoint.model, checkpoint.fit_result, metadata=meta)


def family_of(meta: dict[str, Any]) -> FamilySpec | None:
    """The movement family a checkpoint made by :func:`pretrain` was trained on (its
    metadata), or ``None``."""
    spec = meta.get("data", {}).get("family")
    return None if spec is None else FamilySpec(**spec)


def record_training_data(
    meta: dict[str, Any],
    settings: EnvSettings | None = None,
    *,
    per_class: int | None = None,
    progress: bool = False,
) -> SequenceDataset:
    """The training episodes of a forward model made by :func:`pretrain`, recorded again
    from its checkpoint's metadata ``meta``: the same episodes per class, loops, seed and
    movement family, so the same episodes.

    :param settings: the scene to record them in (default: the env the model was trained
        in, ``meta["env_id"]`` with its ``env_kwargs``).
    :param per_class: episodes per class instead of the recorded ones (the same seeds, so
        the first episodes of each class).
    """
    data = meta["data"]
    if settings is None:
        settings = env_settings(meta["env_id"], meta.get("env_kwargs"))
    return record_forward_data(
        settings,
        per_class=data["per_class"] if per_class is None else per_class,
        loops=data["loops"],
        seed=data["seed"],
        progress=progress,
        family=family_of(meta),
    )


def baseline_out(out: str | os.PathLike, kind: str, timing: str) -> Path:
    """Where :func:`pretrain` writes baseline ``kind`` beside the forward model ``out``:
    ``forward_<suffix>.pt`` -> ``<kind>_<suffix>.pt``, any other name ->
    ``<kind>_<timing>.pt``."""
    out = Path(out)
    suffix = out.stem[len("forward_") :] if out.stem.startswith("forward_") else timing
    return out.with_name(f"{kind}_{suffix}.pt")


def data_path(out: str | os.PathLike) -> Path:
    """Where a resumable pretraining keeps its recorded episodes: ``model.pt`` ->
    ``model.data.npz``, with the settings they were recorded with in ``model.data.json``
    (beside the training checkpoint, ``model.resume.pt``)."""
    out = Path(out)
    return out.with_name(f"{out.stem}.data.npz")


def _recorded(
    settings: EnvSettings,
    out: Path,
    per_class: int,
    loops: int,
    seed: int,
    progress: bool,
    *,
    keep: bool,
    family: FamilySpec | None,
) -> SequenceDataset:
    """The pretraining episodes: recorded, or (a resumed run) read back from
    :func:`data_path` when they were recorded with the same settings; with ``keep``
    (checkpoints on) they are written there, so a resume does not record them again."""
    want = {"env": settings.metadata(), "per_class": per_class, "loops": loops, "seed": seed}
    if family is not None:
        want["family"] = family.to_dict()
    want = json.loads(json.dumps(want))  # plain JSON types, as read back
    stored = data_path(out)
    record = stored.with_suffix(".json")
    if keep and stored.exists() and record.exists():
        try:
            if json.loads(record.read_text()) == want:
                return SequenceDataset.load(stored)
        except (OSError, ValueError):
            pass  # damaged: record again
    data = record_forward_data(
        settings, per_class=per_class, loops=loops, seed=seed, progress=progress, family=family
    )
    if keep:
        data.save(stored)
        atomic_write_bytes(record, json.dumps(want, indent=2).encode())
    return data


@dataclass(frozen=True)
class PretrainResult:
    """What :func:`pretrain` wrote and learned (``path``, ``model`` and ``fit_result`` are
    ``None`` when only the baselines were trained)."""

    path: Path | None
    model: HPRNNPB | None
    fit_result: FitResult | None
    data: SequenceDataset
    baselines: dict[str, Path]
    #: the data's move-then-hold timing when trained in event time (else ``None``)
    timing: DwellTiming | None = None


def pretrain(
    env_id: str = "NaoObserve-v0",
    env_kwargs: dict[str, Any] | None = None,
    *,
    out: str | os.PathLike,
    per_class: int = PER_CLASS,
    loops: int = LOOPS,
    data_seed: int = 0,
    config: FitConfig | None = None,
    network: dict[str, Any] | None = None,
    baselines: bool | Sequence[str] = False,
    checkpoint_every: int | None = None,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
    event_time: bool | None = None,
    family: FamilySpec | None = None,
    forward: bool = True,
) -> PretrainResult:
    """Record, train and save a forward model for ``env_id`` (and optionally baselines).

    :param baselines: also train the learned baselines: ``True`` every kind of
        :data:`BASELINE_SIZES`, or one kind or a sequence of them (``"gru"``, ``("elman",)``).
    :param out: the checkpoint (``.pt``); baselines go beside it (:func:`baseline_out`:
        ``forward_smooth.pt`` -> ``elman_smooth.pt``, ``gru_smooth.pt``); a training
        checkpoint as ``<out>.resume.pt``.
    :param config: the :class:`~hprnnpb.FitConfig` (default: the env timing's recipe in
        :data:`RECIPES`).
    :param network: :class:`~hprnnpb.HPConfig` fields other than ``n_features``, over the
        recipe's (for example ``{"n_pb_ventral": 3}``).
    :param checkpoint_every: write a resumable training checkpoint every N epochs.
    :param resume: continue an interrupted run from ``<out>.resume.pt``.
    :param command: the command line recorded in the metadata (default: ``sys.argv``).
    :param event_time: train in event time (:mod:`hprnnpb.inference.timing`): learn the data's
        move-then-hold timing, train the network (and the baselines) on the waypoints (the
        rows where each move starts), and record the timing in the metadata
        (``"dwell_timing"``) so the recognisers step the network there and follow the move's
        profile in between. ``None`` (default): wherever the data have
        a dwell (the ``"paper"`` timing; not ``"smooth"``); ``True`` raises if they have
        none.
    :param family: also train on the members of a movement family (:class:`FamilySpec`).
        The model then serves envs with any primitive (the wrapper's compatibility check
        skips the primitives for it), and its metadata records the family under
        ``metadata["data"]["family"]`` and ``metadata["env"]["family"]``.
    :param forward: train and write the HP-RNNPB. ``False`` (``--baselines-only``): only the
        baselines, beside ``out``, which is neither read nor written; it needs
        ``baselines`` and no training checkpoints. This gives a baseline its own
        training seed (``config.seed``), as the forward model has.
    """
    out = Path(out)
    if out.suffix != ".pt":
        raise ValueError(f"--out must end in .pt, got {str(out)!r}")
    settings = env_settings(env_id, env_kwargs)
    recipe_config, recipe_network = RECIPES[settings.timing]
    config = recipe_config if config is None else config
    # checked before anything is recorded
    hp = HPConfig.from_dict(
        {**recipe_network, **dict(network or {}), "n_features": len(settings.colours)}
    )
    if isinstance(baselines, bool):
        kinds = tuple(BASELINE_SIZES) if baselines else ()
    elif isinstance(baselines, str):
        kinds = (check_choice("baseline kind", baselines, BASELINE_SIZES),)
    else:
        kinds = tuple(check_choice("baseline kind", k, BASELINE_SIZES) for k in baselines)
    if not forward and not kinds:
        raise ValueError("forward=False (--baselines-only) trains nothing without baselines")
    if not forward and (checkpoint_every or resume):
        raise ValueError(
            "checkpoint_every and resume (--checkpoint-every, --resume) checkpoint the "
            "HP-RNNPB's training; forward=False (--baselines-only) trains none"
        )
    keep = bool(checkpoint_every or resume)
    data = _recorded(settings, out, per_class, loops, data_seed, progress, keep=keep, family=family)
    timing = None if event_time is False else fit_dwell_timing(data.sequences)
    if event_time and timing is None:
        raise ValueError(
            f"event_time=True, but the recorded data ({settings.timing!r} timing) have no "
            "move-then-hold dwell to learn"
        )
    train_rows = [s if timing is None else timing.event_rows(s) for s in data.sequences]
    with torch_threads(1):  # tiny networks: one thread (hprnnpb.nn.threads), for the baselines too
        model = result = path = None
        if forward:
            model = HPRNNPB(hp, seed=config.seed)
            result = fit(
                model,
                train_rows,
                list(data.labels),
                config,
                progress=progress,
                **checkpoint_keywords(out, checkpoint_every, resume),
            )
        recorded = settings.replace(loops=loops, occlusion=None, violation="none")
        env_meta = recorded.metadata()
        if family is not None:
            env_meta["primitives"] = [*env_meta["primitives"], *family.members]
            env_meta["family"] = family.name
        metadata: dict[str, Any] = {
            "kind": "forward_model",
            "env_id": env_id,
            "env_kwargs": dict(env_kwargs or {}),
            "env": env_meta,
            "features": list(data.features),
            "data": {
                "per_class": per_class,
                "loops": loops,
                "seed": data_seed,
                "sequences": len(data),
                "steps": int(data.lengths.sum()),
                "trained_rows": sum(len(r) for r in train_rows),
                "frame": "reference head pose (head still)",
                "family": None if family is None else family.to_dict(),
            },
            "fit": config.to_dict(),
            METADATA_KEY: None if timing is None else timing.to_dict(),
            "command": command or command_line(),
        }
        if model is not None and result is not None:
            metadata["network"] = hp.to_dict()
            # what a lesion of one stream holds its output at (hprnnpb.inference.lesion)
            metadata["stream_means"] = stream_means(model, train_rows, result.pb)
            path = save(out, model, result, metadata=metadata)
        written: dict[str, Path] = {}
        for kind in kinds:
            hidden = BASELINE_SIZES[kind]
            net = RecurrentPredictor(
                PredictorConfig(kind, 2 * data.n_features, hidden), seed=config.seed
            )
            done = fit_predictor(net, train_rows, config, progress=progress)
            written[kind] = save_predictor(
                baseline_out(out, kind, settings.timing),
                net,
                {
                    **metadata,
                    "kind": kind,
                    "seconds": done.seconds,
                    "final_loss": done.loss_history[-1],
                    "parameters": net.config.parameter_count(),
                },
            )
    return PretrainResult(path, model, result, data, written, timing)

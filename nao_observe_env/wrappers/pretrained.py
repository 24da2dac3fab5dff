"""The shipped forward models and learned baselines (package data), and their compatibility.

Every file in ``nao_observe_env/models/`` was made by ``nao-observe pretrain`` (its metadata
holds the command, the env settings and the ``fit`` settings). A forward model only serves
an env whose episodes look like its training data: the same timing preset, step ``dt``,
speed, colour order and scene layout, and primitives among the trained ones (``loops`` is
recorded, not checked: longer episodes repeat the same loop). ``allow_new_primitives=True``
drops the last check, for experiments on movements the model never saw (such as the paper's
circle): the online recogniser then looks for the PB values that explain the new movement
best, which may still predict it poorly. A model pretrained on
a movement family (``nao-observe pretrain --family NAME``) serves any primitive without it:
it was made for movements it never saw; every other setting is still checked.

The default (``model=None``) is the first shipped model that fits (:func:`shipped_models`):
for the paper's movements the model of the paper's data (it fills them in better than the
family model, ``docs/results/occlusion.md``), for any other movement the family model of
the env's timing (``forward_family_paper.pt``, ``forward_family_smooth.pt``; at the tracking
ids' speed ``forward_family_tracking.pt``, the default of ``NaoObserveTrackingLong-v0``,
whose movements are held-out family members). With ``allow_new_primitives=True`` a
paper-data model that fits the other settings comes first (it is first in
:func:`shipped_models`): on the paper's circle at the tracking speed that keeps the hidden
phase better than the family model, ``docs/results/design_notes.md``. The learned
baselines trained with each: ``gru_<timing>.pt`` / ``elman_<timing>.pt`` (paper data) and
``gru_family_<timing>.pt`` / ``elman_family_<timing>.pt``.

An ensemble (the wrapper's ``model=[...]``, :class:`hprnnpb.inference.ensemble.
EnsembleRecognizer`) is never a default. For ``forward_family_tracking.pt`` the same recipe
is shipped trained from two more seeds in ``models/ensemble/`` (:data:`ENSEMBLE_DIR`):
:func:`shipped_ensemble` gives the three files, and ``docs/results/ensemble.md`` what they
buy on the long tracking id and what they cost.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hprnnpb import HPRNNPB, FitResult, load, read_metadata
from hprnnpb.inference.posterior import RECOGNITION_KEY, recognition_of
from hprnnpb.io.checkpoint import weights_digest
from nao_observe_env.envs.settings import EnvSettings

__all__ = [
    "ENSEMBLE_DIR",
    "MODELS_DIR",
    "baseline_path",
    "compatibility_errors",
    "find_forward_model",
    "load_forward_model",
    "model_weights",
    "recognition_defaults",
    "shipped_ensemble",
    "shipped_models",
]

#: Folder of the shipped checkpoints.
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
#: Folder of the shipped ensemble members: ``<stem>_seed<S>.pt``, the recipe of
#: ``MODELS_DIR / "<stem>.pt"`` trained from seed S (never a default, :func:`shipped_ensemble`).
ENSEMBLE_DIR = MODELS_DIR / "ensemble"


def shipped_models() -> list[Path]:
    """The shipped HP-RNNPB forward-model checkpoints, in the order
    :func:`find_forward_model` tries them: the models of the paper's data first, then those
    pretrained on a movement family (``forward_family_*.pt``), which serve what the others
    cannot (movements they were not trained on); by name within each."""
    paths = [p for p in MODELS_DIR.glob("forward_*.pt") if not p.name.endswith(".resume.pt")]
    return sorted(paths, key=lambda p: (p.name.startswith("forward_family_"), p.name))


def shipped_ensemble(name: str = "forward_family_tracking.pt") -> list[Path]:
    """A shipped forward model and the members of its shipped ensemble (:data:`ENSEMBLE_DIR`),
    the model first, then by seed: what ``ForwardModelObservation(env, model=...)`` takes as
    an ensemble.

    >>> [p.name for p in shipped_ensemble()]  # doctest: +NORMALIZE_WHITESPACE
    ['forward_family_tracking.pt', 'forward_family_tracking_seed1.pt',
     'forward_family_tracking_seed3.pt']

    :raises ValueError: for a model that is not shipped, or has no shipped ensemble.
    """
    model = MODELS_DIR / name
    if not model.is_file():
        found = ", ".join(p.name for p in shipped_models())
        raise ValueError(f"{name!r} is not a shipped forward model (shipped: {found})")
    members = sorted(
        ENSEMBLE_DIR.glob(f"{model.stem}_seed*.pt"),
        key=lambda p: int(p.stem.rpartition("_seed")[2]),
    )
    if not members:
        raise ValueError(
            f"{name} has no shipped ensemble (members in {ENSEMBLE_DIR.name}/: "
            f"{', '.join(sorted(p.name for p in ENSEMBLE_DIR.glob('*.pt'))) or 'none'})"
        )
    return [model, *members]


def _close(a: Any, b: Any) -> bool:
    if isinstance(a, float | int) and isinstance(b, float | int):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def compatibility_errors(
    trained: dict[str, Any], settings: EnvSettings, *, allow_new_primitives: bool = False
) -> list[str]:
    """What differs between a checkpoint's env metadata and ``settings`` (empty: fits).

    :param allow_new_primitives: do not require the env's primitives to be trained ones.
        A model pretrained on a movement family (``trained["family"]``, ``nao-observe
        pretrain --family``) never requires it: it exists to serve new movements.
    """
    env = settings.metadata()
    errors = []
    for key in ("timing", "dt", "speed", "colours", "layout"):
        if key not in trained:
            errors.append(f"{key}: not recorded in the checkpoint, env {env[key]!r}")
        elif not _close(trained[key], env[key]):
            errors.append(f"{key}: checkpoint {trained[key]!r}, env {env[key]!r}")
    missing = sorted(set(settings.primitives) - set(trained.get("primitives", [])))
    if missing and not allow_new_primitives and not trained.get("family"):
        errors.append(
            f"primitives: the env draws {_some(missing)}, the checkpoint was trained on "
            f"{trained.get('primitives')!r} (allow_new_primitives=True serves new ones)"
        )
    return errors


def _some(names: list[str], shown: int = 4) -> str:
    """A list of names for a message: whole when short, else its first few and the count."""
    if len(names) <= shown:
        return repr(names)
    return "[" + ", ".join(map(repr, names[:shown])) + f", ... ({len(names)} in all)]"


def find_forward_model(settings: EnvSettings, *, allow_new_primitives: bool = False) -> Path:
    """The shipped forward model that fits ``settings`` (see :func:`compatibility_errors`).

    :raises ValueError: when none does, naming what each shipped model was made for.
    """
    found = []
    for path in shipped_models():
        env = read_metadata(path).get("env", {})
        errors = compatibility_errors(env, settings, allow_new_primitives=allow_new_primitives)
        if not errors:
            return path
        found.append(f"{path.name}: {'; '.join(errors)}")
    raise ValueError(
        "no shipped forward model fits this env; what differs, model by model: "
        + (" | ".join(found) or "no models shipped")
        + ". Make one with `nao-observe pretrain --env-id ID --env-kwargs '{...}'` and pass "
        "its path as model="
    )


def load_forward_model(
    model: HPRNNPB | str | os.PathLike | None,
    settings: EnvSettings,
    *,
    allow_new_primitives: bool = False,
) -> tuple[HPRNNPB, FitResult | None, dict[str, Any]]:
    """The model, its training result and metadata for an env with ``settings``.

    :param model: a network (used as is, unchecked), a checkpoint path (checked), or
        ``None`` for the shipped one that fits.
    :param allow_new_primitives: see :func:`compatibility_errors`.
    :raises ValueError: when the checkpoint was made for other settings (naming both sides).
    """
    if isinstance(model, HPRNNPB):
        return model, None, {}
    new = allow_new_primitives
    path = find_forward_model(settings, allow_new_primitives=new) if model is None else Path(model)
    checkpoint = load(path)
    env = checkpoint.metadata.get("env")
    if not isinstance(env, dict):
        raise ValueError(
            f"{path} records no env settings (metadata['env']); it was not made by "
            "`nao-observe pretrain`, so the wrapper cannot check that it fits this env"
        )
    errors = compatibility_errors(env, settings, allow_new_primitives=new)
    if errors:
        raise ValueError(f"{path} does not fit this env: " + "; ".join(errors))
    if checkpoint.model.config.n_features != len(settings.colours):
        raise ValueError(
            f"{path} has {checkpoint.model.config.n_features} colour layers, the env "
            f"{len(settings.colours)}"
        )
    return checkpoint.model, checkpoint.fit_result, checkpoint.metadata


def baseline_path(kind: str, timing: str) -> Path:
    """The shipped learned baseline ``kind`` ("elman" or "gru") for a timing preset."""
    path = MODELS_DIR / f"{kind}_{timing}.pt"
    if not path.exists():
        raise ValueError(
            f"no shipped {kind} baseline for timing {timing!r} ({path.name}); make it with "
            "`nao-observe pretrain --baselines`"
        )
    return path


def model_weights(path: str | os.PathLike) -> str:
    """The weights digest of a forward-model checkpoint
    (:func:`hprnnpb.io.checkpoint.weights_digest`): what a policy's record says it was
    trained with."""
    return weights_digest(load(path).model)


def recognition_defaults(recorded: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The recogniser settings a checkpoint may choose for its model, each at the
    recogniser's default (:data:`hprnnpb.inference.posterior.RECOGNITION_DEFAULTS`), with the
    ``recorded`` ones over them (checked): what a policy saw that was trained with
    ``recorded``, which lacks the settings added after it was written (all of them, for a
    policy trained before checkpoints recorded any)."""
    return recognition_of({RECOGNITION_KEY: dict(recorded or {})}, complete=True)

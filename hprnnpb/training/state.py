"""Training checkpoints: everything :func:`hprnnpb.fit` carries from one epoch to the next.

A training checkpoint holds the weights, rho, the optimizer's state (Adam's moments and step
counts, or the paper optimizer's per-weight rates and previous gradients), the run's random
generator, the next epoch, the loss history, the stop rules' counters and the divergence
guard's lowest-cost snapshot, plus what it must be resumed with: the model's
:class:`~hprnnpb.HPConfig`, the :class:`~hprnnpb.FitConfig` (``epochs`` may change on resume)
and a fingerprint of the training data. It is a plain dict of tensors and numbers (loads
with ``torch.load(weights_only=True)``), written atomically.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hpcommon.files import atomic_write
from hprnnpb.data.dataset import Batch
from hprnnpb.data.errors import CheckpointError
from hprnnpb.data.files import check_format, load_torch_file
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.stopping import DivergenceGuard, StopRule

__all__ = [
    "FORMAT",
    "VERSION",
    "TrainingState",
    "check_matches",
    "data_fingerprint",
    "load_training_state",
]

FORMAT = "hprnnpb-training"
VERSION = 1
_WHAT = "hprnnpb training checkpoint"


def data_fingerprint(batch: Batch) -> str:
    """SHA-256 of a padded training set (its float32 values and lengths), in hex."""
    full = torch.cat([batch.inputs, batch.targets[:, -1:]], dim=1)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(full.detach().cpu().float().numpy()).tobytes())
    h.update(np.ascontiguousarray(batch.lengths.cpu().numpy().astype(np.int64)).tobytes())
    return h.hexdigest()


@dataclass
class TrainingState:
    """One training checkpoint's content (see the module docstring)."""

    hp_config: dict[str, Any]
    fit_config: dict[str, Any]
    fingerprint: str
    epoch: int
    history: list[float]
    state_dict: dict[str, torch.Tensor]
    rho_d: torch.Tensor
    rho_v: torch.Tensor
    optimizer: dict[str, Any]
    generator: torch.Tensor
    guard: dict[str, Any]
    rules: dict[str, dict[str, Any]]
    seconds: float
    restarts: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def capture(
        cls,
        model: HPRNNPB,
        config: FitConfig,
        fingerprint: str,
        epoch: int,
        history: list[float],
        rho_d: torch.Tensor,
        rho_v: torch.Tensor,
        opt: torch.optim.Optimizer,
        generator: torch.Generator,
        guard: DivergenceGuard,
        rules: dict[str, StopRule],
        seconds: float,
        restarts: dict[str, Any] | None = None,
    ) -> TrainingState:
        """The state after ``epoch`` epochs (copies, so training may go on)."""
        return cls(
            hp_config=model.config.to_dict(),
            fit_config=config.to_dict(),
            fingerprint=fingerprint,
            epoch=int(epoch),
            history=list(history),
            state_dict={k: v.detach().clone() for k, v in model.state_dict().items()},
            rho_d=rho_d.detach().clone(),
            rho_v=rho_v.detach().clone(),
            optimizer=opt.state_dict(),
            generator=generator.get_state(),
            guard=guard.state_dict(),
            rules={name: rule.state_dict() for name, rule in rules.items()},
            seconds=float(seconds),
            restarts=dict(restarts or {}),
        )

    def payload(self) -> dict[str, Any]:
        """The plain dict a training checkpoint stores (tensors, numbers, strings)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "hp_config": self.hp_config,
            "fit_config": {
                k: list(v) if isinstance(v, tuple) else v for k, v in self.fit_config.items()
            },
            "fingerprint": self.fingerprint,
            "epoch": self.epoch,
            "history": torch.tensor(self.history, dtype=torch.float64),
            "state_dict": self.state_dict,
            "rho_d": self.rho_d,
            "rho_v": self.rho_v,
            "optimizer": self.optimizer,
            "generator": self.generator,
            "guard": self.guard,
            "rules": self.rules,
            "seconds": self.seconds,
            "restarts": self.restarts,
        }

    @classmethod
    def from_payload(cls, payload: dict[str, Any]) -> TrainingState:
        """Inverse of :meth:`payload`."""
        return cls(
            hp_config=payload["hp_config"],
            fit_config=payload["fit_config"],
            fingerprint=payload["fingerprint"],
            epoch=int(payload["epoch"]),
            history=[float(x) for x in payload["history"]],
            state_dict=payload["state_dict"],
            rho_d=payload["rho_d"],
            rho_v=payload["rho_v"],
            optimizer=payload["optimizer"],
            generator=payload["generator"],
            guard=payload["guard"],
            rules=payload["rules"],
            seconds=float(payload["seconds"]),
            restarts=dict(payload.get("restarts") or {}),
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically (a reader never sees half a file; a kill leaves the last one)."""
        payload = self.payload()
        return atomic_write(path, lambda f: torch.save(payload, f))

    def restore(
        self,
        model: HPRNNPB,
        rho_d: torch.Tensor,
        rho_v: torch.Tensor,
        opt: torch.optim.Optimizer,
        generator: torch.Generator,
        guard: DivergenceGuard,
        rules: dict[str, StopRule],
    ) -> None:
        """Put this state into a freshly set-up run (in place)."""
        model.load_state_dict(self.state_dict)
        with torch.no_grad():
            rho_d.copy_(self.rho_d)
            rho_v.copy_(self.rho_v)
        opt.load_state_dict(self.optimizer)
        generator.set_state(self.generator)
        guard.load_state_dict(self.guard)
        for name, rule in rules.items():
            if name in self.rules:
                rule.load_state_dict(self.rules[name])


def _differences(saved: dict[str, Any], wanted: dict[str, Any], ignore: set[str]) -> list[str]:
    keys = sorted((set(saved) | set(wanted)) - ignore)
    norm = {k: list(v) if isinstance(v, tuple) else v for k, v in wanted.items()}
    return [
        f"{k}: checkpoint {saved.get(k)!r}, now {norm.get(k)!r}"
        for k in keys
        if saved.get(k) != norm.get(k)
    ]


def load_training_state(
    path: str | os.PathLike, hp_config: HPConfig, fit_config: FitConfig, fingerprint: str
) -> TrainingState:
    """Read a training checkpoint and check that it belongs to this run.

    :raises CheckpointError: naming what differs: the model config, the fit settings (apart
        from ``epochs``) or the training data; or what is wrong with the file.
    """
    payload = load_torch_file(path, _WHAT)
    if isinstance(payload, dict) and payload.get("kind") == "restarts":
        raise CheckpointError(
            f"{path} is the training checkpoint of a run with restarts "
            f"(restarts={payload.get('fit_config', {}).get('restarts')}), not of a single run"
        )
    check_format(payload, path, FORMAT, VERSION)
    check_matches(payload, path, hp_config, fit_config, fingerprint)
    try:
        return TrainingState.from_payload(payload)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"{path} is a damaged {_WHAT}: {type(exc).__name__}: {exc}") from None


def check_matches(
    payload: dict[str, Any],
    path: str | os.PathLike,
    hp_config: HPConfig,
    fit_config: FitConfig,
    fingerprint: str,
) -> None:
    """A training checkpoint belongs to this run: the same model config, fit settings (but
    ``epochs``) and training data.

    :raises CheckpointError: naming what differs.
    """
    try:
        diff = _differences(payload["hp_config"], hp_config.to_dict(), set())
        if diff:
            raise CheckpointError(f"{path} was made for another model config ({'; '.join(diff)})")
        diff = _differences(payload["fit_config"], fit_config.to_dict(), {"epochs"})
        if diff:
            raise CheckpointError(
                f"{path} was made with other fit settings ({'; '.join(diff)}); only epochs may "
                "change on resume"
            )
        if payload["fingerprint"] != fingerprint:
            raise CheckpointError(
                f"{path} was made on another dataset (data fingerprint "
                f"{str(payload['fingerprint'])[:12]}..., this data {fingerprint[:12]}...)"
            )
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"{path} is a damaged {_WHAT}: {type(exc).__name__}: {exc}") from None

"""Learned baselines for the forward-model benchmarks: an Elman RNN without PB and a GRU.

:class:`RecurrentPredictor` is ``torch.nn.RNN`` (tanh, the Elman network) or
``torch.nn.GRU`` with a linear readout, predicting the next row of a sequence in the same
encoding as the HP-RNNPB. :func:`fit_predictor` trains it with the same data, cost (Eq.
energy), optimizer (Adam), epochs, input noise and seed as :func:`hprnnpb.fit`, so a
comparison gives both the same budget. :class:`StreamingPredictor` runs one teacher-forced
where rows are seen and closed loop (its own prediction fed back) where they are not, as
:class:`~hprnnpb.online.OnlineRecognizer` does.

Files (:func:`save_predictor` / :func:`load_predictor`) are plain dicts of tensors read
with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from hprnnpb.config import FitConfig
from hprnnpb.cost import energy
from hprnnpb.data import pad
from hprnnpb.errors import CheckpointError
from hprnnpb.files import atomic_write, load_torch_file
from hprnnpb.progress import progress_bar
from hprnnpb.timing import DwellTiming, phase_tracker_for
from hprnnpb.validation import is_int

__all__ = [
    "KINDS",
    "PredictorConfig",
    "RecurrentPredictor",
    "StreamingPredictor",
    "fit_predictor",
    "load_predictor",
    "save_predictor",
]

#: Recurrent cell kinds.
KINDS: tuple[str, ...] = ("elman", "gru")
FORMAT = "hprnnpb-predictor"
VERSION = 1


@dataclass(frozen=True)
class PredictorConfig:
    """Sizes of a :class:`RecurrentPredictor`.

    :param kind: ``"elman"`` (tanh ``nn.RNN``) or ``"gru"``.
    :param n_io: input = output width (2k).
    :param hidden: recurrent units.
    """

    kind: str = "gru"
    n_io: int = 4
    hidden: int = 40

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str):
            raise TypeError(f"kind must be a str, got {self.kind!r}")
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        for name in ("n_io", "hidden"):
            value = getattr(self, name)
            if not is_int(value):
                raise TypeError(f"{name} must be an int, got {value!r}")
            if value <= 0:
                raise ValueError(f"{name} must be positive, got {value}")

    def parameter_count(self) -> int:
        """Weights and biases of the cell and readout."""
        gates = 3 if self.kind == "gru" else 1
        h, i = self.hidden, self.n_io
        return gates * (h * i + h * h + 2 * h) + i * h + i


class RecurrentPredictor(nn.Module):
    """An Elman RNN or a GRU with a linear readout: row t predicts row t + 1."""

    def __init__(self, config: PredictorConfig, *, seed: int | None = 0) -> None:
        super().__init__()
        self.config = config
        cell = nn.GRU if config.kind == "gru" else nn.RNN
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            self.rnn = cell(config.n_io, config.hidden, batch_first=True)
            self.readout = nn.Linear(config.hidden, config.n_io)

    def forward(
        self, inputs: torch.Tensor, state: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Teacher-forced pass: (N, T, 2k) -> outputs (N, T, 2k), state (1, N, hidden)."""
        out, state = self.rnn(inputs, state)
        return self.readout(out), state

    def rollout(
        self, inputs: torch.Tensor, keep: torch.Tensor, state: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Teacher-forced where ``keep`` (N, T) is true, own output fed back where false."""
        outputs, prev = [], torch.zeros_like(inputs[:, 0])
        for t in range(inputs.shape[1]):
            k = keep[:, t : t + 1].to(inputs.dtype)
            out, state = self.rnn((k * inputs[:, t] + (1 - k) * prev).unsqueeze(1), state)
            prev = self.readout(out[:, 0])
            outputs.append(prev)
        return torch.stack(outputs, dim=1), state  # type: ignore[return-value]


@dataclass(frozen=True)
class PredictorFit:
    """What :func:`fit_predictor` did: the cost per epoch, epochs and seconds."""

    loss_history: list[float]
    epochs: int
    seconds: float


def fit_predictor(
    module: RecurrentPredictor,
    sequences: Sequence[np.ndarray | torch.Tensor],
    config: FitConfig | None = None,
    *,
    progress: bool = True,
    **overrides: Any,
) -> PredictorFit:
    """Train ``module`` in place like :func:`hprnnpb.fit` trains an HP-RNNPB (no PB).

    Uses ``epochs``, ``lr``, ``seed``, ``input_noise``, ``input_dropout``, ``closed_loop``
    (and its mode, span and warm-up) and ``grad_clip`` of the :class:`~hprnnpb.FitConfig`;
    one epoch is one full-batch Adam update on Eq. energy. The PB-specific fields are
    ignored; early stopping and time caps are not offered.
    """
    from hprnnpb.learning import _closed_loop_share, _epoch_inputs, closed_loop_mask

    config = (config or FitConfig()).replace(**overrides) if overrides else config or FitConfig()
    batch = pad(sequences, width=module.config.n_io)
    generator = torch.Generator().manual_seed(config.seed)
    opt = torch.optim.Adam(module.parameters(), lr=config.lr)
    history: list[float] = []
    t0 = time.perf_counter()
    module.train()
    for epoch in progress_bar(range(config.epochs), enabled=progress, desc="fit[baseline]"):
        inputs = _epoch_inputs(batch, config, generator)
        share = _closed_loop_share(config, epoch)
        keep = closed_loop_mask(
            batch.lengths,
            inputs.shape[1],
            share,
            config.closed_loop_mode,
            config.closed_loop_span,
            generator,
        )
        outputs = module.rollout(inputs, keep)[0] if share > 0 else module(inputs)[0]
        loss = energy(outputs, batch.targets, batch.mask)
        value = float(loss.detach())
        if not np.isfinite(value):
            raise FloatingPointError(f"the cost became {value} at epoch {epoch}; lower lr")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if config.grad_clip is not None:
            nn.utils.clip_grad_norm_(module.parameters(), config.grad_clip)
        opt.step()
        history.append(value)
    module.eval()
    return PredictorFit(history, config.epochs, time.perf_counter() - t0)


def save_predictor(
    path: str | os.PathLike, module: RecurrentPredictor, metadata: dict[str, Any] | None = None
) -> Path:
    """Write the weights, config and plain-data metadata atomically."""
    from hprnnpb.checkpoint import plain

    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": asdict(module.config),
        "state_dict": {k: v.detach().cpu() for k, v in module.state_dict().items()},
        "metadata": plain(dict(metadata or {})),
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def load_predictor(path: str | os.PathLike) -> tuple[RecurrentPredictor, dict[str, Any]]:
    """Read a file of :func:`save_predictor`: ``(module, metadata)``."""
    what = "hprnnpb baseline predictor"
    payload = load_torch_file(path, what)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an {what} (no format {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path} has version {payload.get('version')!r}, need {VERSION}")
    try:
        module = RecurrentPredictor(PredictorConfig(**payload["config"]), seed=None)
        module.load_state_dict(payload["state_dict"])
        meta = dict(payload.get("metadata") or {})
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        line = str(exc).strip().splitlines()
        raise CheckpointError(f"{path} is a damaged {what}: {line[0] if line else exc}") from None
    module.eval()
    return module, meta


class StreamingPredictor:
    """One row at a time: teacher-forced on seen rows, closed loop on ``None``.

    :meth:`step` returns ``(estimate, next)``: the row itself (or its fill-in) and the
    prediction of the next row, both (2k,) float64; before anything was seen both are zeros.

    :param timing: as for :class:`~hprnnpb.online.OnlineRecognizer`: a network trained in
        event time (on the waypoints) steps at the stream's phase 0, and the rows move along
        the timing's profile towards its prediction in between.
    """

    def __init__(self, module: RecurrentPredictor, *, timing: DwellTiming | None = None) -> None:
        self._phase = phase_tracker_for(timing)
        self.module = module
        self.timing = timing
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._state: torch.Tensor | None = None
        self._next = np.zeros(self.module.config.n_io)
        self._waypoint = self._start = self._next
        self._seen = False
        if self._phase is not None:
            self._phase.reset()

    @torch.no_grad()
    def step(self, observation: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Consume a (2k,) row or ``None``."""
        row = None if observation is None else np.asarray(observation, float).reshape(-1)
        width = self.module.config.n_io
        if row is not None and row.shape != (width,):
            raise ValueError(
                f"observation must be a ({width},) row or None, got shape {np.shape(observation)}"
            )
        j = 0
        if self._phase is not None:
            self._phase.observe(row)
            j = self._phase.phase
            self._phase.advance()
        if row is None and not self._seen:
            zeros = np.zeros(self.module.config.n_io)
            return zeros, zeros
        estimate = self._next if row is None else row
        if j == 0:
            x = torch.as_tensor(estimate, dtype=torch.float32).view(1, 1, -1)
            out, self._state = self.module(x, self._state)
            self._waypoint, self._start = out[0, 0].double().numpy(), np.array(estimate)
        if self.timing is None:
            self._next = self._waypoint
        else:  # along the move's profile towards the predicted waypoint
            self._next = self.timing.along(estimate, j, self._waypoint, self._start)
        self._seen = True
        return np.array(estimate, dtype=float), self._next.copy()

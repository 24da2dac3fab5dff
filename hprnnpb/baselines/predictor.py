"""The learned baselines' network: an Elman RNN or a GRU with a linear readout."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from hpcommon.checks import ArgumentTypeError, is_int

__all__ = ["KINDS", "PredictorConfig", "RecurrentPredictor"]

#: Recurrent cell kinds.
KINDS: tuple[str, ...] = ("elman", "gru")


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
            raise ArgumentTypeError(f"kind must be a str, got {self.kind!r}")
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        for name in ("n_io", "hidden"):
            value = getattr(self, name)
            if not is_int(value):
                raise ArgumentTypeError(f"{name} must be an int, got {value!r}")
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

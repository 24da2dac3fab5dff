"""Network configuration (sizes default to the paper's Table "Network parameters")."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from hprnnpb import paper
from hprnnpb.validation import is_int


@dataclass(frozen=True)
class HPConfig:
    """Sizes of an HP-RNNPB network.

    Args:
        n_features: k, the number of feature (colour filter) layers. Input and output both
            have ``2 * k`` units: one (u, v) image-coordinate pair per layer.
        n_dorsal: size of the dorsal ("where") hidden layer, n_d.
        n_ventral: size of the ventral ("what") hidden layer, n_v.
        n_pb_dorsal: n_1, size of PB^d, which feeds the *ventral* layer through Wbar^v.
        n_pb_ventral: n_2, size of PB^v, which feeds the *dorsal* layer through Wbar^d.
        bias: add hidden biases ``b_d, b_v`` and output biases ``c_d, c_v``. The paper has
            none (``False``).
    """

    n_features: int = 2
    n_dorsal: int = paper.N_DORSAL
    n_ventral: int = paper.N_VENTRAL
    n_pb_dorsal: int = paper.N_PB_1
    n_pb_ventral: int = paper.N_PB_2
    bias: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "bias":
                if not isinstance(value, bool):
                    raise TypeError(f"HPConfig.bias must be a bool, got {value!r}")
                continue
            if not is_int(value):
                raise TypeError(f"HPConfig.{f.name} must be an int, got {value!r}")
            if value <= 0:
                raise ValueError(f"HPConfig.{f.name} must be positive, got {value}")
            object.__setattr__(self, f.name, int(value))

    @property
    def n_io(self) -> int:
        """Input size = output size = 2k."""
        return 2 * self.n_features

    def to_dict(self) -> dict[str, Any]:
        """A plain dict (for checkpoints and JSON)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HPConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown HPConfig keys {unknown}; expected a subset of {sorted(known)}"
            )
        return cls(**data)

"""The network's sizes: :class:`HPConfig`."""

from __future__ import annotations

from dataclasses import dataclass, fields

from hpcommon.settings import Settings, setting
from hprnnpb import paper

__all__ = ["HPConfig"]


@dataclass(frozen=True)
class HPConfig(Settings):
    """Sizes of an HP-RNNPB network (defaults: the paper's Table "Network parameters").

    :param n_features: k, the number of feature (colour filter) layers. Input and output both
        have ``2 * k`` units: one (u, v) image-coordinate pair per layer.
    :param n_dorsal: size of the dorsal ("where") hidden layer, n_d.
    :param n_ventral: size of the ventral ("what") hidden layer, n_v.
    :param n_pb_dorsal: n_1, size of PB^d, which feeds the *ventral* layer through Wbar^v.
    :param n_pb_ventral: n_2, size of PB^v, which feeds the *dorsal* layer through Wbar^d.
    :param bias: add hidden biases ``b_d, b_v`` and output biases ``c_d, c_v``. The paper has
        none (``False``).

    Example:
        >>> from hprnnpb import HPConfig
        >>> HPConfig(n_features=2).n_io
        4
    """

    n_features: int = setting(2, "k, feature (colour filter) layers; input = output = 2k units")
    n_dorsal: int = setting(paper.N_DORSAL, "dorsal ('where') hidden units, n_d")
    n_ventral: int = setting(paper.N_VENTRAL, "ventral ('what') hidden units, n_v")
    n_pb_dorsal: int = setting(paper.N_PB_1, "PB^d units (feed the ventral layer)")
    n_pb_ventral: int = setting(paper.N_PB_2, "PB^v units (feed the dorsal layer)")
    bias: bool = setting(False, "add hidden and output biases (the paper has none)")

    def __post_init__(self) -> None:
        self._check_types()
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "bias" and value <= 0:
                raise ValueError(f"HPConfig.{f.name} must be positive, got {value}")

    @property
    def n_io(self) -> int:
        """Input size = output size = 2k."""
        return 2 * self.n_features

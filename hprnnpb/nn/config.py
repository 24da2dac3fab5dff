"""The network's sizes: :class:`HPConfig`."""

from __future__ import annotations

from dataclasses import dataclass, fields

from hpcommon.checks import check_choice
from hpcommon.settings import Settings, setting
from hprnnpb import paper

__all__ = ["INPUTS", "READOUTS", "HPConfig"]

#: The readouts of Eq. hiddenoutputbetween an :class:`HPConfig` can choose.
READOUTS: tuple[str, ...] = ("paper", "what_where")
#: The input weights of Eq. input an :class:`HPConfig` can choose.
INPUTS: tuple[str, ...] = ("paper", "what_where")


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
    :param readout: how each stream reads out to the horizontal product (Eq.
        hiddenoutputbetween). ``"paper"``: ``x^d = U^d s^d`` and ``x^v = U^v s^v`` with a
        free (2k, n) matrix each, as printed. ``"what_where"``: the readouts are tied to the
        input's layout (k colour layers x one (u, v) pair). The ventral output has one value
        per colour layer, shared by that layer's u and v (it says *what*: which layer carries
        the object). The dorsal output has one (u, v) pair, shared by every layer (it says
        *where*). So ``s^o_{l,c} = x^v_l * x^d_c``. The equations are unchanged; only U^d,
        U^v (and c^d, c^v) are constrained (:meth:`HPRNNPB.readouts`).
    :param inputs: how each stream reads the input s^b (Eq. input). ``"paper"``: a free
        (n, 2k) matrix each, as printed. ``"what_where"``: the input weights are tied to the
        layout the other way round. The dorsal stream has one weight per coordinate, shared
        by every colour layer, so it sees ``(sum_l u_l, sum_l v_l)``: where, whatever the
        colour. The ventral stream has one weight per colour layer, shared by its u and v, so
        it sees ``u_l + v_l`` for each layer l: which layer is lit
        (:meth:`HPRNNPB.input_weights`).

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
    readout: str = setting(
        "paper",
        "readouts: 'paper' (free U^d, U^v) or 'what_where' (x^v one value per colour "
        "layer, x^d one (u, v) pair shared by the layers)",
        READOUTS,
    )
    inputs: str = setting(
        "paper",
        "input weights: 'paper' (free W^d, W^v) or 'what_where' (W^d one weight per "
        "coordinate shared by the layers, W^v one weight per layer)",
        INPUTS,
    )

    def __post_init__(self) -> None:
        self._check_types()
        check_choice("HPConfig.readout", self.readout, READOUTS)
        check_choice("HPConfig.inputs", self.inputs, INPUTS)
        for f in fields(self):
            value = getattr(self, f.name)
            if type(value) is int and value <= 0:  # the sizes (not bias, not the choices)
                raise ValueError(f"HPConfig.{f.name} must be positive, got {value}")

    @property
    def n_io(self) -> int:
        """Input size = output size = 2k."""
        return 2 * self.n_features

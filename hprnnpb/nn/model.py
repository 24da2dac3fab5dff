"""The HP-RNNPB network (paper section "Neural Dynamics").

Two Elman hidden layers share one input layer: the dorsal ("where") layer d and the ventral
("what") layer v. Each receives the activation of the *other* stream's PB units, and their
linear outputs are joined by the horizontal product. Parameter names follow the paper's
symbols in torch's (out, in) orientation:

==========  ==================  ======================================  ==========
name        shape               role                                    equation
==========  ==================  ======================================  ==========
``W_d``     (n_d, 2k)           input -> dorsal, w^d                    input
``W_v``     (n_v, 2k)           input -> ventral, w^v                   input
``V_d``     (n_d, n_d)          dorsal context, v^d                     input
``V_v``     (n_v, n_v)          ventral context, v^v                    input
``Wbar_d``  (n_d, n_pb_ventral) PB^v -> dorsal, wbar^d                  input
``Wbar_v``  (n_v, n_pb_dorsal)  PB^d -> ventral, wbar^v                 input
``U_d``     (2k, n_d)           dorsal -> x^d, u^d                      hiddenoutputbetween
``U_v``     (2k, n_v)           ventral -> x^v, u^v                     hiddenoutputbetween
==========  ==================  ======================================  ==========

With ``bias=True`` the hidden biases ``b_d, b_v`` and output biases ``c_d, c_v`` are added
(the paper has none).

With ``readout="what_where"`` (:class:`~hprnnpb.nn.config.HPConfig`) the readout parameters
are smaller and tied to the input's layout: ``U_d`` is (2, n_d), one (u, v) row pair shared
by every colour layer, and ``U_v`` is (k, n_v), one row per colour layer shared by its u and
v (``c_d``: (2,), ``c_v``: (k,)). :meth:`HPRNNPB.readouts` expands them to the (2k, n)
matrices of Eq. hiddenoutputbetween, so every equation and kernel is unchanged. With
``inputs="what_where"`` the input weights are tied the other way round: ``W_d`` is
(n_d, 2), one column per coordinate shared by every layer, and ``W_v`` is (n_v, k), one
column per colour layer shared by its u and v; :meth:`HPRNNPB.input_weights` expands them.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from hpcommon.checks import ArgumentTypeError
from hprnnpb import paper
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.functional import horizontal_product, lecun_tanh
from hprnnpb.nn.pb import PB
from hprnnpb.nn.recurrence import tanh_recurrence
from hprnnpb.nn.rollout import mixed_rollout

__all__ = ["HPRNNPB", "State"]

State = tuple[torch.Tensor, torch.Tensor]
"""Recurrent context (s^d(t), s^v(t)), shapes (N, n_d) and (N, n_v)."""


class HPRNNPB(nn.Module):
    """Horizontal-product Elman network with parametric bias units.

    :param config: the network sizes.
    :param seed: seed of the weight initialisation (``None``: torch's global generator).
        Weights are drawn from U(-1/sqrt(fan_in), 1/sqrt(fan_in)) like ``nn.Linear``.
    """

    def __init__(self, config: HPConfig | None = None, *, seed: int | None = None) -> None:
        super().__init__()
        self.config = config = config or HPConfig()
        k2, nd, nv = config.n_io, config.n_dorsal, config.n_ventral
        shapes: dict[str, tuple[int, ...]] = {
            "W_d": (nd, k2),
            "W_v": (nv, k2),
            "V_d": (nd, nd),
            "V_v": (nv, nv),
            "Wbar_d": (nd, config.n_pb_ventral),
            "Wbar_v": (nv, config.n_pb_dorsal),
            "U_d": (k2, nd),
            "U_v": (k2, nv),
        }
        out_d, out_v = k2, k2
        if config.readout == "what_where":
            out_d, out_v = 2, config.n_features
            shapes.update({"U_d": (out_d, nd), "U_v": (out_v, nv)})
        if config.inputs == "what_where":
            shapes.update({"W_d": (nd, 2), "W_v": (nv, config.n_features)})
        if config.bias:
            shapes.update({"b_d": (nd,), "b_v": (nv,), "c_d": (out_d,), "c_v": (out_v,)})
        for name, shape in shapes.items():
            self.register_parameter(name, nn.Parameter(torch.empty(shape)))
        self.reset_parameters(seed)

    # The parameters, declared for type checkers and readers.
    W_d: nn.Parameter
    W_v: nn.Parameter
    V_d: nn.Parameter
    V_v: nn.Parameter
    Wbar_d: nn.Parameter
    Wbar_v: nn.Parameter
    U_d: nn.Parameter
    U_v: nn.Parameter

    #: Parameters of each stream; the paper's optimizer gives them different rates.
    DORSAL = ("W_d", "V_d", "Wbar_d", "U_d", "b_d", "c_d")
    VENTRAL = ("W_v", "V_v", "Wbar_v", "U_v", "b_v", "c_v")

    def reset_parameters(self, seed: int | None = None) -> None:
        """Re-draw every weight; biases start at zero."""
        gen = torch.Generator().manual_seed(seed) if seed is not None else None
        with torch.no_grad():
            for _name, p in self.named_parameters():
                if p.ndim == 1:
                    p.zero_()
                    continue
                bound = 1.0 / math.sqrt(p.shape[1])
                values = torch.rand(p.shape, generator=gen, dtype=torch.float64)
                p.copy_((2.0 * values - 1.0) * bound)

    @property
    def device(self) -> torch.device:
        """Where the parameters live."""
        return self.W_d.device

    @property
    def dtype(self) -> torch.dtype:
        """The parameters' floating-point type."""
        return self.W_d.dtype

    def _bias(self, name: str) -> torch.Tensor | None:
        return getattr(self, name) if self.config.bias else None

    def initial_state(self, n: int) -> State:
        """Initial context s(0) = 0 for ``n`` sequences."""
        kw = {"dtype": self.dtype, "device": self.device}
        return (
            torch.zeros(n, self.config.n_dorsal, **kw),
            torch.zeros(n, self.config.n_ventral, **kw),
        )

    def _check(self, inputs: torch.Tensor, pb: PB, state: State | None) -> None:
        if not isinstance(pb, PB):
            raise ArgumentTypeError(f"pb must be a hprnnpb.PB, got {type(pb).__name__}")
        n = inputs.shape[0]
        if inputs.shape[1] < 1:
            raise ValueError(f"inputs must hold at least one time step, got {tuple(inputs.shape)}")
        if inputs.shape[-1] != self.config.n_io:
            raise ValueError(
                f"inputs must have {self.config.n_io} features (2 x n_features), "
                f"got shape {tuple(inputs.shape)}"
            )
        if len(pb) not in (1, n):
            raise ValueError(f"pb holds {len(pb)} sequences but inputs hold {n}")
        if (
            pb.rho_d.shape[1] != self.config.n_pb_dorsal
            or pb.rho_v.shape[1] != self.config.n_pb_ventral
        ):
            raise ValueError(
                f"pb sizes (rho_d {tuple(pb.rho_d.shape)}, rho_v {tuple(pb.rho_v.shape)}) do not "
                f"match the config (n_pb_dorsal={self.config.n_pb_dorsal}, "
                f"n_pb_ventral={self.config.n_pb_ventral})"
            )
        if state is not None:
            s_d, s_v = state
            want = ((n, self.config.n_dorsal), (n, self.config.n_ventral))
            if (tuple(s_d.shape), tuple(s_v.shape)) != want:
                raise ValueError(
                    f"state shapes {tuple(s_d.shape)}, {tuple(s_v.shape)} != expected {want}"
                )

    def _pb_values(self, pb: PB) -> tuple[torch.Tensor, torch.Tensor]:
        pb_d, pb_v = pb.to(dtype=self.dtype, device=self.device).values
        return pb_d, pb_v

    def input_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``(W^d, W^v)`` of Eq. input, shapes (n_d, 2k) and (n_v, 2k), differentiable in the
        parameters.

        ``inputs="paper"``: the parameters themselves. ``inputs="what_where"``: the tied
        expansion over the layout ``(u_1, v_1, ..., u_k, v_k)``. Column ``(l, c)`` of W^d is
        the dorsal column c for every layer l, and column ``(l, c)`` of W^v is the ventral
        column l for both coordinates c.
        """
        if self.config.inputs == "what_where":
            k = self.config.n_features
            return self.W_d.repeat(1, k), self.W_v.repeat_interleave(2, dim=1)
        return self.W_d, self.W_v

    def readouts(
        self,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """``(U^d, U^v, c^d, c^v)`` of Eq. hiddenoutputbetween, shapes (2k, n_d), (2k, n_v)
        and (2k,) (``None`` without biases), differentiable in the parameters.

        ``readout="paper"``: the parameters themselves. ``readout="what_where"``: the tied
        expansion over the layout ``(u_1, v_1, ..., u_k, v_k)``. Row ``(l, c)`` of U^d is the
        dorsal row c for every layer l, and row ``(l, c)`` of U^v is the ventral row l for
        both coordinates c. The gradient of a shared row is the sum over its copies.
        """
        u_d, u_v, c_d, c_v = self.U_d, self.U_v, self._bias("c_d"), self._bias("c_v")
        if self.config.readout == "what_where":
            k = self.config.n_features
            u_d, u_v = u_d.repeat(k, 1), u_v.repeat_interleave(2, dim=0)
            if c_d is not None and c_v is not None:
                c_d, c_v = c_d.repeat(k), c_v.repeat_interleave(2)
        return u_d, u_v, c_d, c_v

    def readout(self, s_d: torch.Tensor, s_v: torch.Tensor) -> torch.Tensor:
        """Eqs. hiddenoutputbetween and horizontal: ``s^o = (U^d s^d) * (U^v s^v)``."""
        u_d, u_v, c_d, c_v = self.readouts()
        x_d = nn.functional.linear(s_d, u_d, c_d)
        x_v = nn.functional.linear(s_v, u_v, c_v)
        return horizontal_product(x_d, x_v)

    def step(self, s_b: torch.Tensor, pb: PB, state: State) -> tuple[torch.Tensor, State]:
        """One time step, literally as printed in the paper.

        Eq. input:  y^d(t) = W^d s^b(t) + V^d s^d(t-1) + Wbar^d PB^v,
                    y^v(t) = W^v s^b(t) + V^v s^v(t-1) + Wbar^v PB^d;
        Eq. hidden: s^{d/v}(t) = 1.7159 tanh(2/3 y^{d/v}(t));
        Eqs. hiddenoutputbetween, horizontal: s^o(t) = (U^d s^d(t)) * (U^v s^v(t)).

        :param s_b: input s^b(t), (N, 2k).
        :param pb: parametric bias (N or 1 sequences).
        :param state: context (s^d(t-1), s^v(t-1)).

        :return: (s^o(t), (s^d(t), s^v(t))).
        """
        if s_b.ndim != 2:
            raise ValueError(f"s_b must be (N, 2k), got {tuple(s_b.shape)}")
        self._check(s_b.unsqueeze(1), pb, state)
        pb_d, pb_v = self._pb_values(pb)
        s_d_prev, s_v_prev = state
        w_d, w_v = self.input_weights()
        y_d = s_b @ w_d.T + s_d_prev @ self.V_d.T + pb_v @ self.Wbar_d.T
        y_v = s_b @ w_v.T + s_v_prev @ self.V_v.T + pb_d @ self.Wbar_v.T
        if self.config.bias:
            y_d = y_d + self.b_d
            y_v = y_v + self.b_v
        s_d = lecun_tanh(y_d)
        s_v = lecun_tanh(y_v)
        return self.readout(s_d, s_v), (s_d, s_v)

    def folded(self) -> FoldedWeights:
        """The weights with the 2/3 and 1.7159 of Eq. hidden folded in (``h = s / 1.7159``),
        differentiable: see :mod:`hprnnpb.nn.folded`."""
        return FoldedWeights.from_model(self)

    def _constant(self, f: FoldedWeights, pb: PB, n: int) -> torch.Tensor:
        """Eq. input's per-sequence constant, folded, for ``n`` sequences: (n, H)."""
        return f.constant(torch.cat(self._pb_values(pb), dim=1)).expand(n, -1)

    def _prepare(
        self, inputs: torch.Tensor, pb: PB, state: State | None
    ) -> tuple[torch.Tensor, State | None, bool]:
        """Batch an unbatched (T, 2k) call, check shapes, move to the model's dtype."""
        unbatched = inputs.ndim == 2
        if unbatched:
            inputs = inputs.unsqueeze(0)
            if state is not None:
                state = (state[0].reshape(1, -1), state[1].reshape(1, -1))
        if inputs.ndim != 3:
            raise ValueError(f"inputs must be (N, T, 2k) or (T, 2k), got {tuple(inputs.shape)}")
        self._check(inputs, pb, state)
        return inputs.to(dtype=self.dtype, device=self.device), state, unbatched

    def _initial_h(self, n: int, hidden: int, state: State | None) -> torch.Tensor:
        if state is None:
            return torch.zeros(n, hidden, dtype=self.dtype, device=self.device)
        return torch.cat(state, dim=1).to(dtype=self.dtype, device=self.device) / paper.LECUN_A

    def forward(
        self, inputs: torch.Tensor, pb: PB, state: State | None = None
    ) -> tuple[torch.Tensor, State]:
        """Teacher-forced pass over whole sequences (the fast path).

        The same equations as :meth:`step`, with 2/3 and 1.7159 folded into the weights so
        that both streams run as one block-diagonal :func:`tanh_recurrence`.

        :param inputs: s^b(1..T), (N, T, 2k) or (T, 2k) for one sequence.
        :param pb: parametric bias for the N sequences (or one, shared).
        :param state: context to start from; ``None`` is s(0) = 0.

        :return: outputs s^o(1..T) with the shape of ``inputs`` (row t predicts s^b(t+1)), and
            the context after the last step.
        """
        inputs, state, unbatched = self._prepare(inputs, pb, state)
        n, steps = inputs.shape[0], inputs.shape[1]
        nd = self.config.n_dorsal
        f = self.folded()
        # Eq. input, time-major, with 2/3 folded in: z(t) = W s^b(t) + c.
        z = torch.addmm(
            self._constant(f, pb, n).repeat(steps, 1),
            inputs.transpose(0, 1).reshape(-1, inputs.shape[2]),
            f.W.T,
        ).view(steps, n, -1)
        h0 = self._initial_h(n, f.W.shape[0], state)
        # Eq. hidden: s = 1.7159 h; the 1.7159 is folded into the readout.
        h = tanh_recurrence(z, h0, f.A, (nd, self.config.n_ventral))
        h_d, h_v = h[..., :nd], h[..., nd:]
        bias = self.config.bias
        x_d = nn.functional.linear(h_d, f.U_d, f.c_d if bias else None)
        x_v = nn.functional.linear(h_v, f.U_v, f.c_v if bias else None)
        outputs = horizontal_product(x_d, x_v).transpose(0, 1)
        return self._finish(outputs, h[-1], unbatched)

    def _finish(
        self, outputs: torch.Tensor, h_last: torch.Tensor, unbatched: bool
    ) -> tuple[torch.Tensor, State]:
        nd, scale = self.config.n_dorsal, paper.LECUN_A
        s_d, s_v = scale * h_last[:, :nd], scale * h_last[:, nd:]
        if unbatched:
            return outputs[0], (s_d[0], s_v[0])
        return outputs, (s_d, s_v)

    def rollout(
        self,
        inputs: torch.Tensor,
        pb: PB,
        keep: torch.Tensor | None = None,
        state: State | None = None,
        prev_output: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, State]:
        """Teacher-forced where ``keep`` is true, closed loop where it is false.

        Where ``keep[i, t]`` is false the input of step t is the network's own output of step
        t - 1 (the prediction mode's feedback), not ``inputs[i, t]``; the gradient flows
        through both paths (:mod:`hprnnpb.nn.rollout`). ``keep=None`` (or all true) is
        :meth:`forward`.

        :param inputs: s^b(1..T), (N, T, 2k) or (T, 2k); rows where ``keep`` is false are unused.
        :param pb: parametric bias for the N sequences (or one, shared).
        :param keep: (N, T) or (T,) booleans (or 0/1 floats).
        :param state: context to start from; ``None`` is s(0) = 0.
        :param prev_output: the output fed back at step 1 if ``keep`` is false there, (N, 2k) or
            (2k,); ``None`` is zeros.

        :return: outputs (the shape of ``inputs``) and the context after the last step.
        """
        if keep is None and prev_output is None:
            return self.forward(inputs, pb, state)
        inputs, state, unbatched = self._prepare(inputs, pb, state)
        n, steps, width = inputs.shape
        keep_t = torch.ones(n, steps) if keep is None else torch.as_tensor(keep)
        keep_t = keep_t.reshape(n, steps).to(dtype=self.dtype, device=self.device)
        if prev_output is None:
            y0 = torch.zeros(n, width, dtype=self.dtype, device=self.device)
        else:
            y0 = torch.as_tensor(prev_output).to(dtype=self.dtype, device=self.device)
            y0 = y0.reshape(-1, width).expand(n, width)
        f = self.folded()
        h0 = self._initial_h(n, f.W.shape[0], state)
        y, h = mixed_rollout(
            inputs.transpose(0, 1),
            keep_t.transpose(0, 1),
            f.W,
            self._constant(f, pb, n),
            f.A,
            f.U_d,
            f.U_v,
            f.c_d,
            f.c_v,
            h0,
            y0,
        )
        return self._finish(y.transpose(0, 1), h[-1], unbatched)

    def extra_repr(self) -> str:
        c = self.config
        return (
            f"n_features={c.n_features}, n_dorsal={c.n_dorsal}, n_ventral={c.n_ventral}, "
            f"n_pb_dorsal={c.n_pb_dorsal}, n_pb_ventral={c.n_pb_ventral}, bias={c.bias}, "
            f"readout={c.readout!r}, inputs={c.inputs!r}"
        )

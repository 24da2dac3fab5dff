"""The network's equations: a literal NumPy reference, the fast path, gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, PB, HPConfig
from hprnnpb.nn.recurrence import TanhRecurrence, tanh_recurrence
from hprnnpb.nn.reference import reference_forward


def numpy_reference(model: HPRNNPB, x: np.ndarray, rho_d: np.ndarray, rho_v: np.ndarray):
    """The paper's equations typed out element by element (one sequence, float64)."""
    p = {k: v.detach().double().numpy() for k, v in model.state_dict().items()}
    f = lambda y: 1.7159 * np.tanh(2.0 / 3.0 * y)  # noqa: E731  Eqs. hidden, PB-trans
    pb_d, pb_v = f(rho_d), f(rho_v)
    nd, nv = p["V_d"].shape[0], p["V_v"].shape[0]
    s_d, s_v = np.zeros(nd), np.zeros(nv)
    out = []
    for t in range(len(x)):
        y_d = np.array(
            [
                sum(x[t, i] * p["W_d"][l, i] for i in range(x.shape[1]))
                + sum(s_d[j] * p["V_d"][l, j] for j in range(nd))
                + sum(pb_v[n] * p["Wbar_d"][l, n] for n in range(len(pb_v)))
                for l in range(nd)
            ]
        )
        y_v = np.array(
            [
                sum(x[t, i] * p["W_v"][j, i] for i in range(x.shape[1]))
                + sum(s_v[jj] * p["V_v"][j, jj] for jj in range(nv))
                + sum(pb_d[n] * p["Wbar_v"][j, n] for n in range(len(pb_d)))
                for j in range(nv)
            ]
        )
        s_d, s_v = f(y_d), f(y_v)
        x_d = p["U_d"] @ s_d
        x_v = p["U_v"] @ s_v
        out.append(x_d * x_v)  # Eq. horizontal
    return np.array(out)


@pytest.fixture
def small() -> HPRNNPB:
    return HPRNNPB(HPConfig(n_features=2, n_dorsal=5, n_ventral=4), seed=3).double()


def test_state_dict_uses_the_papers_symbols() -> None:
    keys = set(HPRNNPB(HPConfig()).state_dict())
    assert keys == {"W_d", "W_v", "V_d", "V_v", "Wbar_d", "Wbar_v", "U_d", "U_v"}
    with_bias = set(HPRNNPB(HPConfig(bias=True)).state_dict())
    assert with_bias - keys == {"b_d", "b_v", "c_d", "c_v"}
    m = HPRNNPB(HPConfig(n_features=3, n_dorsal=7, n_ventral=6, n_pb_dorsal=2, n_pb_ventral=4))
    assert tuple(m.Wbar_d.shape) == (7, 4)  # PB^v feeds the dorsal layer
    assert tuple(m.Wbar_v.shape) == (6, 2)  # PB^d feeds the ventral layer
    assert tuple(m.U_d.shape) == (6, 7) and tuple(m.W_v.shape) == (6, 6)


def test_step_matches_the_literal_equations(small: HPRNNPB) -> None:
    rng = np.random.default_rng(0)
    x = rng.random((6, 4))
    rho_d, rho_v = np.array([0.7]), np.array([-1.2])
    want = numpy_reference(small, x, rho_d, rho_v)
    got, _ = reference_forward(small, torch.tensor(x)[None], PB(rho_d, rho_v))
    np.testing.assert_allclose(got[0].detach().numpy(), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("bias", [False, True])
def test_fast_path_matches_reference_in_outputs_and_gradients(bias: bool) -> None:
    torch.manual_seed(0)
    m = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=5, n_pb_dorsal=2, bias=bias), seed=1).double()
    with torch.no_grad():
        for p in m.parameters():
            p.add_(0.3 * torch.randn_like(p))
    x = torch.rand(3, 9, 4, dtype=torch.float64)
    rho_d = torch.randn(3, 2, dtype=torch.float64, requires_grad=True)
    rho_v = torch.randn(3, 1, dtype=torch.float64, requires_grad=True)
    state = (torch.randn(3, 6, dtype=torch.float64), torch.randn(3, 5, dtype=torch.float64))

    def grads(fn):
        m.zero_grad()
        rho_d.grad = rho_v.grad = None
        out, (s_d, s_v) = fn(m, x, PB(rho_d, rho_v), state)
        (out.square().sum() + s_d.sum() + 0.5 * s_v.sum()).backward()
        g = [p.grad.clone() for p in m.parameters()] + [rho_d.grad.clone(), rho_v.grad.clone()]
        return out.detach(), (s_d.detach(), s_v.detach()), g

    out_f, st_f, g_f = grads(HPRNNPB.forward)
    out_r, st_r, g_r = grads(reference_forward)
    torch.testing.assert_close(out_f, out_r, rtol=0, atol=1e-6)
    torch.testing.assert_close(st_f, st_r, rtol=0, atol=1e-6)
    for a, b in zip(g_f, g_r, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)


def test_fast_path_matches_reference_in_float32() -> None:
    m = HPRNNPB(HPConfig(n_dorsal=7, n_ventral=3, n_pb_dorsal=2), seed=4)
    x = torch.rand(2, 30, 4)
    pb = PB(torch.randn(2, 2), torch.randn(2, 1))
    with torch.no_grad():
        torch.testing.assert_close(m(x, pb)[0], reference_forward(m, x, pb)[0], atol=2e-5, rtol=0)


def test_state_lets_streaming_continue(small: HPRNNPB) -> None:
    x = torch.rand(2, 10, 4, dtype=torch.float64)
    pb = PB(torch.randn(2, 1), torch.randn(2, 1))
    whole, _ = small(x, pb)
    first, state = small(x[:, :4], pb)
    rest, _ = small(x[:, 4:], pb, state)
    torch.testing.assert_close(torch.cat([first, rest], 1), whole, rtol=0, atol=1e-12)
    single, _ = small(x[0], pb[0])  # unbatched (T, 2k)
    torch.testing.assert_close(single, whole[0], rtol=0, atol=1e-12)


def test_gradcheck_of_the_fused_recurrence() -> None:
    torch.manual_seed(0)
    z = torch.randn(5, 2, 6, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(2, 6, dtype=torch.float64, requires_grad=True)
    a = (0.4 * torch.randn(6, 6, dtype=torch.float64)).requires_grad_()
    assert torch.autograd.gradcheck(TanhRecurrence.apply, (z, h0, a, None))
    # Declared block-diagonal: the gradient reaches the blocks that build A.
    a1 = a[:4, :4].detach().clone().requires_grad_()
    a2 = a[4:, 4:].detach().clone().requires_grad_()

    def blocked(z: torch.Tensor, h: torch.Tensor, b1: torch.Tensor, b2: torch.Tensor):
        return tanh_recurrence(z, h, torch.block_diag(b1, b2), (4, 2))

    assert torch.autograd.gradcheck(blocked, (z, h0, a1, a2))


def test_gradcheck_of_the_model_wrt_pb_and_weights(small: HPRNNPB) -> None:
    x = torch.rand(2, 5, 4, dtype=torch.float64)
    rho_d = torch.randn(2, 1, dtype=torch.float64, requires_grad=True)
    rho_v = torch.randn(2, 1, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda d, v: small(x, PB(d, v))[0], (rho_d, rho_v))
    w = small.V_v.detach().clone().requires_grad_()

    def with_v(v: torch.Tensor) -> torch.Tensor:
        return torch.func.functional_call(small, {"V_v": v}, (x, PB(rho_d, rho_v)))[0]

    assert torch.autograd.gradcheck(with_v, (w,))


def test_torch_loop_path_agrees_with_numpy_path() -> None:
    """The kernels run on NumPy arrays (on the CPU) and torch tensors (elsewhere) alike."""
    from hprnnpb.nn import kernels as k

    rng = np.random.default_rng(1)
    z, h0, a = rng.normal(size=(7, 3, 4)), rng.normal(size=(3, 4)), 0.3 * rng.normal(size=(4, 4))
    np.testing.assert_allclose(
        k.hidden_loop(z, h0, a.T),
        k.hidden_loop(torch.tensor(z), torch.tensor(h0), torch.tensor(a.T)).numpy(),
        atol=1e-12,
    )
    g, h = rng.normal(size=(7, 3, 4)), np.tanh(rng.normal(size=(7, 3, 4)))
    for x, y in zip(
        k.hidden_loop_backward(g, h, a),
        k.hidden_loop_backward(*map(torch.tensor, (g, h, a))),
        strict=True,
    ):
        np.testing.assert_allclose(x, y.numpy(), atol=1e-12)


def test_float32_default_and_to_double() -> None:
    m = HPRNNPB(HPConfig(n_dorsal=3, n_ventral=3), seed=0)
    assert m.dtype == torch.float32
    out, _ = m(torch.rand(1, 4, 4), PB.zeros(1, m.config))
    assert out.dtype == torch.float32
    m64 = m.to(torch.float64)
    assert m64(torch.rand(1, 4, 4), PB.zeros(1, m.config))[0].dtype == torch.float64


def test_seeded_initialisation_is_reproducible() -> None:
    a, b = HPRNNPB(HPConfig(), seed=5), HPRNNPB(HPConfig(), seed=5)
    c = HPRNNPB(HPConfig(), seed=6)
    assert all(torch.equal(a.state_dict()[k], b.state_dict()[k]) for k in a.state_dict())
    assert not torch.equal(a.W_d, c.W_d)


@pytest.mark.parametrize(
    ("inputs", "pb", "match"),
    [
        (torch.rand(2, 5, 3), PB.zeros(2, HPConfig()), "4 features"),
        (torch.rand(2, 5, 4), PB.zeros(3, HPConfig()), "3 sequences"),
        (torch.rand(2, 5, 4), PB(torch.zeros(2, 2), torch.zeros(2, 1)), "do not match"),
        (torch.rand(5), PB.zeros(1, HPConfig()), r"\(N, T, 2k\)"),
        (torch.rand(1, 0, 4), PB.zeros(1, HPConfig()), "at least one time step"),
    ],
)
def test_bad_inputs_raise_clear_errors(inputs: torch.Tensor, pb: PB, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        HPRNNPB(HPConfig())(inputs, pb)


def test_pb_must_be_a_pb() -> None:
    with pytest.raises(TypeError, match=r"hprnnpb\.PB"):
        HPRNNPB(HPConfig())(torch.rand(1, 3, 4), (torch.zeros(1, 1), torch.zeros(1, 1)))

"""The mixed teacher-forced / closed-loop rollout against the literal step loop."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, PB, HPConfig
from hprnnpb.nn.rollout import MixedRollout, mixed_rollout


def literal_rollout(model: HPRNNPB, x: torch.Tensor, pb: PB, keep: torch.Tensor, y0: torch.Tensor):
    """Loop HPRNNPB.step, feeding the previous output where keep is false."""
    state, prev, outs = model.initial_state(x.shape[0]), y0, []
    for t in range(x.shape[1]):
        k = keep[:, t].to(x.dtype)[:, None]
        prev, state = model.step(k * x[:, t] + (1 - k) * prev, pb, state)
        outs.append(prev)
    return torch.stack(outs, 1), state


@pytest.mark.parametrize("bias", [False, True])
def test_rollout_matches_the_step_loop_in_outputs_state_and_gradients(bias: bool) -> None:
    cfg = HPConfig(n_dorsal=5, n_ventral=7, n_pb_dorsal=2, n_pb_ventral=1, bias=bias)
    model = HPRNNPB(cfg, seed=1).double()
    if bias:
        with torch.no_grad():
            for name in ("b_d", "b_v", "c_d", "c_v"):
                getattr(model, name).normal_(generator=torch.Generator().manual_seed(2))
    g = torch.Generator().manual_seed(0)
    x = torch.rand(3, 9, 4, dtype=torch.float64, generator=g)
    keep = torch.rand(3, 9, generator=g) > 0.5
    keep[0, 0], keep[1, 0] = True, False  # sequence 1 starts closed loop from y0
    y0 = torch.rand(3, 4, dtype=torch.float64, generator=g)
    rho_d = torch.randn(3, 2, dtype=torch.float64, generator=g, requires_grad=True)
    rho_v = torch.randn(3, 1, dtype=torch.float64, generator=g, requires_grad=True)
    params = [rho_d, rho_v, *model.parameters()]

    ref, ref_state = literal_rollout(model, x, PB(rho_d, rho_v), keep, y0)
    out, state = model.rollout(x, PB(rho_d, rho_v), keep, prev_output=y0)
    torch.testing.assert_close(out, ref, atol=1e-12, rtol=0)
    torch.testing.assert_close(state[1], ref_state[1], atol=1e-12, rtol=0)

    def loss(o, s):
        return (o**2).sum() + (s[0] ** 3).sum() + s[1].sum()

    g_ref = torch.autograd.grad(loss(ref, ref_state), params)
    g_new = torch.autograd.grad(loss(out, state), params)
    for a, b in zip(g_ref, g_new, strict=True):
        torch.testing.assert_close(b, a, atol=1e-10, rtol=1e-9)


def test_all_true_keep_is_the_teacher_forced_pass() -> None:
    model = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=6), seed=0).double()
    x = torch.rand(2, 7, 4, dtype=torch.float64)
    pb = PB(torch.randn(2, 1), torch.randn(2, 1))
    fast, _ = model(x, pb)
    mixed, _ = model.rollout(x, pb, torch.ones(2, 7, dtype=torch.bool), prev_output=torch.zeros(4))
    torch.testing.assert_close(mixed, fast, atol=1e-12, rtol=0)


@pytest.mark.parametrize("all_kept", [False, True], ids=["mixed", "teacher_forced"])
def test_gradcheck_of_the_kernel(all_kept: bool) -> None:
    g = torch.Generator().manual_seed(4)
    T, N, I, nd, nv = 5, 2, 4, 3, 2
    H = nd + nv

    def r(*shape, scale=0.5):
        return (scale * torch.randn(*shape, dtype=torch.float64, generator=g)).requires_grad_()

    keep = (torch.rand(T, N, generator=g) > 0.4).double()
    if all_kept:  # the kernel's batched teacher-forced path
        keep = torch.ones_like(keep)
    inputs = (r(T, N, I), r(H, I), r(N, H), r(nd, nd), r(nv, nv), r(I, nd), r(I, nv), r(I), r(I))
    inputs += (r(N, H), r(N, I))

    def fn(x, W, c, A_d, A_v, Ud, Uv, cd, cv, h0, y0):
        A = torch.block_diag(A_d, A_v)  # the kernel's A is block-diagonal (two streams)
        _, h, _, _, y = MixedRollout.apply(x, keep, W, c, A, Ud, Uv, cd, cv, h0, y0)
        return y, h

    assert torch.autograd.gradcheck(fn, inputs)


def test_rollout_checks_shapes() -> None:
    z = torch.zeros
    with pytest.raises(ValueError, match="keep must have shape"):
        mixed_rollout(
            z(3, 2, 4),
            z(3, 3),
            z(5, 4),
            z(2, 5),
            z(5, 5),
            z(4, 3),
            z(4, 2),
            z(4),
            z(4),
            z(2, 5),
            z(2, 4),
        )


def test_generate_is_one_rollout_and_matches_float64_step_loop() -> None:
    from hprnnpb import generate

    model = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=5), seed=2).double()
    pb = PB(torch.tensor([[0.3]]), torch.tensor([[-0.7]]))
    prefix = np.random.default_rng(0).uniform(0.2, 0.8, (3, 4))
    gen = generate(model, pb, prefix, 6)
    with torch.no_grad():
        out, state = model(torch.as_tensor(prefix), pb)
        cur, want = out[-1:], [out[-1].numpy()]
        state = (state[0][None], state[1][None])
        for _ in range(5):
            cur, state = model.step(cur, pb, state)
            want.append(cur[0].numpy())
    np.testing.assert_allclose(gen, np.array(want), atol=1e-12)

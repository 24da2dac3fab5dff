"""The ``what_where`` readout: the tied (what x where) form of Eq. hiddenoutputbetween."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, PB, HPConfig, fit, load, save
from hprnnpb.inference.lesion import lesioned, stream_means
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.kernels import readout
from hprnnpb.nn.reference import reference_forward


def tied(k: int = 2, bias: bool = True, seed: int = 0, inputs: str = "paper") -> HPRNNPB:
    config = HPConfig(
        n_features=k, n_dorsal=5, n_ventral=4, bias=bias, readout="what_where", inputs=inputs
    )
    model = HPRNNPB(config, seed=seed).double()
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(7)))
    return model


def literal_outputs(model: HPRNNPB, x: np.ndarray, rho_d: float, rho_v: float) -> np.ndarray:
    """Eqs. input, hidden and the tied readout typed out: s^o_{l,c} = x^v_l * x^d_c."""
    p = {k: v.detach().double().numpy() for k, v in model.state_dict().items()}
    f = lambda y: 1.7159 * np.tanh(2.0 / 3.0 * y)  # noqa: E731  Eqs. hidden, PB-trans
    k = model.config.n_features
    s_d, s_v = np.zeros(p["V_d"].shape[0]), np.zeros(p["V_v"].shape[0])
    out = []
    for row in x:
        seen_d, seen_v = row, row
        if model.config.inputs == "what_where":
            pairs = row.reshape(k, 2)
            seen_d = pairs.sum(axis=0)  # where: (sum_l u_l, sum_l v_l)
            seen_v = pairs.sum(axis=1)  # what: u_l + v_l for each layer
        s_d = f(p["W_d"] @ seen_d + p["V_d"] @ s_d + p["Wbar_d"][:, 0] * f(rho_v) + p["b_d"])
        s_v = f(p["W_v"] @ seen_v + p["V_v"] @ s_v + p["Wbar_v"][:, 0] * f(rho_d) + p["b_v"])
        where = [p["U_d"][c] @ s_d + p["c_d"][c] for c in range(2)]  # one (u, v) pair
        what = [p["U_v"][l] @ s_v + p["c_v"][l] for l in range(k)]  # one value per layer
        out.append([what[l] * where[c] for l in range(k) for c in range(2)])
    return np.array(out)


def test_parameters_are_tied_to_the_layout() -> None:
    model = tied(k=3)
    assert tuple(model.U_d.shape) == (2, 5) and tuple(model.U_v.shape) == (3, 4)
    assert tuple(model.c_d.shape) == (2,) and tuple(model.c_v.shape) == (3,)
    u_d, u_v, c_d, c_v = model.readouts()
    assert tuple(u_d.shape) == (6, 5) and tuple(u_v.shape) == (6, 4)
    assert torch.equal(u_d[4:6], model.U_d) and torch.equal(u_v[2], u_v[3])
    assert torch.equal(c_d, model.c_d.repeat(3))
    assert torch.equal(c_v[4:6], model.c_v[2].repeat(2))
    paper = HPRNNPB(HPConfig(n_dorsal=5, n_ventral=4))
    assert paper.readouts()[0] is paper.U_d  # the paper's readout is the parameter itself
    assert paper.input_weights()[1] is paper.W_v
    both = HPRNNPB(HPConfig(n_features=3, n_dorsal=5, n_ventral=4, inputs="what_where"))
    assert tuple(both.W_d.shape) == (5, 2) and tuple(both.W_v.shape) == (4, 3)
    w_d, w_v = both.input_weights()
    assert torch.equal(w_d[:, 4:6], both.W_d) and torch.equal(w_v[:, 2], w_v[:, 3])


@pytest.mark.parametrize("inputs", ["paper", "what_where"])
@pytest.mark.parametrize("k", [2, 3])
def test_step_matches_the_literal_equations(k: int, inputs: str) -> None:
    model = tied(k=k, inputs=inputs)
    x = np.random.default_rng(k).random((6, 2 * k))
    want = literal_outputs(model, x, 0.7, -1.2)
    got, _ = reference_forward(model, torch.tensor(x)[None], PB([0.7], [-1.2]))
    np.testing.assert_allclose(got[0].detach().numpy(), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("inputs", ["paper", "what_where"])
def test_fast_path_matches_the_reference_in_outputs_and_gradients(inputs: str) -> None:
    model = tied(inputs=inputs)
    x = torch.rand(3, 8, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    pb = PB(torch.linspace(-1, 1, 3)[:, None], torch.linspace(1, -1, 3)[:, None])

    def grads(fn):
        model.zero_grad()
        out, _ = fn(model, x, pb)
        out.square().sum().backward()
        return out.detach(), [p.grad.clone() for p in model.parameters()]

    (out_f, g_f), (out_r, g_r) = grads(HPRNNPB.forward), grads(reference_forward)
    torch.testing.assert_close(out_f, out_r, rtol=0, atol=1e-10)
    for a, b in zip(g_f, g_r, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-10)
    keep = torch.ones(3, 8)
    keep[:, 4:] = 0  # closed loop after step 4: the rollout's kernel
    with torch.no_grad():
        closed, _ = model.rollout(x, pb, keep)
        torch.testing.assert_close(closed[:, :4], out_f[:, :4], rtol=0, atol=1e-10)


def test_gradcheck_of_the_shared_rows() -> None:
    model = tied(bias=True)
    x = torch.rand(1, 4, 4, dtype=torch.float64)
    pb = PB([0.2], [-0.4])
    names = ("U_d", "U_v", "c_d", "c_v")
    start = {n: getattr(model, n).detach().clone() for n in names}

    def outputs(*values: torch.Tensor) -> torch.Tensor:
        params = dict(zip(names, values, strict=True))
        return torch.func.functional_call(model, params, (x, pb))[0]

    inputs = tuple(start[n].requires_grad_(True) for n in names)
    assert torch.autograd.gradcheck(outputs, inputs)


def test_every_layer_shares_one_position_and_each_layer_one_gate() -> None:
    model = tied(k=3)
    x = torch.rand(2, 10, 6, dtype=torch.float64)
    with torch.no_grad():
        out, _ = model(x, PB([[0.3], [-0.5]], [[0.1], [0.9]]))
    pairs = out.reshape(2, 10, 3, 2)
    ratio = pairs[..., 0] / pairs[..., 1]  # u / v: where, the same in every layer
    torch.testing.assert_close(ratio, ratio[..., :1].expand_as(ratio), rtol=1e-9, atol=0)


def test_config_and_checkpoint(tmp_path: Path) -> None:
    allowed = r"HPConfig.readout must be one of \('paper', 'what_where'\)"
    with pytest.raises(ValueError, match=allowed):
        HPConfig(readout="tied")
    assert HPConfig.from_dict({"n_dorsal": 5}).readout == "paper"  # older checkpoints
    model = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=6, bias=True, readout="what_where"), seed=2)
    seqs = [np.tile([0.3, 0.5, 0.0, 0.0], (6, 1)).astype(np.float32)]
    seqs.append(np.tile([0.0, 0.0, 0.6, 0.4], (6, 1)).astype(np.float32))
    result = fit(model, seqs, ["a", "b"], epochs=20, progress=False, optimizer="paper")
    loaded, _ = load(save(tmp_path / "m.pt", model, result))
    assert loaded.config.readout == "what_where"
    x = torch.as_tensor(seqs[1])[None]
    with torch.no_grad():
        torch.testing.assert_close(loaded(x, result.pb[1])[0], model(x, result.pb[1])[0])


def test_a_ventral_lesion_leaves_no_colour_and_a_dorsal_one_no_position() -> None:
    """With the tied readout a lesion removes exactly one of what and where: under a ventral
    lesion every prediction has the mean's layer shares whatever was seen; under a dorsal
    one every prediction has the mean's position."""
    model = tied(k=2, bias=True)
    rng = np.random.default_rng(3)
    seqs = [np.concatenate([rng.random((12, 2)), np.zeros((12, 2))], 1) for _ in range(2)]
    seqs += [s[:, ::-1].copy() for s in seqs]  # the other colour layer
    pb = PB(np.zeros((4, 1)), np.zeros((4, 1)))
    means = stream_means(model, seqs, pb)
    x = torch.as_tensor(np.concatenate(seqs))[None]
    for lesion, free in (("ventral", "where"), ("dorsal", "what")):
        w = lesioned(FoldedWeights.arrays(model), lesion, means)
        h = np.tanh(x.numpy()[0] @ w.W_t + w.constant(np.zeros((1, 2))))  # any hidden states
        x_d, x_v = readout(h, w)
        shares = np.abs(x_v if lesion == "ventral" else x_d)
        assert np.ptp(shares, axis=0).max() == 0  # the lesioned stream is a constant
        free_part = x_d if free == "where" else x_v
        assert np.ptp(free_part, axis=0).max() > 1e-3  # the other still follows the input
    recognizer = OnlineRecognizer(model, candidates=pb, lesion="ventral", stream_means=means)
    assert np.isfinite(recognizer.step(seqs[0][0]).surprise)

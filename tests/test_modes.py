"""Learning, recognition and prediction modes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, PB, EarlyStop, HPConfig, fit, generate, recognize
from hprnnpb.data.dataset import pad
from hprnnpb.inference.recognition import _window_mask
from hprnnpb.nn.cost import energy
from hprnnpb.training.optim import AdaptiveRateGD, pb_learning_step

SMALL = HPConfig(n_dorsal=8, n_ventral=8)


def test_energy_is_half_the_masked_sum_of_squares() -> None:
    out = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
    tgt = torch.tensor([[[0.0, 0.0], [1.0, 1.0]]])
    assert float(energy(out, tgt, torch.tensor([[1.0, 1.0]]))) == pytest.approx(
        0.5 * (1 + 4 + 4 + 9)
    )
    assert float(energy(out, tgt, torch.tensor([[0.0, 1.0]]))) == pytest.approx(0.5 * (4 + 9))


def test_fit_learns_and_is_deterministic(toy) -> None:
    seqs, labels = toy
    runs = []
    for _ in range(2):
        model = HPRNNPB(SMALL, seed=1)
        r = fit(model, seqs, labels, epochs=150, seed=3, progress=False)
        runs.append((model, r))
    (m1, r1), (m2, r2) = runs
    assert r1.loss_history == r2.loss_history
    assert torch.equal(r1.pb.rho_d, r2.pb.rho_d) and torch.equal(m1.U_v, m2.U_v)
    assert r1.final_loss < 0.2 * r1.loss_history[0]
    assert len(r1.pb) == len(seqs) and r1.labels == labels and r1.epochs == 150
    assert not r1.stopped_early and r1.optimizer == "adam"


def test_fit_gradient_reaches_pb_as_minus_delta_pb(toy) -> None:
    """One Adam epoch moves rho against dC/drho, i.e. along delta^PB (Eq. PB-error sign)."""
    seqs, _ = toy
    model = HPRNNPB(SMALL, seed=0)
    batch = pad(seqs)
    rho_d = torch.zeros(len(seqs), 1, requires_grad=True)
    rho_v = torch.zeros(len(seqs), 1, requires_grad=True)
    energy(model(batch.inputs, PB(rho_d, rho_v))[0], batch.targets, batch.mask).backward()
    probe = HPRNNPB(SMALL, seed=0)
    r = fit(probe, seqs, epochs=1, progress=False, pb_lr=0.01)
    assert torch.equal(torch.sign(r.pb.rho_d), -torch.sign(rho_d.grad))
    assert torch.equal(torch.sign(r.pb.rho_v), -torch.sign(rho_v.grad))


def test_paper_optimizer_reduces_the_cost(toy) -> None:
    seqs, _ = toy
    model = HPRNNPB(SMALL, seed=0)
    r = fit(model, seqs, optimizer="paper", epochs=60, progress=False)
    assert r.optimizer == "paper" and r.final_loss < r.loss_history[0]


def test_early_stop_and_time_cap(toy) -> None:
    seqs, _ = toy
    r = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=500, early_stop=1e9, progress=False)
    assert r.epochs == 1 and r.stopped_early
    r = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        epochs=500,
        early_stop=EarlyStop(patience=2, min_delta=1e9),
        progress=False,
    )
    assert r.epochs == 3 and r.stopped_early
    r = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=10**6, max_seconds=0.2, progress=False)
    assert r.stopped_early and r.epochs < 10**6


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"optimizer": "sgd"}, "optimizer must be one of"),
        ({"epochs": 0}, "epochs must be a positive int"),
        ({"labels": ["a"]}, "1 labels for 8 sequences"),
        ({"input_noise": -1.0}, "input_noise must be a finite number >= 0"),
        ({"input_noise": float("nan")}, "input_noise must be a finite"),
        ({"max_seconds": -1.0}, "max_seconds must be positive"),
        ({"input_dropout": 1.0}, r"input_dropout must be in \[0, 1\)"),
        ({"lr": 0.0}, "must be positive"),
    ],
)
def test_fit_rejects_bad_arguments(toy, kwargs: dict, match: str) -> None:
    seqs, _ = toy
    with pytest.raises(ValueError, match=match):
        fit(HPRNNPB(SMALL), seqs, progress=False, **kwargs)


def test_fit_rejects_mismatched_features() -> None:
    with pytest.raises(ValueError, match="model expects 4"):
        fit(HPRNNPB(SMALL), [np.zeros((5, 6))], progress=False)


def test_adaptive_rates_follow_the_rule() -> None:
    w = torch.nn.Parameter(torch.zeros(3))
    opt = AdaptiveRateGD([{"params": [w], "lr": 0.01}], xi_plus=2.0, xi_minus=0.5, eta_max=0.03)
    grads = [
        torch.tensor([1.0, 1.0, 1.0]),
        torch.tensor([1.0, -1.0, 0.0]),
        torch.tensor([1.0, 1.0, 1.0]),
    ]
    eta = np.array([0.01, 0.01, 0.01])
    prev = np.zeros(3)
    expected = np.zeros(3)
    for g in grads:
        w.grad = g.clone()
        opt.step()
        sigma = prev * g.numpy()
        eta = np.where(
            sigma > 0,
            np.minimum(eta * 2, 0.03),
            np.where(sigma < 0, np.maximum(eta * 0.5, 1e-7), eta),
        )
        expected -= eta * g.numpy()
        prev = g.numpy()
    np.testing.assert_allclose(w.detach().numpy(), expected, rtol=1e-6)
    np.testing.assert_allclose(opt.state[w]["eta"].numpy(), [0.03, 0.0025, 0.01], rtol=1e-6)


def test_adaptive_rates_reject_bad_multipliers() -> None:
    with pytest.raises(ValueError, match="xi_plus > 1"):
        AdaptiveRateGD([torch.nn.Parameter(torch.zeros(1))], xi_plus=0.9)


def test_pb_learning_step_is_eq_pb_error() -> None:
    rho = torch.tensor([[0.0], [1.0]])
    grad = torch.tensor([[2.0], [-4.0]])  # dC/drho = -sum_t delta
    pb_learning_step(rho, grad, torch.tensor([11, 21]), m_gamma=0.5)
    # delta_sum = (-2, 4) over T - 1 = (10, 20) targets; gamma = 0.5 |delta_sum| / (T - 1)
    torch.testing.assert_close(rho, torch.tensor([[-0.2], [1.4]]))


def test_recognition_finds_a_pb_at_least_as_good_as_the_learned_one(trained) -> None:
    model, result, seqs = trained
    pb = recognize(model, seqs, iterations=300, lr=0.05)
    batch = pad(seqs)
    with torch.no_grad():
        c_rec = energy(model(batch.inputs, pb)[0], batch.targets, batch.mask)
        c_zero = energy(
            model(batch.inputs, PB.zeros(len(seqs), SMALL))[0], batch.targets, batch.mask
        )
        c_fit = energy(model(batch.inputs, result.pb)[0], batch.targets, batch.mask)
    assert float(c_rec) <= float(c_fit) * 1.05 and float(c_rec) < float(c_zero)


def test_recognition_leaves_weights_untouched_and_records_history(trained) -> None:
    model, _, seqs = trained
    before = {k: v.clone() for k, v in model.state_dict().items()}
    pb, hist = recognize(
        model, seqs[0], iterations=5, lr=0.1, method="gd", tol=None, return_history=True
    )
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())
    assert all(p.requires_grad for p in model.parameters())
    assert hist.shape == (6, 1, 2) and len(pb) == 1
    np.testing.assert_allclose(
        hist[-1, 0], torch.cat([pb.rho_d, pb.rho_v], 1)[0].numpy(), atol=1e-6
    )
    warm = recognize(model, seqs[0], init=pb, iterations=0)
    torch.testing.assert_close(warm.rho_d, pb.rho_d)


def test_gd_recognition_step_is_eq_pb_recognition(trained) -> None:
    """One 'gd' update is rho + gamma * sum_{t=T-a}^{T} delta^PB, with a window."""
    model, _, seqs = trained
    x = seqs[1]
    gamma, a = 0.2, 4
    rho_d = torch.zeros(1, 1, requires_grad=True)
    rho_v = torch.zeros(1, 1, requires_grad=True)
    out, _ = model(torch.as_tensor(x[:-1])[None], PB(rho_d, rho_v))
    diff = out[0, -a:] - torch.as_tensor(x[1:])[-a:]
    (0.5 * diff.square().sum()).backward()
    pb = recognize(model, x, window=a, iterations=1, lr=gamma, method="gd", tol=None)
    torch.testing.assert_close(pb.rho_d, -gamma * rho_d.grad)
    torch.testing.assert_close(pb.rho_v, -gamma * rho_v.grad)


def test_window_mask_keeps_the_last_targets() -> None:
    mask = torch.tensor([[1.0, 1, 1, 1, 1], [1, 1, 1, 0, 0]])
    got = _window_mask(mask, torch.tensor([6, 4]), 2)
    assert got.tolist() == [[0, 0, 0, 1, 1], [0, 1, 1, 0, 0]]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "newton"}, "method must be one of"),
        ({"iterations": -1}, "iterations must be"),
        ({"lr": 0.0}, "lr must be positive"),
        ({"window": 0}, "window must be a positive int"),
        ({"init": PB.zeros(3, SMALL)}, "init holds 3 PB rows for 1"),
    ],
)
def test_recognize_rejects_bad_arguments(trained, kwargs: dict, match: str) -> None:
    model, _, seqs = trained
    with pytest.raises(ValueError, match=match):
        recognize(model, seqs[0], **kwargs)


def test_generate_row_zero_predicts_the_element_after_the_prefix(trained) -> None:
    model, result, seqs = trained
    x, pb = seqs[0], result.pb[0]
    with torch.no_grad():
        teacher, _ = model(torch.as_tensor(x)[None], pb)
    for p in (1, 4):
        gen = generate(model, pb, x[:p], 3)
        np.testing.assert_allclose(gen[0], teacher[0, p - 1].numpy(), atol=1e-6)


def test_generate_is_the_closed_loop_of_step(trained) -> None:
    model, result, seqs = trained
    x, pb = seqs[2], result.pb[2]
    gen = generate(model, pb, x[:1], len(x) - 1)
    state = model.initial_state(1)
    cur = torch.as_tensor(x[:1])
    want = []
    with torch.no_grad():
        for _ in range(len(x) - 1):
            cur, state = model.step(cur, pb, state)
            want.append(cur[0].numpy())
    np.testing.assert_allclose(gen, np.array(want), atol=1e-5)
    assert gen.shape == (len(x) - 1, 4)
    batched = generate(model, result.pb[:2], np.stack([seqs[0][:2], seqs[1][:2]]), 5)
    assert batched.shape == (2, 5, 4)


def test_generate_rejects_bad_arguments(trained) -> None:
    model, result, seqs = trained
    with pytest.raises(ValueError, match="steps must be a positive int"):
        generate(model, result.pb[0], seqs[0][:1], 0)
    with pytest.raises(ValueError, match="P >= 1"):
        generate(model, result.pb[0], np.zeros((0, 4)), 2)


def test_input_noise_is_seeded_and_leaves_the_global_generator_alone(toy) -> None:
    seqs, _ = toy
    torch.manual_seed(123)
    before = torch.random.get_rng_state()
    r1 = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=20, input_noise=0.05, seed=7, progress=False)
    assert torch.equal(torch.random.get_rng_state(), before)
    r2 = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=20, input_noise=0.05, seed=7, progress=False)
    r3 = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=20, input_noise=0.05, seed=8, progress=False)
    assert r1.loss_history == r2.loss_history != r3.loss_history
    d1 = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=20, input_dropout=0.3, seed=7, progress=False)
    d2 = fit(HPRNNPB(SMALL, seed=0), seqs, epochs=20, input_dropout=0.3, seed=7, progress=False)
    assert d1.loss_history == d2.loss_history != r1.loss_history


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu(toy) -> None:
    seqs, _ = toy
    cpu = HPRNNPB(SMALL, seed=0).double()
    gpu = HPRNNPB(SMALL, seed=0).double().to("cuda")
    x = torch.as_tensor(np.stack(seqs)).double()
    pb = PB(torch.randn(len(seqs), 1).double(), torch.randn(len(seqs), 1).double())
    out_c, _ = cpu(x, pb)
    out_g, _ = gpu(x.cuda(), pb.to("cuda"))
    torch.testing.assert_close(out_g.cpu(), out_c, atol=1e-10, rtol=0)
    r = fit(gpu, seqs, epochs=5, progress=False)
    assert np.isfinite(r.final_loss)


def test_recognition_methods_agree(trained) -> None:
    model, _, seqs = trained
    quick = recognize(model, seqs, method="lbfgs", iterations=200, tol=1e-7)
    slow = recognize(model, seqs, method="adam", iterations=1500, lr=0.02, tol=1e-7)
    np.testing.assert_allclose(quick.numpy(), slow.numpy(), atol=2e-2)
    batch = pad(seqs)
    with torch.no_grad():
        c_quick = energy(model(batch.inputs, quick)[0], batch.targets, batch.mask)
        c_slow = energy(model(batch.inputs, slow)[0], batch.targets, batch.mask)
    assert float(c_quick) <= float(c_slow) * 1.01


def test_a_diverging_cost_stops_before_corrupting_the_weights(toy) -> None:
    seqs, _ = toy
    model = HPRNNPB(SMALL, seed=0)
    bad = [s.copy() for s in seqs]
    bad[0][3, 0] = 1e30  # overflows the float32 cost
    before = {k: v.clone() for k, v in model.state_dict().items()}
    with pytest.raises(FloatingPointError, match="the cost became"):
        fit(model, bad, epochs=5, progress=False)
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())
    r = fit(model, bad, epochs=5, progress=False, stop_on_divergence=True)
    assert r.diverged and r.stopped_early and r.epochs == 0 and r.loss_history == []
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())


def test_stop_on_divergence_puts_back_the_lowest_cost_epoch(toy) -> None:
    """A weight turned to inf after epoch 5: training stops there, the best state returns."""
    seqs, _ = toy
    model = HPRNNPB(SMALL, seed=0)

    def blow_up(epoch: int, cost: float) -> None:
        if epoch == 5:
            with torch.no_grad():
                model.U_d[0, 0] = float("inf")

    r = fit(
        model,
        seqs,
        epochs=50,
        progress=False,
        stop_on_divergence=True,
        callback=blow_up,
        input_noise=0.0,
    )
    assert r.diverged and r.epochs == 6 and len(r.loss_history) == 6
    assert bool(torch.isfinite(model.U_d).all())
    batch = pad(seqs)
    with torch.no_grad():
        cost = float(energy(model(batch.inputs, r.pb)[0], batch.targets, batch.mask))
    assert cost == pytest.approx(min(r.loss_history), rel=1e-5)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({}, ValueError, "needs target_loss or patience"),
        ({"patience": 2.5}, TypeError, "patience must be a positive int"),
        ({"patience": 0}, ValueError, "patience must be a positive int"),
        ({"target_loss": float("nan")}, ValueError, "target_loss must be a finite"),
        ({"target_loss": "low"}, TypeError, "target_loss must be a number"),
        ({"patience": 3, "min_delta": -1.0}, ValueError, "min_delta must be"),
    ],
)
def test_early_stop_rejects_bad_settings(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        EarlyStop(**kwargs)


def test_one_paper_epoch_is_the_papers_update(toy) -> None:
    """Weights: w - eta dC/dw (1e-3 dorsal, 1e-5 ventral); rho: Eq. PB-error."""
    seqs, _ = toy
    model = HPRNNPB(SMALL, seed=0).double()
    start = {k: v.clone() for k, v in model.state_dict().items()}
    batch = pad(seqs, dtype=torch.float64)
    rho_d = torch.zeros(len(seqs), 1, dtype=torch.float64, requires_grad=True)
    rho_v = torch.zeros(len(seqs), 1, dtype=torch.float64, requires_grad=True)
    energy(model(batch.inputs, PB(rho_d, rho_v))[0], batch.targets, batch.mask).backward()
    grads = {k: p.grad.clone() for k, p in model.named_parameters()}
    model.zero_grad()
    r = fit(model, seqs, optimizer="paper", epochs=1, progress=False, input_noise=0.0)
    for name, p in model.named_parameters():
        eta = 1e-3 if name.endswith("_d") else 1e-5
        torch.testing.assert_close(p.detach(), start[name] - eta * grads[name])
    targets = (batch.lengths - 1).double().unsqueeze(1)
    for rho, grad in ((r.pb.rho_d, rho_d.grad), (r.pb.rho_v, rho_v.grad)):
        torch.testing.assert_close(rho, 1e-2 * grad.abs() / targets * -grad)


def test_fit_calls_back_and_scales_the_ventral_rate(toy) -> None:
    seqs, _ = toy
    seen: list[tuple[int, float]] = []
    r = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        epochs=4,
        progress=False,
        callback=lambda e, c: seen.append((e, c)),
    )
    assert [e for e, _ in seen] == [0, 1, 2, 3] and [c for _, c in seen] == r.loss_history
    frozen = HPRNNPB(SMALL, seed=0)
    before = frozen.W_v.detach().clone()
    fit(frozen, seqs, epochs=3, progress=False, ventral_lr_scale=1e-12)
    moved = HPRNNPB(SMALL, seed=0)
    fit(moved, seqs, epochs=3, progress=False)
    assert (frozen.W_v - before).abs().max() < 1e-9 < (moved.W_v - before).abs().max()


def test_recognition_of_a_batch_matches_one_at_a_time(trained) -> None:
    model, _, seqs = trained
    batch = recognize(model, seqs[:3], method="adam", iterations=50, tol=None)
    for i in range(3):
        one = recognize(model, seqs[i], method="adam", iterations=50, tol=None)
        torch.testing.assert_close(batch[i].rho_d, one.rho_d, atol=1e-6, rtol=0)
        torch.testing.assert_close(batch[i].rho_v, one.rho_v, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="tol must be"):
        recognize(model, seqs[0], tol=-1.0)
    with pytest.raises(ValueError, match="window must be a positive int"):
        recognize(model, seqs[0], window=True)


def test_non_finite_inputs_are_named(trained) -> None:
    model, result, seqs = trained
    bad = seqs[0].copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="sequence 1 contains NaN"):
        fit(HPRNNPB(SMALL), [seqs[1], bad], progress=False)
    with pytest.raises(ValueError, match="sequence 0 contains NaN"):
        recognize(model, bad)
    with pytest.raises(ValueError, match="prefix contains NaN"):
        generate(model, result.pb[0], bad[:3], 2)
    generate(model, result.pb[0], seqs[0][:1], np.int64(2))  # numpy ints are ints

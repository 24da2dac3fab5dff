"""The streaming recogniser: semantics, determinism, its RTRL sensitivities and the EKF."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, PB, HPConfig, generate
from hprnnpb.inference.online import OnlineRecognizer, Prediction, default_candidates


@pytest.fixture
def rec_and_data(trained):
    model, result, seqs = trained
    return model, result, seqs


def _run(rec: OnlineRecognizer, rows) -> list[Prediction]:
    return [rec.step(r) for r in rows]


def test_prediction_fields_and_hidden_semantics(rec_and_data) -> None:
    model, _, seqs = rec_and_data
    rec = OnlineRecognizer(model, horizon=3)
    x = seqs[0]
    first = rec.step(x[0])
    assert first.surprise == 0.0 and not first.hidden
    np.testing.assert_array_equal(first.estimate, x[0])
    assert first.next.shape == (4,) and first.ahead.shape == (3, 4)
    np.testing.assert_array_equal(first.ahead[0], first.next)
    assert len(first.pb) == 1 and first.pb_values.shape == (2,)
    second = rec.step(x[1])
    assert second.surprise == pytest.approx(float(((x[1] - first.next) ** 2).sum()))
    hidden = rec.step(None)
    assert hidden.hidden and hidden.surprise == 0.0
    np.testing.assert_allclose(hidden.estimate, second.next)  # the fill-in is the prediction
    again = rec.step(None)
    np.testing.assert_allclose(again.estimate, hidden.next)
    np.testing.assert_array_equal(again.rho, hidden.rho)  # PB held while hidden
    back = rec.step(x[4])
    assert back.surprise == pytest.approx(float(((x[4] - again.next) ** 2).sum()))


def test_nothing_seen_yet_is_all_zeros(rec_and_data) -> None:
    model, _, _ = rec_and_data
    p = OnlineRecognizer(model).step(None)
    assert p.hidden and not p.estimate.any() and not p.next.any() and p.surprise == 0.0


def test_closed_loop_while_hidden_is_generate_with_the_held_pb(rec_and_data) -> None:
    """With refinement off and one candidate (the given PB), hidden steps are exactly the
    closed loop of the network: generate() from the same prefix and PB."""
    model, result, seqs = rec_and_data
    pb = result.pb[2]
    rec = OnlineRecognizer(model, method="none", candidates=pb, pb=pb)
    x = seqs[2]
    _run(rec, x[:4])
    filled = [rec.step(None).estimate for _ in range(5)]
    want = generate(model.double(), pb, x[:4], 5)
    model.float()
    np.testing.assert_allclose(np.array(filled), want, atol=1e-5)


@pytest.mark.parametrize("method", ["ekf", "gd", "adam", "none"])
def test_deterministic_given_its_inputs(rec_and_data, method: str) -> None:
    model, _, seqs = rec_and_data
    rows = [*seqs[0], None, None, *seqs[1]]
    a = _run(OnlineRecognizer(model, method=method), rows)
    rec = OnlineRecognizer(model, method=method)
    _run(rec, rows[:5])
    rec.reset()
    b = _run(rec, rows)
    for p, q in zip(a, b, strict=True):
        np.testing.assert_array_equal(p.next, q.next)
        np.testing.assert_array_equal(p.rho, q.rho)


def test_rtrl_sensitivity_matches_finite_differences(rec_and_data) -> None:
    """d next / d rho carried by RTRL equals the finite difference of the closed-loop-free
    predictions under rho +- eps (EKF gain ~0 via a huge observation noise)."""
    model, result, seqs = rec_and_data
    x = seqs[1]
    base = result.pb[1]
    rho0 = torch.cat([base.rho_d, base.rho_v], 1).double().numpy()[0]

    def run(rho):
        pb = PB(torch.tensor([[rho[0]]]), torch.tensor([[rho[1]]]))
        rec = OnlineRecognizer(model, method="ekf", ekf_noise=1e9, candidates=pb, pb=pb)
        for i, r in enumerate(x[:6]):
            p = rec.step(None if i == 4 else r)  # one fed-back step in the history
        return rec, p.next

    rec, _ = run(rho0)
    eps = 1e-5
    for j in range(2):
        d = np.zeros(2)
        d[j] = eps
        fd = (run(rho0 + d)[1] - run(rho0 - d)[1]) / (2 * eps)
        np.testing.assert_allclose(rec._J[:, j], fd, rtol=1e-3, atol=1e-6)


def test_ekf_finds_the_pb_that_generated_a_stream(rec_and_data) -> None:
    """A stream the network generates itself under a known PB: the recogniser, started
    elsewhere, ends near that PB and predicts the stream well."""
    model, result, seqs = rec_and_data
    truth = result.pb[5]
    stream = generate(model, truth, seqs[5][:1], 80)
    errors = {}
    for method in ("ekf", "none"):
        rec = OnlineRecognizer(model, method=method, candidates=default_candidates(model, 5))
        preds = [rec.step(row) for row in stream]
        errors[method] = float(np.mean([(p.surprise) for p in preds[-20:]]))
        if method == "ekf":
            np.testing.assert_allclose(preds[-1].pb_values, truth.numpy()[0], atol=0.05)
    assert errors["ekf"] < 1e-5 and errors["ekf"] < errors["none"]


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"window": 1}, ValueError, "window must be >= 2"),
        ({"window": 2.5}, TypeError, "window must be an int"),
        ({"method": "lbfgs"}, ValueError, "method must be one of"),
        ({"lr": 0.0}, ValueError, "lr must be positive"),
        ({"horizon": 0}, ValueError, "horizon must be >= 1"),
        ({"candidates": "grid"}, TypeError, "candidates must be a PB"),
        ({"switch_margin": 1.0}, ValueError, "switch_margin"),
        ({"ekf_noise": 0.0}, ValueError, "ekf_noise must be positive"),
        ({"ekf_drift": -1e-3}, ValueError, "ekf_drift must be a finite number >= 0"),
        ({"ekf_drift": float("nan")}, ValueError, "ekf_drift"),
    ],
)
def test_bad_settings_are_refused(rec_and_data, kwargs: dict, error: type, match: str) -> None:
    model, _, _ = rec_and_data
    with pytest.raises(error, match=match):
        OnlineRecognizer(model, **kwargs)


def test_bad_observations_leave_the_state_alone(rec_and_data) -> None:
    model, _, seqs = rec_and_data
    rec = OnlineRecognizer(model)
    rec.step(seqs[0][0])
    before = rec.step(seqs[0][1]).next
    other = OnlineRecognizer(model)
    other.step(seqs[0][0])
    for bad in (np.zeros(3), np.array([np.nan, 0, 0, 0]), np.zeros((2, 4))):
        with pytest.raises(ValueError, match="observation"):
            other.step(bad)
    np.testing.assert_array_equal(other.step(seqs[0][1]).next, before)


def test_a_long_pb_table_joins_the_bank_spread_out() -> None:
    from hprnnpb.inference.online import MAX_TABLE, spread_rows

    points = np.random.default_rng(0).normal(size=(100, 3))
    keep = spread_rows(points, 10)
    assert len(set(keep)) == 10 and list(keep) == sorted(keep)

    # farthest-point: the kept rows cover the table better than the first ten rows do
    def cover(idx: np.ndarray) -> float:
        d = ((points[:, None] - points[idx][None]) ** 2).sum(-1)
        return float(d.min(1).max())

    assert cover(keep) < cover(np.arange(10))
    np.testing.assert_array_equal(spread_rows(points[:5], 10), np.arange(5))
    model = HPRNNPB(HPConfig(n_pb_ventral=2), seed=0)
    rho = torch.tensor(np.random.default_rng(1).normal(size=(MAX_TABLE + 20, 3)))
    table = PB(rho[:, :1], rho[:, 1:])
    rec = OnlineRecognizer.with_table(model, table)
    grid = len(default_candidates(model))
    assert len(rec._candidates) == grid + MAX_TABLE
    np.testing.assert_allclose(rec._initial, rho.mean(0, keepdim=True).numpy())
    short = OnlineRecognizer.with_table(model, PB(rho[:5, :1], rho[:5, 1:]))
    assert len(short._candidates) == grid + 5


def test_the_row_is_held_until_a_prediction_has_been_checked(rec_and_data) -> None:
    """No evidence on the PB before the network's first prediction meets an observation:
    ``next`` and ``ahead`` hold the row; from then on they are the network's."""
    model, _, seqs = rec_and_data
    x = seqs[0]
    rec = OnlineRecognizer(model, method="none", horizon=3)
    first = rec.step(x[0])
    np.testing.assert_array_equal(first.next, x[0])
    np.testing.assert_array_equal(first.ahead, np.repeat(x[0][None], 3, 0))
    hidden = rec.step(None)  # still nothing checked: the fill-in holds too
    np.testing.assert_array_equal(hidden.estimate, x[0])
    np.testing.assert_array_equal(hidden.next, x[0])
    rec.reset()
    rec.step(x[0])
    second = rec.step(x[1])  # the prediction made at x[0] is scored here
    want = generate(model.double(), rec.pb, x[:2], 1)[0]
    model.float()
    np.testing.assert_allclose(second.next, want, atol=1e-6)
    assert not np.allclose(second.next, x[1])

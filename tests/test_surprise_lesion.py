"""Per-stream surprise, PB shifts and lesions of one stream (against literal references)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, HPConfig
from hprnnpb.inference.lesion import lesioned, lesioned_row, stream_means
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.inference.surprise import (
    colour_free,
    layer_shares,
    row_factors,
    split_surprise,
    surprise,
)
from hprnnpb.nn.pb import PB


def test_split_surprise_against_hand_computed_values() -> None:
    seen = np.array([0.0, 0.0, 0.4, 0.5])  # green at (0.4, 0.5)
    same_place_other_colour = np.array([0.4, 0.5, 0.0, 0.0])
    what, where = split_surprise(seen, same_place_other_colour)
    assert what == pytest.approx(2.0) and where == pytest.approx(0.0)
    moved = np.array([0.0, 0.0, 0.7, 0.1])
    what, where = split_surprise(seen, moved)
    assert what == pytest.approx(0.0) and where == pytest.approx(0.3**2 + 0.4**2)
    spread = np.array([0.2, 0.25, 0.2, 0.25])  # half in each layer, the same place
    assert layer_shares(spread) == pytest.approx([0.5, 0.5])
    # where whatever the spread: (0.2 + 0.2, 0.25 + 0.25) is the seen (0.4, 0.5)
    assert split_surprise(seen, spread) == pytest.approx((0.5, 0.0))
    quarter = np.array([0.1, 0.125, 0.3, 0.375])  # a quarter yellow, at (0.4, 0.5)
    assert split_surprise(seen, quarter) == pytest.approx((2 * 0.25**2, 0.0))
    shrunk = np.array([0.1, 0.125, 0.1, 0.125])  # half the way to the origin, spread
    assert split_surprise(seen, shrunk) == pytest.approx((0.5, 0.2**2 + 0.25**2))
    assert surprise(seen, moved) == pytest.approx(((seen - moved) ** 2).sum())
    assert layer_shares(np.zeros(4)) == pytest.approx([0.5, 0.5])
    # the colour taken out, the position kept
    np.testing.assert_allclose(colour_free(seen), [0.2, 0.25, 0.2, 0.25])
    np.testing.assert_allclose(colour_free(quarter), [0.2, 0.25, 0.2, 0.25])


def _toy(bias: bool = False):
    model = HPRNNPB(HPConfig(n_dorsal=5, n_ventral=4, bias=bias), seed=1)
    rng = np.random.default_rng(0)
    seqs = [rng.uniform(0.2, 0.8, (6, 4)) * [1, 1, 0, 0] for _ in range(2)]
    seqs += [rng.uniform(0.2, 0.8, (4, 4)) * [0, 0, 1, 1]]  # shorter: padding must not count
    pb = PB(torch.randn(3, 1, dtype=torch.float64), torch.randn(3, 1, dtype=torch.float64))
    return model, seqs, pb


@pytest.mark.parametrize("bias", [False, True])
def test_stream_means_are_the_literal_means_of_the_step(bias: bool) -> None:
    model, seqs, pb = _toy(bias)
    means = stream_means(model, seqs, pb)
    xd, xv = [], []
    with torch.no_grad():
        for i, x in enumerate(seqs):
            state = model.initial_state(1)
            for t in range(len(x) - 1):  # the steps that predict a next row
                _, state = model.step(torch.as_tensor(x[t : t + 1]).float(), pb[i], state)
                s_d, s_v = state
                xd.append(torch.nn.functional.linear(s_d, model.U_d, model._bias("c_d"))[0])
                xv.append(torch.nn.functional.linear(s_v, model.U_v, model._bias("c_v"))[0])
    np.testing.assert_allclose(means["x_d"], torch.stack(xd).mean(0).numpy(), atol=1e-5)
    np.testing.assert_allclose(means["x_v"], torch.stack(xv).mean(0).numpy(), atol=1e-5)


def test_a_lesion_holds_one_stream_and_leaves_the_other() -> None:
    model, seqs, pb = _toy()
    means = stream_means(model, seqs, pb)
    plain = OnlineRecognizer(model, method="none")
    for lesion, key in (("ventral", "x_v"), ("dorsal", "x_d")):
        rec = OnlineRecognizer(model, method="none", lesion=lesion, stream_means=means)
        row = np.array([0.4, 0.5, 0.0, 0.0])
        rec.step(row), plain.step(row)
        # the prediction is the other stream's output times the held mean
        w = rec._w  # the lesioned folded weights, as the kernels see them
        h = rec._h[:1]
        x_d = h[:, : w.n_dorsal] @ w.U_d_t + w.c_d
        x_v = h[:, w.n_dorsal :] @ w.U_v_t + w.c_v
        held = x_v if key == "x_v" else x_d
        np.testing.assert_allclose(held[0], means[key])
        np.testing.assert_allclose((x_d * x_v)[0], rec._y[0])  # the product, as it predicts
        plain.reset()
    with pytest.raises(ValueError, match="needs the stream means"):
        OnlineRecognizer(model, lesion="ventral")
    with pytest.raises(ValueError, match="lesion must be one of"):
        OnlineRecognizer(model, lesion="temporal", stream_means=means)
    with pytest.raises(ValueError, match="must have 4 values"):
        lesioned(plain._w, "dorsal", {"x_d": [0.0, 1.0]})


def test_predictions_carry_the_split_and_the_pb_shifts() -> None:
    model, _, _ = _toy()
    rec = OnlineRecognizer(model, method="ekf")
    rows = [np.array([0.3 + 0.02 * t, 0.5, 0.0, 0.0]) for t in range(6)]
    preds = [rec.step(r) for r in rows]
    before = None
    for row, p in zip(rows, preds, strict=True):
        if before is not None:
            assert p.surprise == pytest.approx(surprise(row, before.next))
            assert (p.surprise_what, p.surprise_where) == pytest.approx(
                split_surprise(row, before.next)
            )
            d = p.pb_values - before.pb_values
            assert p.pb_shift_d == pytest.approx(np.linalg.norm(d[:1]))
            assert p.pb_shift_v == pytest.approx(np.linalg.norm(d[1:]))
        before = p
    assert any(p.pb_shift_d > 0 for p in preds[1:])  # the EKF moves the PB
    hidden = rec.step(None)
    assert hidden.surprise == hidden.surprise_what == hidden.surprise_where == 0.0


def test_the_wrapper_reports_the_split_and_runs_a_lesion() -> None:
    import gymnasium as gym

    import nao_observe_env  # noqa: F401
    from nao_observe_env.wrappers import ForwardModelObservation

    env = ForwardModelObservation(gym.make("NaoObserve-v0", vision="analytic"), lesion="ventral")
    _, info = env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    fm = info["forward_model"]
    assert {"surprise_what", "surprise_where", "pb_shift_d", "pb_shift_v"} <= set(fm)
    assert env.recognizer.lesion == "ventral"
    env.close()


def test_row_factors_and_the_held_row_under_a_lesion() -> None:
    from hprnnpb.inference.lesion import lesioned_row

    seen = np.array([0.0, 0.0, 0.4, 0.5])  # green at (0.4, 0.5)
    what, where = row_factors(seen)
    np.testing.assert_allclose(what, [0.0, 1.0])
    np.testing.assert_allclose(where, [0.4, 0.5])
    spread = np.array([0.1, 0.125, 0.3, 0.375])  # (0.4, 0.5), a quarter yellow
    what, where = row_factors(spread)
    np.testing.assert_allclose(what, [0.25, 0.75])
    np.testing.assert_allclose(np.kron(what, where), spread)
    means = {"what": [0.3, 0.7], "where": [0.5, 0.6]}
    np.testing.assert_allclose(lesioned_row(seen, "ventral", means), [0.12, 0.15, 0.28, 0.35])
    np.testing.assert_allclose(lesioned_row(seen, "dorsal", means), [0.0, 0.0, 0.5, 0.6])
    np.testing.assert_allclose(lesioned_row(np.zeros(4), "dorsal", means), np.zeros(4))
    np.testing.assert_allclose(lesioned_row(seen, None, means), seen)


def test_stream_means_hold_the_rows_mean_what_and_where() -> None:
    model, seqs, pb = _toy()
    means = stream_means(model, seqs, pb)
    rows = np.concatenate(seqs)
    lit_green = rows[:, 2] > 0
    np.testing.assert_allclose(means["what"], [1 - lit_green.mean(), lit_green.mean()])
    where = np.where(lit_green[:, None], rows[:, 2:], rows[:, :2])
    np.testing.assert_allclose(means["where"], where.mean(axis=0))


def _hold_checks(
    rec: OnlineRecognizer, rows: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Run ``rec`` afresh over ``rows`` and return what its hold hypothesis scored at each
    check: (observed, predicted, the row seen)."""
    assert rec._hold is not None
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    check, current = rec._hold.check, {}

    def spy(observed: np.ndarray, predicted: np.ndarray, start: np.ndarray | None = None) -> None:
        calls.append((np.array(observed), np.array(predicted), current["row"]))
        check(observed, predicted, start)

    rec._hold.check = spy  # type: ignore[method-assign]
    rec.reset()
    for row in rows:
        current["row"] = np.array(row)
        rec.step(row)
    return calls


@pytest.mark.parametrize("hold", [None, 100.0])
def test_in_event_time_a_ventral_lesion_leaves_no_colour_in_the_prediction(
    hold: float | None,
) -> None:
    """With what/where inputs and readouts the lesioned network is blind to colour, and the
    held row of event time loses its colour too: a history seen in yellow and the same
    history seen in green give the same prediction. Without the held row's lesion the
    prediction would keep the colour last seen (the old definition). The hold hypothesis's
    row (``hold``) is the held row, so it keeps no colour either."""
    from hprnnpb.inference.timing import DwellTiming

    config = HPConfig(n_dorsal=5, n_ventral=4, bias=True, readout="what_where", inputs="what_where")
    model = HPRNNPB(config, seed=2)
    rng = np.random.default_rng(1)
    seqs = [np.kron([1.0, 0.0], rng.uniform(0.2, 0.8, (8, 2))) for _ in range(2)]
    seqs += [s[:, [2, 3, 0, 1]] for s in seqs]  # the same movements in green
    pb = PB(torch.zeros(4, 1), torch.zeros(4, 1))
    means = stream_means(model, seqs, pb)
    timing = DwellTiming(4, (0.0, 0.5, 1.0, 1.0, 1.0), (0.1, 0.1, 0.0, 0.0))
    nexts = {}
    for colour, swap in (("yellow", [0, 1, 2, 3]), ("green", [2, 3, 0, 1])):
        rec = OnlineRecognizer(
            model, method="none", timing=timing, lesion="ventral", stream_means=means, hold=hold
        )
        for row in np.concatenate([seqs[0]] * 5)[:38]:
            p = rec.step(row[swap])
        for _ in range(3):  # hidden: the held row, filled in
            p = rec.step(None)
        nexts[colour] = p.next
        if hold is not None:  # holding still counts: its row must keep no colour
            assert rec._hold is not None and rec._hold.weight() < 0.99
            checked = _hold_checks(rec, np.concatenate([seqs[0]] * 5)[:38, swap])
            assert len(checked) >= 2
            for observed, predicted, row in checked:  # scored as the lesioned recogniser sees
                np.testing.assert_array_equal(observed, lesioned_row(row, "ventral", means))
                assert not np.allclose(observed, row)
                np.testing.assert_allclose(predicted[:2], predicted[2:], atol=1e-12)
    np.testing.assert_allclose(nexts["yellow"], nexts["green"], atol=1e-12)
    with pytest.raises(ValueError, match=r"stream_means\['where'\] must have 2 values"):
        OnlineRecognizer(
            model, timing=timing, lesion="dorsal", stream_means={**means, "where": [0.5]}
        )
    with pytest.raises(ValueError, match="needs stream_means \\['what', 'where'\\]"):
        OnlineRecognizer(
            model,
            timing=timing,
            lesion="dorsal",
            stream_means={"x_d": means["x_d"], "x_v": means["x_v"]},
        )

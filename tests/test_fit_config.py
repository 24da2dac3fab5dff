"""FitConfig, the stop rules, closed-loop masks and the CLI options built from the configs."""

from __future__ import annotations

import argparse
from dataclasses import fields

import numpy as np
import pytest
import torch

from hpcommon.options import add_config_options, command_line, config_from_args, option_name
from hprnnpb import HPRNNPB, EarlyStop, FitConfig, HPConfig, fit, recognize
from hprnnpb.cli.main import build_parser
from hprnnpb.data.dataset import pad
from hprnnpb.evaluation.metrics import nearest_centroid
from hprnnpb.training.schedules import closed_loop_mask, cold_start_windows
from hprnnpb.training.stopping import DivergenceGuard, EarlyStopping

SMALL = HPConfig(n_dorsal=6, n_ventral=6)


def test_fit_config_round_trips_through_plain_dicts() -> None:
    c = FitConfig(epochs=7, closed_loop=0.2, closed_loop_span=(3, 9), patience=4)
    assert FitConfig.from_dict(c.to_dict()) == c
    as_lists = {**c.to_dict(), "closed_loop_span": [3, 9]}  # JSON and checkpoints store lists
    assert FitConfig.from_dict(as_lists) == c
    assert c.early_stop == EarlyStop(patience=4)
    assert FitConfig().early_stop is None
    with pytest.raises(ValueError, match="unknown FitConfig keys"):
        FitConfig.from_dict({"learning_rate": 1.0})


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"epochs": 1.5}, TypeError, "epochs must be an int"),
        ({"epochs": 0}, ValueError, "epochs must be a positive int"),
        ({"lr": "fast"}, TypeError, "lr must be a number"),
        ({"lr": float("inf")}, ValueError, "lr must be positive and finite"),
        ({"optimizer": 3}, TypeError, "optimizer must be a str"),
        ({"closed_loop": 1.5}, ValueError, r"closed_loop must be in \[0, 1\]"),
        ({"closed_loop_span": (4, 2)}, ValueError, "closed_loop_span must be"),
        ({"closed_loop_span": 4}, TypeError, "closed_loop_span must be a tuple"),
        ({"stop_on_divergence": 1}, TypeError, "stop_on_divergence must be a bool"),
        ({"grad_clip": 0.0}, ValueError, "grad_clip must be positive"),
        ({"pb_decorrelation": -1.0}, ValueError, "pb_decorrelation must be a finite number"),
        ({"cold_windows": -0.5}, ValueError, "cold_windows must be a finite number"),
        ({"cold_window_span": 1}, ValueError, "cold_window_span must be >= 2"),
    ],
)
def test_fit_config_validates_types_and_values(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        FitConfig(**kwargs)


def test_fit_takes_a_config_or_keywords_alike(toy) -> None:
    seqs, labels = toy
    a = fit(HPRNNPB(SMALL, seed=0), seqs, labels, FitConfig(epochs=5, seed=2), progress=False)
    b = fit(HPRNNPB(SMALL, seed=0), seqs, labels, epochs=5, seed=2, progress=False)
    assert a.loss_history == b.loss_history and a.config == b.config == FitConfig(epochs=5, seed=2)
    with pytest.raises(TypeError, match="unexpected keyword arguments"):
        fit(HPRNNPB(SMALL), seqs, epoch=3, progress=False)
    with pytest.raises(TypeError, match="config must be a FitConfig"):
        fit(HPRNNPB(SMALL), seqs, None, {"epochs": 3}, progress=False)


def test_recognize_and_fit_share_the_rate_check(trained) -> None:
    from hprnnpb import recognize

    model, _, seqs = trained
    for bad in (float("inf"), 0.0, -1.0):
        with pytest.raises(ValueError, match="lr must be positive and finite"):
            recognize(model, seqs[0], lr=bad)
        with pytest.raises(ValueError, match="lr must be positive and finite"):
            FitConfig(lr=bad)


def test_early_stopping_counts_and_restores() -> None:
    rule = EarlyStopping(EarlyStop(patience=2, min_delta=0.5))
    assert [rule.on_epoch(e, c) for e, c in enumerate([3.0, 2.9, 2.8])] == [True, True, False]
    again = EarlyStopping(EarlyStop(patience=2, min_delta=0.5))
    again.load_state_dict(rule.state_dict())
    assert again.best == 3.0 and again.since_best == 2
    assert EarlyStopping(EarlyStop(target_loss=1.0)).on_epoch(0, 1.0) is False


def test_divergence_guard_keeps_the_lowest_state() -> None:
    w = torch.zeros(2)
    guard = DivergenceGuard({"w": w}, keep_lowest=True)
    assert guard.on_epoch(0, 5.0)
    w += 1.0
    assert guard.on_epoch(1, 4.0)  # lowest: w = 1
    w += 1.0
    assert guard.on_epoch(2, 6.0)
    assert not guard.on_epoch(3, float("nan")) and guard.diverged
    assert torch.equal(w, torch.ones(2))
    with pytest.raises(FloatingPointError, match="the cost became inf at epoch 0"):
        DivergenceGuard({"w": w}, keep_lowest=False).on_epoch(0, float("inf"))


@pytest.mark.parametrize("mode", ["windows", "steps"])
def test_closed_loop_masks_hit_their_share_and_are_seeded(mode: str) -> None:
    lengths = torch.tensor([401, 301, 401])

    def draw(seed: int) -> torch.Tensor:
        g = torch.Generator().manual_seed(seed)
        return closed_loop_mask(lengths, 400, 0.3, mode, (5, 15), g)

    keep = draw(0)
    assert keep.shape == (3, 400) and bool((keep[:, 0] == 1).all())
    fed = 1 - keep[0]
    shares = [float(1 - draw(s)[[0, 2]].mean()) for s in range(20)]
    assert abs(sum(shares) / len(shares) - 0.3) < 0.03
    assert torch.equal(draw(0), keep) and not torch.equal(draw(1), keep)
    if mode == "windows":  # runs of 5..15 steps (a run may be cut at the sequence end)
        runs, count = [], 0
        for v in fed.tolist()[:-15]:
            if v:
                count += 1
            elif count:
                runs.append(count)
                count = 0
        assert runs and min(runs) >= 5 and max(runs) <= 15
    assert bool((keep[1, 300:] == 1).all())  # nothing fed back past a sequence's end
    assert torch.equal(closed_loop_mask(lengths, 400, 0.0, mode, (5, 15), None), torch.ones(3, 400))


def test_closed_loop_training_runs_and_differs_from_teacher_forcing(toy) -> None:
    seqs, labels = toy
    tf = fit(HPRNNPB(SMALL, seed=0), seqs, labels, epochs=5, progress=False)
    cl = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        epochs=5,
        progress=False,
        closed_loop=0.5,
        closed_loop_span=(2, 3),
    )
    assert tf.loss_history[0] == cl.loss_history[0] or cl.loss_history[0] > 0
    assert cl.loss_history != tf.loss_history
    warm = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        epochs=5,
        progress=False,
        closed_loop=0.5,
        closed_loop_span=(2, 3),
        closed_loop_warmup=1.0,
    )
    assert warm.loss_history[0] == tf.loss_history[0]  # epoch 0 of the warm-up: share 0


def test_every_config_field_is_a_train_option_with_the_same_default() -> None:
    parser = build_parser()
    train = next(
        a for a in parser._subparsers._group_actions[0].choices.values() if a.prog.endswith("train")
    )
    dests = {a.dest: a for a in train._actions}
    for cls, skip in ((FitConfig, set()), (HPConfig, {"n_features"})):
        for f in fields(cls):
            if f.name in skip:
                continue
            assert f.name in dests, f"{cls.__name__}.{f.name} has no option"
            action = dests[f.name]
            assert option_name(f.name) in action.option_strings
            assert action.default == f.default, f.name
            assert str(f.default) in action.help


def test_options_round_trip_to_the_config() -> None:
    parser = argparse.ArgumentParser()
    add_config_options(parser, FitConfig)
    args = parser.parse_args(
        [
            "--epochs",
            "9",
            "--closed-loop-span",
            "2",
            "7",
            "--no-stop-on-divergence",
            "--max-seconds",
            "none",
            "--grad-clip",
            "2",
        ]
    )
    c = config_from_args(FitConfig, args)
    assert c == FitConfig(epochs=9, closed_loop_span=(2, 7), grad_clip=2.0)


def test_restarts_pick_the_best_screened_run_and_resume_exactly(toy, tmp_path) -> None:
    seqs, labels = toy
    kw = dict(
        epochs=12,
        restarts=3,
        restart_epochs=4,
        seed=2,
        input_noise=0.02,
        pb_decay=0.0,
        restart_criterion="cost",
        restart_finalists=1,  # the screening's best alone (finalists: the tests below)
        lr_anneal=0.0,  # extended on resume (8 -> 12 epochs)
    )
    a = fit(HPRNNPB(SMALL, seed=0), seqs, labels, progress=False, **kw)
    assert len(a.restart_scores) == 3 and a.restart_chosen == int(np.argmax(a.restart_scores))
    assert a.epochs == 12 and len(a.loss_history) == 12
    b = fit(HPRNNPB(SMALL, seed=0), seqs, labels, progress=False, **kw)
    assert a.loss_history == b.loss_history and a.restart_scores == b.restart_scores
    # the chosen restart's cost after screening is the best of the three
    assert -a.loss_history[3] == pytest.approx(max(a.restart_scores))
    ck = tmp_path / "r.resume.pt"
    fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        progress=False,
        checkpoint=ck,
        checkpoint_every=2,
        **{**kw, "epochs": 8},
    )
    c = fit(HPRNNPB(SMALL, seed=9), seqs, labels, progress=False, resume=ck, **kw)
    assert c.loss_history == a.loss_history and c.restart_chosen == a.restart_chosen
    one = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        progress=False,
        epochs=4,
        seed=2,
        input_noise=0.02,
        pb_decay=0.0,
    )
    assert -one.loss_history[-1] == pytest.approx(a.restart_scores[0])  # restart 0: as given


def test_seconds_count_every_restarts_screening(toy, monkeypatch) -> None:
    import hprnnpb.training.run as learning

    class Clock:  # each reading advances one "second"
        now = 0.0

        def perf_counter(self) -> float:
            self.now += 1.0
            return self.now

    seqs, labels = toy
    # in this process (workers=1): the monkeypatched clock counts every epoch
    kw = dict(epochs=6, restart_epochs=3, restart_criterion="cost", progress=False, workers=1)
    monkeypatch.setattr(learning, "time", Clock())
    screen = fit(HPRNNPB(SMALL, seed=0), seqs, labels, restarts=1, **{**kw, "epochs": 3})
    monkeypatch.setattr(learning, "time", Clock())
    three = fit(HPRNNPB(SMALL, seed=0), seqs, labels, restarts=3, **kw)
    # three screenings of 3 epochs each, then 3 more epochs for the winner
    assert three.seconds > 3 * screen.seconds
    assert three.epochs == 6


def test_the_assignment_criterion_rewards_what_on_pb_d(toy) -> None:
    from hprnnpb.evaluation.scores import assignment_score

    labels = ["a,x", "a,y", "b,x", "b,y"] * 3
    what_on_d = np.array(
        [[0.0 if lab.endswith("x") else 1.0, 0.0 if lab[0] == "a" else 1.0] for lab in labels]
    )
    assert assignment_score(what_on_d, labels) > 0 > assignment_score(what_on_d[:, ::-1], labels)
    with pytest.raises(ValueError, match="needs labels"):
        assignment_score(what_on_d, None)
    seqs, _ = toy
    with pytest.raises(ValueError, match="where,what"):
        fit(
            HPRNNPB(SMALL),
            seqs,
            ["x"] * len(seqs),
            progress=False,
            restarts=2,
            restart_criterion="assignment",
        )


def test_pb_cross_covariance_is_the_squared_covariance() -> None:
    from hprnnpb.nn.cost import pb_cross_covariance

    rng = np.random.default_rng(0)
    d = rng.normal(size=(12, 2))
    v = 0.7 * d[:, :1] + rng.normal(size=(12, 1))
    literal = sum(np.cov(d[:, i], v[:, 0], bias=True)[0, 1] ** 2 for i in range(2))
    got = pb_cross_covariance(torch.tensor(d), torch.tensor(v))
    assert float(got) == pytest.approx(literal, rel=1e-9)
    td = torch.tensor(d, requires_grad=True)
    tv = torch.tensor(v, requires_grad=True)
    assert torch.autograd.gradcheck(pb_cross_covariance, (td, tv))
    zeros = torch.zeros(5, 1, dtype=torch.float64, requires_grad=True)
    pb_cross_covariance(zeros, zeros).backward()  # the PB's start: finite, zero gradient
    assert float(zeros.grad.abs().max()) == 0.0
    with pytest.raises(ValueError, match="same number"):
        pb_cross_covariance(torch.zeros(3, 1), torch.zeros(4, 1))


def test_the_decorrelation_prior_decorrelates_the_pb(toy) -> None:
    from hprnnpb.nn.cost import pb_cross_covariance

    seqs, labels = toy
    kw = dict(epochs=20, seed=1, restarts=1, lr_anneal=0.0, progress=False)
    plain = fit(HPRNNPB(SMALL, seed=0), seqs, labels, pb_decorrelation=0.0, **kw)
    prior = fit(HPRNNPB(SMALL, seed=0), seqs, labels, pb_decorrelation=100.0, **kw)
    assert prior.config.pb_decorrelation == 100.0
    cov = [float(pb_cross_covariance(*r.pb.values)) for r in (plain, prior)]
    assert cov[1] < 0.1 * cov[0]


def test_cold_start_windows_are_whole_slices_of_each_sequence() -> None:
    rng = np.random.default_rng(0)
    seqs = [rng.normal(size=(n, 4)) for n in (30, 12, 5)]
    batch = pad(seqs, dtype=torch.float64)
    gen = torch.Generator().manual_seed(3)
    starts = set()
    for _ in range(20):
        x, y, m = cold_start_windows(batch.inputs, batch, 8, gen)
        assert x.shape == (3, 8, 4) and y.shape == (3, 8, 4) and m.shape == (3, 8)
        for i, seq in enumerate(seqs):
            s = int(np.flatnonzero((seq == x[i, 0].numpy()).all(1))[0])
            starts.add((i, s))
            n = min(8, len(seq) - 1)  # rows with a target
            np.testing.assert_array_equal(x[i, :n].numpy(), seq[s : s + n])
            np.testing.assert_array_equal(y[i, :n].numpy(), seq[s + 1 : s + n + 1])
            assert m[i].tolist() == [1.0] * n + [0.0] * (8 - n)
            assert s + n <= len(seq) - 1
    assert len({s for i, s in starts if i == 0}) > 5  # the long sequence's starts vary
    assert {s for i, s in starts if i == 1} == {0, 1, 2, 3}  # 12 rows: 11 targets, 8 a window
    assert {s for i, s in starts if i == 2} == {0}  # shorter than a window: from the start


def test_the_cold_start_loss_changes_training_and_is_recorded(toy) -> None:
    seqs, labels = toy
    kw = dict(epochs=15, seed=1, restarts=1, progress=False)
    plain = fit(HPRNNPB(SMALL, seed=0), seqs, labels, **kw)
    cold = fit(HPRNNPB(SMALL, seed=0), seqs, labels, cold_windows=1.0, cold_window_span=4, **kw)
    again = fit(HPRNNPB(SMALL, seed=0), seqs, labels, cold_windows=1.0, cold_window_span=4, **kw)
    assert cold.config.cold_windows == 1.0 and cold.config.cold_window_span == 4
    assert cold.loss_history == again.loss_history  # seeded windows: deterministic
    assert cold.loss_history[0] == plain.loss_history[0]  # C is recorded without the extra term
    assert cold.loss_history[-1] != plain.loss_history[-1]


def _finalists_kw(**more):
    kw = dict(restarts=3, restart_epochs=5, epochs=15, seed=1, progress=False)
    return {**kw, "restart_halving": False, **more}  # every restart screened in full


@pytest.mark.parametrize("criterion", ["closed_loop", "recognition"])
def test_finalists_keep_the_one_the_training_data_prefer(toy, criterion) -> None:
    from hprnnpb.data.dataset import pad
    from hprnnpb.evaluation.scores import closed_loop_worst, recognised_worst

    seqs, _ = toy  # no labels: the cost criterion screens, the finalist criterion picks
    kw = _finalists_kw(finalist_criterion=criterion)
    first = HPRNNPB(SMALL, seed=0)
    alone = fit(first, seqs, **kw)  # the screening's best, trained to the end
    both = HPRNNPB(SMALL, seed=0)
    kept = fit(both, seqs, **{**kw, "restart_finalists": 2})
    order = sorted(range(3), key=lambda i: -kept.restart_scores[i])
    assert kept.restart_scores == alone.restart_scores and kept.restart_chosen in order[:2]
    batch = pad(seqs, dtype=first.dtype)
    if criterion == "closed_loop":
        assert closed_loop_worst(both, kept.pb, batch) <= closed_loop_worst(first, alone.pb, batch)
    else:
        assert recognised_worst(both, kept.pb, batch) <= recognised_worst(first, alone.pb, batch)
    if kept.restart_chosen == alone.restart_chosen:
        assert kept.loss_history == alone.loss_history
    assert kept.epochs == alone.epochs == 15
    assert kept.config.finalist_criterion == criterion
    with pytest.raises(ValueError, match="restart_finalists must be >= 1"):
        FitConfig(restart_finalists=0)
    with pytest.raises(ValueError, match="finalist_criterion must be one of"):
        FitConfig(finalist_criterion="loss")
    assert FitConfig(restarts=1, restart_finalists=3).restart_finalists == 3  # at most 1 trains


def test_recognised_worst_recognises_afresh_and_counts_wrong_labels(toy) -> None:
    from hprnnpb.data.dataset import pad
    from hprnnpb.evaluation.scores import RECOGNITION_CHECK, closed_loop_worst, recognised_worst

    seqs, labels = toy
    model = HPRNNPB(SMALL, seed=0)
    result = fit(model, seqs, labels, epochs=200, restarts=1, seed=0, progress=False)
    batch = pad(seqs, dtype=model.dtype)
    errors, worst = recognised_worst(model, result.pb, batch, labels)
    found = recognize(model, seqs, **RECOGNITION_CHECK)
    assert worst == closed_loop_worst(model, found, batch)  # generated from what was found
    assert worst != closed_loop_worst(model, result.pb, batch)  # not from the trained PB
    centroids = result.pb.numpy()
    nearest = nearest_centroid(centroids, labels, found.numpy())
    assert errors == sum(a != b for a, b in zip(nearest, labels, strict=True))
    shuffled = [labels[(i + 1) % len(labels)] for i in range(len(labels))]  # centroids moved
    wrong, same = recognised_worst(model, result.pb, batch, shuffled)
    expected = nearest_centroid(centroids, shuffled, found.numpy())
    assert wrong == sum(a != b for a, b in zip(expected, shuffled, strict=True)) > errors
    assert same == worst and recognised_worst(model, result.pb, batch)[0] == 0  # no labels


@pytest.mark.parametrize("crash_at", [5, 15])  # in the first finalist (the second re-screens)
def test_finalists_resume_after_a_crash_like_an_uninterrupted_run(toy, tmp_path, crash_at) -> None:
    seqs, _ = toy
    kw = _finalists_kw(restart_finalists=2)
    m1 = HPRNNPB(SMALL, seed=0)
    r1 = fit(m1, seqs, **kw)
    ck = tmp_path / "run.resume.pt"
    calls = []

    def crash(epoch: int, loss: float) -> None:
        calls.append(epoch)
        if len(calls) == crash_at:  # finalists' epochs 5..14 each (screening: no callback)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # one finalist after the other (in this process)
        fit(
            HPRNNPB(SMALL, seed=0),
            seqs,
            callback=crash,
            checkpoint=ck,
            checkpoint_every=3,
            workers=1,
            **kw,
        )
    m2 = HPRNNPB(SMALL, seed=0)
    r2 = fit(m2, seqs, resume=ck, **kw)
    assert r2.loss_history == r1.loss_history and r2.restart_chosen == r1.restart_chosen
    for a, b in zip(m1.state_dict().values(), m2.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(r1.pb.rho_d, r2.pb.rho_d) and torch.equal(r1.pb.rho_v, r2.pb.rho_v)
    if crash_at == 15:  # a finished finalist trained to 15 epochs: the count must stay
        with pytest.raises(ValueError, match="resume it with epochs=15, not 30"):
            fit(HPRNNPB(SMALL, seed=0), seqs, resume=ck, **{**kw, "epochs": 30})


def test_the_finalists_assignment_rank() -> None:
    from hprnnpb.evaluation.scores import assignment_rank

    labels = ["line,yellow", "line,green", "wave,yellow", "wave,green"] * 2
    colour = np.array([1.0, -1.0, 1.0, -1.0] * 2)
    movement = np.array([1.0, 1.0, -1.0, -1.0] * 2)
    jitter = np.array([0.1, -0.1] * 4)
    assert assignment_rank(np.stack([colour + jitter, movement], 1), labels, 1) == 0
    assert assignment_rank(np.stack([movement, colour], 1), labels, 1) == 2  # swapped
    weak = movement * 0.1 + np.array([0.3, -0.3, -0.3, 0.3] * 2)  # "where" within-spread wide
    assert assignment_rank(np.stack([colour, weak], 1), labels, 1) == 1


def test_a_stored_config_without_the_newer_keys_reads_as_the_run_it_was() -> None:
    stored = FitConfig().to_dict()
    newer = ("pb_decorrelation", "restart_finalists", "cold_windows", "finalist_criterion")
    for key in (*newer, "lr_anneal"):
        del stored[key]  # a checkpoint written before these fields existed
    old = FitConfig.from_dict(stored)
    assert (old.pb_decorrelation, old.restart_finalists, old.cold_windows) == (0.0, 1, 0.0)
    assert (old.finalist_criterion, old.lr_anneal) == ("closed_loop", 0.0)
    assert FitConfig.from_dict(FitConfig().to_dict()) == FitConfig()  # complete: as given
    assert FitConfig().restart_finalists == 3 and FitConfig().pb_decorrelation == 5.0


def test_lr_anneal_factor_against_its_literal_schedule() -> None:
    from hprnnpb.training.schedules import anneal_factor

    config = FitConfig(epochs=10, lr_anneal=0.5, lr_anneal_floor=0.2)
    # epochs 0-4 at full rate, then 5..9 fall linearly from 1 to 0.2 (steps of 0.2)
    expected = [1.0] * 5 + [1.0, 0.8, 0.6, 0.4, 0.2]
    assert [anneal_factor(config, e) for e in range(10)] == pytest.approx(expected)
    with pytest.raises(ValueError, match=r"lr_anneal must be in \[0, 1\]"):
        FitConfig(lr_anneal=1.5)
    with pytest.raises(ValueError, match=r"lr_anneal_floor must be in \[0, 1\]"):
        FitConfig(lr_anneal=0.5, lr_anneal_floor=-0.1)
    assert anneal_factor(config.replace(lr_anneal=0.0), 9) == 1.0


def test_lr_anneal_keeps_the_early_epochs_and_resumes_exactly(toy, tmp_path) -> None:
    seqs, labels = toy
    kw = dict(epochs=20, seed=1, restarts=1, progress=False)
    plain = fit(HPRNNPB(SMALL, seed=0), seqs, labels, lr_anneal=0.0, **kw)
    m1 = HPRNNPB(SMALL, seed=0)
    annealed = fit(m1, seqs, labels, lr_anneal=0.5, **kw)
    # updates 0-9 at the full rates: the costs before updates 0-10 are the plain run's
    assert annealed.loss_history[:11] == plain.loss_history[:11]
    assert annealed.loss_history[11:] != plain.loss_history[11:]
    ck = tmp_path / "run.resume.pt"

    def crash(epoch: int, loss: float) -> None:
        if epoch == 14:  # inside the annealed share
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fit(
            HPRNNPB(SMALL, seed=0),
            seqs,
            labels,
            lr_anneal=0.5,
            callback=crash,
            checkpoint=ck,
            checkpoint_every=4,
            **kw,
        )
    m2 = HPRNNPB(SMALL, seed=0)
    resumed = fit(m2, seqs, labels, lr_anneal=0.5, resume=ck, **kw)
    assert resumed.loss_history == annealed.loss_history
    for a, b in zip(m1.state_dict().values(), m2.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    # 12 epochs of a 20-epoch run annealed from epoch 10: 40 epochs would not have
    with pytest.raises(ValueError, match=r"from epoch 11 on they differ under epochs=40"):
        fit(HPRNNPB(SMALL, seed=0), seqs, labels, lr_anneal=0.5, resume=ck, **{**kw, "epochs": 40})
    early = tmp_path / "early.resume.pt"  # stopped before any annealed epoch: may be extended

    def crash_early(epoch: int, loss: float) -> None:
        if epoch == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fit(HPRNNPB(SMALL, seed=0), seqs, labels, lr_anneal=0.5, callback=crash_early,
            checkpoint=early, checkpoint_every=2, **kw)  # fmt: skip
    longer = {**kw, "epochs": 40}
    whole = fit(HPRNNPB(SMALL, seed=0), seqs, labels, lr_anneal=0.5, **longer)
    extended = fit(HPRNNPB(SMALL, seed=0), seqs, labels, lr_anneal=0.5, resume=early, **longer)
    assert extended.loss_history == whole.loss_history


def test_command_line_is_the_command_as_run_shell_quoted(monkeypatch) -> None:
    assert command_line("nao-observe", ["pretrain", "--env-kwargs", '{"vision": "analytic"}']) == (
        'nao-observe pretrain --env-kwargs \'{"vision": "analytic"}\''
    )
    monkeypatch.setattr("sys.argv", ["prog.py", "--out", "a b"])
    assert command_line() == "prog.py --out 'a b'"
    assert command_line("nao-observe") == "nao-observe --out 'a b'"

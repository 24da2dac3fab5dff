"""EnsembleRecognizer: the members' mean against members run alone, its surprise, its errors,
and the wrapper's ensemble of checkpoints."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import nao_observe_env  # noqa: F401  (registers the ids)
from hprnnpb import HPRNNPB, HPConfig
from hprnnpb.inference.ensemble import EnsembleRecognizer, recognizer_of
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.inference.surprise import split_surprise, surprise
from nao_observe_env.wrappers.forward_model import ForwardModelObservation
from nao_observe_env.wrappers.pretrained import MODELS_DIR


def _stream(seqs: list[np.ndarray]) -> list[np.ndarray | None]:
    """Seen rows with two hidden stretches: the fill-in runs closed loop in every member."""
    x = seqs[0]
    return [x[0], x[1], x[2], None, None, None, x[6], x[7], None, None, x[10]]


def _members(trained) -> list[OnlineRecognizer]:
    model, result, _ = trained
    other = HPRNNPB(HPConfig(n_dorsal=8, n_ventral=8), seed=3)
    other.load_state_dict(model.state_dict())
    noise = torch.Generator().manual_seed(3)
    for p in other.parameters():  # a second network: the same one, perturbed
        p.data += 0.05 * p.data.std() * torch.randn(p.shape, generator=noise, dtype=p.dtype)
    return [
        OnlineRecognizer.with_table(model, result.pb, horizon=3, mixture=10.0),
        OnlineRecognizer.with_table(other, result.pb, horizon=3),
    ]


def test_the_ensemble_is_the_mean_of_its_members_run_alone(trained) -> None:
    stream = _stream(trained[2])
    alone = [[m.step(r) for r in stream] for m in _members(trained)]
    ensemble = EnsembleRecognizer(_members(trained))
    together = [ensemble.step(r) for r in stream]
    before = None
    for t, (p, a, b) in enumerate(zip(together, *alone, strict=True)):
        assert p.hidden == a.hidden == (stream[t] is None)
        np.testing.assert_allclose(p.estimate, (a.estimate + b.estimate) / 2)
        np.testing.assert_allclose(p.next, (a.next + b.next) / 2)
        np.testing.assert_allclose(p.ahead, (a.ahead + b.ahead) / 2)
        np.testing.assert_array_equal(p.rho, a.rho)  # the first member's PB
        assert (p.pb_shift_d, p.pb_shift_v) == (a.pb_shift_d, a.pb_shift_v)
        if stream[t] is None or before is None:
            assert p.surprise == p.surprise_what == p.surprise_where == 0.0
        else:  # scored against the ensemble's own prediction, not a member's
            assert p.surprise == pytest.approx(surprise(stream[t], before))
            what, where = split_surprise(stream[t], before)
            assert (p.surprise_what, p.surprise_where) == pytest.approx((what, where))
        before = p.next
    # the members disagree while hidden, so the mean is not just one of them
    assert not np.allclose(alone[0][5].estimate, alone[1][5].estimate)


def test_one_member_is_that_recogniser(trained) -> None:
    model, result, seqs = trained
    stream = _stream(seqs)
    alone = OnlineRecognizer.with_table(model, result.pb, mixture=10.0)
    one = EnsembleRecognizer([OnlineRecognizer.with_table(model, result.pb, mixture=10.0)])
    for r in stream:
        a, p = alone.step(r), one.step(r)
        np.testing.assert_array_equal(p.estimate, a.estimate)
        np.testing.assert_array_equal(p.next, a.next)
        assert p.surprise == pytest.approx(a.surprise)


def test_recognizer_of_one_network_is_that_recogniser(trained) -> None:
    one, two = _members(trained)
    assert recognizer_of([one]) is one
    both = recognizer_of([one, two])
    assert isinstance(both, EnsembleRecognizer) and both.members == (one, two)
    with pytest.raises(ValueError, match="at least one member"):
        recognizer_of([])


def test_reset_starts_every_member_again(trained) -> None:
    stream = _stream(trained[2])
    ensemble = EnsembleRecognizer(_members(trained))
    first = [ensemble.step(r).next for r in stream]
    ensemble.reset()
    second = [ensemble.step(r) for r in stream]
    np.testing.assert_array_equal(np.stack(first), np.stack([p.next for p in second]))
    assert second[0].surprise == 0.0


def test_bad_rows_leave_every_member_as_it_was(trained) -> None:
    ensemble = EnsembleRecognizer(_members(trained))
    ensemble.step(trained[2][0][0])
    states = [m._h.copy() for m in ensemble.members]
    with pytest.raises(ValueError, match="NaN"):
        ensemble.step(np.full(4, np.nan))
    with pytest.raises(ValueError, match="shape"):
        ensemble.step(np.zeros(3))
    for member, state in zip(ensemble.members, states, strict=True):
        np.testing.assert_array_equal(member._h, state)


def test_members_are_checked(trained) -> None:
    model = trained[0]
    with pytest.raises(ValueError, match="at least one member"):
        EnsembleRecognizer([])
    with pytest.raises(TypeError, match="member 1 must be an OnlineRecognizer"):
        EnsembleRecognizer([OnlineRecognizer(model), model])  # type: ignore[list-item]
    wide = HPRNNPB(HPConfig(n_features=3, n_dorsal=4, n_ventral=4), seed=0)
    with pytest.raises(ValueError, match="member 1 reads rows of width 6, member 0 of width 4"):
        EnsembleRecognizer([OnlineRecognizer(model), OnlineRecognizer(wide)])
    with pytest.raises(ValueError, match="member 1 predicts 4 rows ahead, member 0 5"):
        EnsembleRecognizer([OnlineRecognizer(model), OnlineRecognizer(model, horizon=4)])


# -- the wrapper -------------------------------------------------------------------------


def _episode(env: gym.Env, steps: int = 70) -> list[dict]:
    _, info = env.reset(seed=3)
    found = [info["forward_model"]]
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        found.append(info["forward_model"])
    env.close()
    return found


def _occluded() -> gym.Env:
    return gym.make("NaoObserveOccluded-v0", vision="analytic", timing="smooth")


def test_the_wrapper_takes_a_list_of_checkpoints_as_an_ensemble() -> None:
    """Two shipped smooth-timing models (paper data, and a movement family): the ensemble's
    fill-in is the mean of each model's own, step by step; the observation keeps its shape."""
    paths = [MODELS_DIR / "forward_smooth.pt", MODELS_DIR / "forward_family_smooth.pt"]
    alone = [_episode(ForwardModelObservation(_occluded(), model=p)) for p in paths]
    env = ForwardModelObservation(_occluded(), model=paths)
    assert isinstance(env.recognizer, EnsembleRecognizer) and len(env.models) == 2
    single = ForwardModelObservation(_occluded(), model=paths[0])
    assert env.observation_space == single.observation_space
    single.close()
    both = _episode(env)
    for a, b, p in zip(*alone, both, strict=True):
        assert p["hidden"] == a["hidden"] == b["hidden"]
        mean = (a["estimate_uv_ref"] + b["estimate_uv_ref"]) / 2
        np.testing.assert_allclose(p["estimate_uv_ref"], mean, atol=1e-9)
        np.testing.assert_array_equal(p["pb"], a["pb"])  # the first member's PB
    hidden = [t for t, p in enumerate(both) if p["hidden"]]
    assert hidden, "the stream had no fill-in"
    t = hidden[-1]  # the two models fill in differently, so the mean is neither
    assert not np.allclose(alone[0][t]["estimate_uv_ref"], alone[1][t]["estimate_uv_ref"])


def test_the_wrapper_refuses_an_ensemble_it_cannot_serve() -> None:
    smooth = MODELS_DIR / "forward_smooth.pt"
    other = HPRNNPB(HPConfig(n_pb_ventral=2), seed=0)
    with pytest.raises(
        ValueError, match=r"ensemble member 1 has PB sizes .* \(1, 2\), member 0 \(1, 3\)"
    ):
        ForwardModelObservation(_occluded(), model=[smooth, other])
    with pytest.raises(ValueError, match="model is an empty list"):
        ForwardModelObservation(_occluded(), model=[])


def test_an_ensemble_member_that_does_not_fit_the_env_is_named() -> None:
    paper = MODELS_DIR / "forward_paper.pt"  # made for the paper timing, not the smooth one
    with pytest.raises(ValueError, match=r"forward_paper\.pt does not fit this env"):
        ForwardModelObservation(_occluded(), model=[MODELS_DIR / "forward_smooth.pt", paper])


def test_the_shipped_ensemble_is_the_shipped_recipe_from_other_seeds() -> None:
    """Each member of forward_family_tracking.pt's ensemble was made by its command with only
    --seed (and --out) changed, and without --baselines (the Elman and GRU files it also
    wrote): the same data, network, fit settings and recognition, and other weights."""
    from hprnnpb import read_metadata
    from nao_observe_env.wrappers.pretrained import model_weights, shipped_ensemble

    main, *members = shipped_ensemble()
    want = read_metadata(main)

    def command(meta: dict) -> list[str]:  # without --seed S, --out PATH and --baselines
        words = [w for w in meta["command"].split() if w != "--baselines"]
        drop = {i + d for i, w in enumerate(words) if w in ("--seed", "--out") for d in (0, 1)}
        return [w for i, w in enumerate(words) if i not in drop]

    digests = {model_weights(main)}
    for path in members:
        got = read_metadata(path)
        seed = int(path.stem.rpartition("_seed")[2])
        assert got["fit"] == {**want["fit"], "seed": seed} and seed != want["fit"]["seed"]
        assert command(got) == command(want) and f"--seed {seed}" in got["command"]
        for key in ("network", "data", "env", "env_id", "env_kwargs", "recognition"):
            assert got[key] == want[key], key
        digests.add(model_weights(path))
    assert len(digests) == 1 + len(members) >= 3


def test_shipped_ensemble_names_what_is_missing() -> None:
    from nao_observe_env.wrappers.pretrained import shipped_ensemble

    with pytest.raises(ValueError, match=r"'nope\.pt' is not a shipped forward model"):
        shipped_ensemble("nope.pt")
    with pytest.raises(ValueError, match=r"forward_paper\.pt has no shipped ensemble"):
        shipped_ensemble("forward_paper.pt")

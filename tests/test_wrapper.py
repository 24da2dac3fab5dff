"""ForwardModelObservation: spaces, checkers, determinism, metadata checks, pretraining."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import nao_observe_env  # noqa: F401  (registers the ids)
from hprnnpb import load, read_metadata, save
from hprnnpb.inference.timing import dwell_timing_of
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.geometry.primitives import minimum_jerk
from nao_observe_env.training.pretrain import pretrain
from nao_observe_env.wrappers.forward_model import SURPRISE_SCALE, ForwardModelObservation
from nao_observe_env.wrappers.pretrained import find_forward_model

FAST = {"vision": "analytic", "timing": "smooth"}


@pytest.fixture(scope="module")
def small_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small forward model for the smooth timing, made by the project's own pretraining
    (1 episode per class, 1 loop, 60 epochs; 10 + 10 hidden units)."""
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("fm") / "forward_smooth.pt"
    result = small_pretrain(out)
    assert result.path == out and len(result.data) == 4
    return out


def pretrain_config():
    from nao_observe_env.training.pretrain import RECIPES

    return RECIPES["smooth"][0].replace(epochs=60)


def small_pretrain(out: Path, **changes):
    """``pretrain`` of the small smooth-timing model (1 episode per class, 1 loop, 10 + 10
    hidden units, :func:`pretrain_config`), with ``changes`` over those keywords."""
    keywords = {
        "out": out,
        "per_class": 1,
        "loops": 1,
        "config": pretrain_config(),
        "network": {"n_dorsal": 10, "n_ventral": 10},
        "progress": False,
        "command": "test",
    }
    return pretrain("NaoObserve-v0", FAST, **(keywords | changes))


def test_pretraining_records_its_settings(small_model: Path) -> None:
    ckpt = load(small_model)
    meta = ckpt.metadata
    assert meta["kind"] == "forward_model" and meta["command"] == "test"
    assert meta["env"]["timing"] == "smooth" and meta["env"]["dt"] == 0.2
    assert meta["env"]["colours"] == ["yellow", "green"] and meta["data"]["loops"] == 1
    assert meta["fit"]["epochs"] == 60 and ckpt.fit_result.config.epochs == 60
    assert ckpt.fit_result.labels.count("cosine,yellow") == 1


def test_pretraining_in_event_time_records_the_dwell_timing(tmp_path: Path) -> None:
    """The paper timing's data move, then hold: pretraining learns that timing, trains on the
    waypoints and records it, and the wrapper's recogniser steps in event time."""
    from nao_observe_env.training.pretrain import RECIPES

    out = tmp_path / "forward_paper.pt"
    result = pretrain(
        "NaoObserve-v0",
        {"vision": "analytic"},
        out=out,
        per_class=1,
        loops=3,
        config=RECIPES["paper"][0].replace(epochs=30),
        network={"n_dorsal": 10, "n_ventral": 10},
        progress=False,
        command="test",
    )
    meta = load(out).metadata
    timing = dwell_timing_of(meta)
    assert timing is not None and timing == result.timing and timing.period == 20  # 4 s / 0.2
    np.testing.assert_allclose(timing.profile[:6], minimum_jerk(np.arange(6) / 5), atol=0.02)
    assert meta["data"]["steps"] == 4 * 1200 and meta["data"]["trained_rows"] == 4 * 60
    env = ForwardModelObservation(gym.make("NaoObserveOccluded-v0", vision="analytic"), model=out)
    assert env.recognizer.timing == timing
    env.close()
    smooth = dwell_timing_of(load(find_forward_model(EnvSettings(timing="smooth"))).metadata)
    assert smooth is None and dwell_timing_of(read_metadata(find_forward_model(EnvSettings())))
    with pytest.raises(ValueError, match="no move-then-hold"):
        pretrain(
            "NaoObserve-v0",
            FAST,
            out=tmp_path / "smooth.pt",
            per_class=1,
            loops=1,
            config=RECIPES["smooth"][0].replace(epochs=1),
            progress=False,
            event_time=True,
        )
    assert not (tmp_path / "smooth.pt").exists()


def test_baselines_only_trains_the_same_baselines_with_their_own_seed(tmp_path: Path) -> None:
    """``forward=False`` (``--baselines-only``) trains the baselines that ``baselines=True``
    trains beside the forward model, bit for bit at the same seed, writes no forward model,
    and gives the baselines a seed of their own; bad combinations are refused up front."""
    from hprnnpb.baselines.files import load_predictor
    from nao_observe_env.cli.main import main

    def run(folder: str, seed: int, *, forward: bool, kinds=True) -> dict[str, Path]:
        out = tmp_path / folder / "forward_smooth.pt"
        out.parent.mkdir()
        config = pretrain_config().replace(epochs=5, seed=seed)
        result = small_pretrain(out, config=config, baselines=kinds, forward=forward)
        assert out.exists() == forward and (result.model is None) == (not forward)
        return result.baselines

    both = run("both", 1, forward=True)
    only, other = run("only", 1, forward=False), run("s2", 2, forward=False)
    gru = run("gru", 1, forward=False, kinds="gru")  # one kind, as --baselines-only gru
    assert set(both) == set(only) == {"elman", "gru"} and set(gru) == {"gru"}
    assert not (gru["gru"].parent / "elman_smooth.pt").exists()
    torch.testing.assert_close(
        load_predictor(gru["gru"])[0].state_dict(), load_predictor(only["gru"])[0].state_dict()
    )
    for kind in both:
        (a, meta_a), (b, meta_b) = load_predictor(both[kind]), load_predictor(only[kind])
        (c, meta_c) = load_predictor(other[kind])
        for name, value in a.state_dict().items():
            torch.testing.assert_close(b.state_dict()[name], value, rtol=0, atol=0)
        assert not all(torch.equal(c.state_dict()[n], v) for n, v in a.state_dict().items())
        assert meta_b["fit"]["seed"] == 1 and meta_c["fit"]["seed"] == 2
        assert meta_b["kind"] == kind and meta_b["command"] == "test"
        assert "stream_means" in meta_a and "stream_means" not in meta_b  # no HP-RNNPB trained
        assert meta_b["dwell_timing"] == meta_a["dwell_timing"] and meta_b["data"] == meta_a["data"]
    with pytest.raises(ValueError, match="trains nothing"):
        pretrain("NaoObserve-v0", FAST, out=tmp_path / "x.pt", forward=False, progress=False)
    with pytest.raises(ValueError, match="baseline kind must be one of"):
        pretrain("NaoObserve-v0", FAST, out=tmp_path / "x.pt", baselines=("lstm",))
    out = str(tmp_path / "y.pt")
    for extra in (["--resume"], ["--checkpoint-every", "10"], ["lstm"]):
        assert main(["pretrain", "--out", out, "--baselines-only", *extra]) == 2
    assert not (tmp_path / "y.pt").exists()


def _wrapped(model: Path, env_id: str = "NaoObserveOccluded-v0", **kwargs):
    return ForwardModelObservation(gym.make(env_id, **{**FAST, **kwargs}), model=model)


def test_observation_layout_and_info(small_model: Path) -> None:
    env = _wrapped(small_model)
    try:
        obs, info = env.reset(seed=1)
        assert obs.shape == (8 + 3 * 4 + 2 + 2,) and obs.dtype == np.float32
        assert env.observation_space.contains(obs)
        fm = info["forward_model"]
        assert set(fm) == {
            "estimate_uv",
            "next_uv",
            "ahead_uv",
            "estimate_uv_ref",
            "pb",
            "surprise",
            "surprise_what",
            "surprise_where",
            "pb_shift_d",
            "pb_shift_v",
            "hidden",
        }
        np.testing.assert_allclose(fm["estimate_uv"], info["ball_uv"], atol=1e-6)  # seen
        hidden_steps = 0
        for _ in range(78):
            obs, _, _, truncated, info = env.step(np.zeros(2, np.float32))
            assert env.observation_space.contains(obs)
            fm = info["forward_model"]
            assert obs[-1] == float(fm["hidden"])
            assert obs[-2] == pytest.approx(fm["surprise"] / (fm["surprise"] + SURPRISE_SCALE))
            np.testing.assert_allclose(obs[20:22], fm["pb"], atol=1e-6)
            hidden_steps += fm["hidden"]
            if fm["hidden"]:  # the fill-in sits in the layer of the last detection
                layer = 0 if info["colour"] == "yellow" else 1
                np.testing.assert_allclose(
                    obs[8 + 2 * layer : 10 + 2 * layer], fm["estimate_uv"], atol=1e-6
                )
            if truncated:
                break
        assert hidden_steps > 0
    finally:
        env.close()


def test_checkers_and_seeded_episodes(small_model: Path) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = _wrapped(small_model)
    check_env(env, skip_render_check=True)
    sb3_check_env(_wrapped(small_model))
    runs = []
    for _ in range(2):
        e = _wrapped(small_model)
        e.action_space.seed(4)
        obs, _ = e.reset(seed=7)
        trace = [obs]
        for _ in range(40):
            trace.append(e.step(e.action_space.sample())[0])
        runs.append(np.array(trace))
        e.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_dict_observations_get_a_forward_model_key(small_model: Path) -> None:
    env = _wrapped(small_model, obs_mode="dict")
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"vector", "image", "forward_model"}
    assert env.observation_space.contains(obs)
    env.close()


def test_a_model_for_other_settings_is_refused(small_model: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"timing: checkpoint 'smooth', env 'paper'"):
        ForwardModelObservation(gym.make("NaoObserve-v0", vision="analytic"), model=small_model)
    with pytest.raises(ValueError, match=r"speed: checkpoint 1\.0, env 2\.0"):
        _wrapped(small_model, speed=2.0)
    with pytest.raises(ValueError, match=r"primitives: the env draws.*allow_new_primitives"):
        _wrapped(small_model, primitives=("circle",))
    model, result = load(small_model)
    bare = save(tmp_path / "bare.pt", model, result)
    with pytest.raises(ValueError, match="records no env settings"):
        _wrapped(bare)
    with pytest.raises(TypeError, match="wraps a NaoObserveEnv"):
        ForwardModelObservation(gym.make("CartPole-v1"), model=small_model)
    with pytest.raises(ValueError, match="obs_mode"):
        _wrapped(small_model, obs_mode="image")


def test_new_primitives_are_served_on_request_and_the_rest_still_checked(
    small_model: Path,
) -> None:
    env = gym.make("NaoObserve-v0", vision="analytic", timing="smooth", primitives=("circle",))
    wrapped = ForwardModelObservation(env, model=small_model, allow_new_primitives=True)
    obs, info = wrapped.reset(seed=0)
    assert wrapped.observation_space.contains(obs) and "estimate_uv" in info["forward_model"]
    wrapped.close()
    with pytest.raises(ValueError, match=r"speed: checkpoint 1\.0, env 2\.0"):
        ForwardModelObservation(
            gym.make("NaoObserve-v0", vision="analytic", timing="smooth", speed=2.0),
            model=small_model,
            allow_new_primitives=True,
        )


def test_render_overlays_the_estimate(small_model: Path) -> None:
    env = _wrapped(small_model, render_mode="rgb_array")
    env.reset(seed=1)
    plain = env.env.render()
    drawn = env.render()
    assert drawn.shape == plain.shape and (drawn != plain).any()
    env.close()


def test_gym_make_wrappers_spec_round_trip(small_model: Path) -> None:
    env = _wrapped(small_model)
    spec = env.spec
    assert spec is not None
    names = [w.name for w in spec.additional_wrappers]
    assert "ForwardModelObservation" in names
    again = gym.make(spec)
    assert isinstance(again, ForwardModelObservation)
    again.close()
    env.close()

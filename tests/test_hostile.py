"""Hostile input: any action, reset option or constructor keyword either works or raises a
ValueError, and the env (bare, through gym.make's checkers, or wrapped) keeps working."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nao_observe_env  # noqa: F401
from nao_observe_env.envs.env import NaoObserveEnv

FAST = {"vision": "analytic", "timing": "smooth"}
SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(allow_nan=True),
    st.text(max_size=4),
    st.binary(max_size=4),
)
actions = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=2),
    st.tuples(st.floats(-1e300, 1e300), st.floats(-1e300, 1e300)),
    st.builds(
        lambda v, dt: np.asarray(v).astype(dt),
        st.lists(st.floats(-10, 10), min_size=0, max_size=5),
        st.sampled_from([np.float16, np.float32, np.float64, np.int8, np.int64, np.uint8, bool]),
    ),
    st.dictionaries(st.text(max_size=3), scalars, max_size=2),
    st.just(object()),
    st.just([[1.0, 2.0], [3.0]]),
)


def _makers():
    return {
        "bare": lambda: NaoObserveEnv(**FAST),
        "gym.make": lambda: gym.make("NaoObserve-v0", **FAST),
    }


@pytest.fixture(scope="module", params=["bare", "gym.make"])
def env(request):
    e = _makers()[request.param]()
    yield e
    e.close()


def _still_works(env) -> None:
    obs, reward, _, truncated, _ = env.step(np.zeros(2, np.float32))
    assert env.observation_space.contains(obs) and np.isfinite(reward)
    if truncated:
        env.reset()


@SETTINGS
@given(action=actions)
def test_any_action_steps_or_raises_value_error(env, action) -> None:
    env.reset(seed=0)
    try:
        obs, reward, _, _, _ = env.step(action)
    except ValueError:
        pass
    else:
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    _still_works(env)


option_values = st.one_of(
    scalars,
    st.sampled_from(
        [
            "cosine",
            "square",
            "circle",
            "yellow",
            "green",
            "random",
            "none",
            "per_loop",
            "colour",
            "jump_curve",
            "jump_off",
        ]
    ),
    st.lists(st.tuples(st.floats(-5, 100), st.floats(-5, 100)), max_size=3),
    st.lists(scalars, max_size=3),
)
options = st.one_of(
    st.none(),
    scalars,
    st.lists(scalars, max_size=2),
    st.dictionaries(
        st.one_of(st.sampled_from(["primitive", "colour", "occlusion", "violation"]), scalars),
        option_values,
        max_size=4,
    ),
)


@SETTINGS
@given(opts=options, seed=st.one_of(st.none(), st.integers(-5, 2**40), scalars))
def test_any_reset_options_reset_or_raise_value_error(env, opts, seed) -> None:
    env.reset(seed=1)
    env.step(np.zeros(2, np.float32))
    try:
        obs, _ = env.reset(seed=seed, options=opts)
    except ValueError:
        _still_works(env)  # the episode in progress goes on
    else:
        assert env.observation_space.contains(obs)
    env.reset(seed=2)
    _still_works(env)


def test_a_failed_first_reset_leaves_a_fresh_gym_make_env_usable() -> None:
    """The bug a new user hit: bad options on the very first reset, then a correct one."""
    env = gym.make("NaoObserve-v0", vision="analytic")
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"color": "red"})
    env.reset(seed=0)
    env.step(env.action_space.sample())
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))
    env.step(env.action_space.sample())
    env.close()


def test_a_failed_reset_leaves_the_generator_alone() -> None:
    a, b = NaoObserveEnv(**FAST), NaoObserveEnv(**FAST)
    a.reset(seed=5)
    b.reset(seed=5)
    with pytest.raises(ValueError):
        a.reset(options={"primitive": "zigzag"})
    oa, _ = a.reset()
    ob, _ = b.reset()
    np.testing.assert_array_equal(oa, ob)
    a.close()
    b.close()


keywords = st.fixed_dictionaries(
    {},
    optional={
        "vision": st.one_of(st.sampled_from(["render", "analytic", "x"]), scalars),
        "resolution": st.one_of(
            st.tuples(st.integers(-10, 400), st.integers(-10, 300)), scalars, st.lists(scalars)
        ),
        "dt": st.one_of(st.floats(-1, 100), scalars),
        "obs_mode": st.one_of(st.sampled_from(["vector", "dict", "image"]), scalars),
        "timing": st.one_of(st.sampled_from(["paper", "smooth"]), scalars),
        "primitives": st.one_of(
            st.lists(st.sampled_from(["cosine", "zigzag"]), max_size=3), scalars
        ),
        "colours": st.one_of(
            st.lists(st.sampled_from(["yellow", "green", "red"]), max_size=3), scalars
        ),
        "occlusion": option_values,
        "violation": option_values,
        "noise_std": st.one_of(st.floats(-1, 1), scalars),
        "loops": st.one_of(st.integers(-2, 3), scalars),
        "speed": st.one_of(st.floats(-1, 8), scalars),
        "max_head_speed": st.one_of(st.floats(-1, 5), scalars),
        "render_view": st.one_of(st.sampled_from(["observer", "scene"]), scalars),
        "layout": st.one_of(st.none(), scalars),
    },
)


@settings(max_examples=80, deadline=None)
@given(kwargs=keywords)
def test_any_constructor_keywords_build_or_raise_value_error(kwargs) -> None:
    kwargs = {"vision": "analytic", **kwargs}
    try:
        env = NaoObserveEnv(**kwargs)
    except ValueError:
        return
    try:
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))
    finally:
        env.close()


def test_the_forward_model_wrapper_survives_bad_actions(tmp_path) -> None:
    from nao_observe_env.wrappers.forward_model import ForwardModelObservation
    from nao_observe_env.wrappers.pretrained import shipped_models

    if not any("smooth" in p.name for p in shipped_models()):
        pytest.skip("no shipped smooth-timing forward model")
    env = ForwardModelObservation(gym.make("NaoObserveOccluded-v0", **FAST))
    env.reset(seed=0)
    before = env.recognizer._h.copy()  # the recogniser must not advance on a failed step
    for bad in ([np.nan, 0], "up", [1, 2, 3], None, {"a": 1}):
        with pytest.raises(ValueError):
            env.step(bad)
    np.testing.assert_array_equal(env.recognizer._h, before)
    obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.observation_space.contains(obs)
    env.close()

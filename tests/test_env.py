"""The registered Gymnasium envs: checkers, determinism, render, bad input."""

from __future__ import annotations

import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import nao_observe_env
from nao_observe_env import ENV_IDS
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.episode import VIOLATIONS
from nao_observe_env.geometry.primitives import TIMINGS


def _make(env_id: str, **kw: object) -> gym.Env:
    return gym.make(env_id, **kw)


def test_ids_registered() -> None:
    assert "NaoObserve-v0" in ENV_IDS and "NaoObserveOccluded-v0" in ENV_IDS
    for env_id in ENV_IDS:
        assert gym.spec(env_id).max_episode_steps == nao_observe_env.MAX_EPISODE_STEPS
    env = gym.make("nao_observe_env:NaoObserve-v0", vision="analytic")
    assert isinstance(env.unwrapped, NaoObserveEnv)
    env.close()
    assert NaoObserveEnv.metadata["render_modes"] == ["rgb_array"]


def test_make_by_module_path_in_a_fresh_process() -> None:
    """``gym.make("nao_observe_env:NaoObserve-v0")`` imports the package itself."""
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'nao_observe_env' not in sys.modules\n"
        "env = gym.make('nao_observe_env:NaoObserve-v0', vision='analytic', timing='smooth')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, obs.shape, env.spec.max_episode_steps)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["NaoObserveEnv", "(8,)", str(nao_observe_env.MAX_EPISODE_STEPS)]


def _check_both(checker: Callable[[gym.Env], None], env: gym.Env) -> None:
    """Run a checker on the env as gym.make returns it, and on the unwrapped env."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped")
        checker(env)
    checker(env.unwrapped)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("obs_mode", ["vector", "dict"])
def test_gymnasium_checker(env_id: str, obs_mode: str) -> None:
    env = _make(env_id, obs_mode=obs_mode, timing="smooth", render_mode="rgb_array")
    # The env as gym.make returns it (wrappers pass every call through to the unwrapped one).
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped")
        gym_check_env(env, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_checker(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for obs_mode in ("vector", "image"):
        env = _make(env_id, obs_mode=obs_mode, timing="smooth", vision="analytic")
        _check_both(lambda e: sb3_check_env(e, warn=True), env)
        env.close()


def _rollout(env: gym.Env, seed: int, options: dict) -> tuple[list, list]:
    """A whole seeded episode with seeded random actions: observations (+ reward), infos."""
    obs, info = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    observations, infos = [obs], [info]
    term = trunc = False
    while not (term or trunc):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        observations.append(np.append(obs, reward))
        infos.append(info)
    return observations, infos


def _assert_same_episode(a: tuple[list, list], b: tuple[list, list]) -> None:
    assert len(a[0]) == len(b[0])
    for x, y in zip(a[0], b[0], strict=True):
        assert np.array_equal(x, y)
    for x, y in zip(a[1], b[1], strict=True):
        assert x.keys() == y.keys()
        for key in x:
            assert np.array_equal(x[key], y[key]), (key, x["step"], x[key], y[key])


@pytest.mark.parametrize(
    ("env_id", "vision", "violations", "speed"),
    [(env_id, "analytic", VIOLATIONS, 1.0) for env_id in ENV_IDS]
    # Rendering costs ~4 ms a step: one id, one violation (the vision code is shared), and a
    # presenter twice as fast (40-step episodes).
    + [("NaoObserveOccluded-v0", "render", ("jump_curve",), 2.0)],
)
def test_seeded_episodes_identical(
    env_id: str, vision: str, violations: tuple[str, ...], speed: float
) -> None:
    """Whole episodes with each violation: the same seed gives the same observations and
    infos, in the same env after another episode and in a new env."""
    env = _make(env_id, vision=vision, timing="smooth", speed=speed)
    other = _make(env_id, vision=vision, timing="smooth", speed=speed)
    for violation in violations:
        options = {"violation": violation}
        if not gym.spec(env_id).kwargs.get("occlusion"):
            options["occlusion"] = "random"
        a = _rollout(env, 7, options)
        _rollout(env, 8, options)
        _assert_same_episode(a, _rollout(env, 7, options))
        _assert_same_episode(a, _rollout(other, 7, options))
        infos = a[1]
        assert len(infos) == env.unwrapped.settings.schedule.n_steps
        assert any(i["occluded"] for i in infos)
        assert infos[-1]["violation"] == violation
        assert any(i["violation_active"] for i in infos) == (violation != "none")
    env.close()
    other.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("vision", ["render", "analytic"])
def test_render_and_info_keys(env_id: str, vision: str) -> None:
    env = _make(env_id, render_mode="rgb_array", timing="smooth", vision=vision)
    _, info = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    # The detection (render) or the true projection (analytic) is drawn at the centroid.
    assert info["visible"]
    raw = env.unwrapped._scene.render()
    x, y = (round(c - 0.5) for c in info["ball_px"])
    assert (frame[y, x] != raw[y, x]).any()
    assert (frame[0, 0] == raw[0, 0]).all()  # the rest of the image is the camera's
    keys = set(info)
    assert {
        "ball_uv",
        "ball_px",
        "visible",
        "occluded",
        "primitive",
        "colour",
        "violation",
        "t",
    } <= keys
    _obs, _reward, _term, _trunc, info = env.step(np.zeros(2, np.float32))
    assert set(info) == keys and info["t"] == pytest.approx(0.2)
    assert np.allclose(info["ball_uv"] * [160, 120], info["ball_px"])
    env.close()


def test_vector_observation_layout_and_reward() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth")
    obs, info = env.reset(seed=1, options={"primitive": "circle", "colour": "green"})
    assert obs.shape == (8,) and obs.dtype == np.float32
    assert np.array_equal(obs[:2], [0, 0]) and np.allclose(obs[2:4], info["ball_uv"], atol=1e-6)
    assert obs[4:6].tolist() == [0.0, 1.0]
    yaw_n, pitch_n = obs[6:]
    assert yaw_n == pytest.approx(0.0) and -1 < pitch_n < 0
    # Looking far away (head turned to the limit) costs the out-of-image penalty.
    for _ in range(15):
        obs, reward, *_, info = env.step(np.array([1.0, 0.0], np.float32))
    assert not info["visible"] and reward < -1.0 and obs[6] == pytest.approx(1.0)
    assert info["head"][0] == pytest.approx(2.08567)  # clipped at the joint limit
    env.close()


def test_rendered_and_analytic_env_agree() -> None:
    envs = [NaoObserveEnv(vision=v, timing="smooth") for v in ("render", "analytic")]
    worst = 0.0
    for colour in ("yellow", "green"):
        outs = [e.reset(seed=3, options={"primitive": "cosine", "colour": colour}) for e in envs]
        for _ in range(79):
            (ro, _ri), (ao, ai) = outs
            if ai["fully_visible"]:
                worst = max(worst, float(np.abs(ro[:4] - ao[:4]).max() * 160))
                assert np.array_equal(ro[4:], ao[4:])
            outs = [e.step(np.zeros(2, np.float32))[::4] for e in envs]
    assert worst < 1.0
    for e in envs:
        e.close()


def test_occluded_env_hides_the_ball() -> None:
    env = NaoObserveEnv(vision="render", timing="smooth")
    obs, info = env.reset(seed=0, options={"occlusion": [(3.0, 6.0)], "violation": "colour"})
    seen = []
    for _ in range(50):
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        seen.append((info["t"], bool(obs[4:6].any()), info["occluded"], info["colour"]))
    hidden = [s for s in seen if 3.6 <= s[0] <= 5.4]
    assert hidden and all(not s[1] and s[2] for s in hidden)
    assert all(s[1] for s in seen if s[0] >= 6.4 or s[0] <= 2.8)
    assert seen[0][3] != seen[-1][3]  # the colour changed while hidden
    env.close()


def test_dynamic_presenter_follows_the_plan() -> None:
    env = NaoObserveEnv(vision="analytic", presenter="dynamic", timing="smooth", noise_std=0.0)
    kin = NaoObserveEnv(vision="analytic", timing="smooth", noise_std=0.0)
    env.reset(seed=0, options={"primitive": "square"})
    kin.reset(seed=0, options={"primitive": "square"})
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        _, _, _, _, kinfo = kin.step(np.zeros(2, np.float32))
    assert np.linalg.norm(info["ball_world"] - kinfo["ball_world"]) < 0.01
    env.close()
    kin.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vision": "camera"}, "vision"),
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"presenter": "ghost"}, "presenter"),
        ({"timing": "fast"}, "timing"),
        ({"render_mode": "human"}, "render_mode"),
        ({"resolution": (160, 90)}, "resolution"),
        ({"dt": 0.0}, "dt"),
        ({"primitives": ("zigzag",)}, "primitive"),
        ({"colours": ("red",)}, "colour"),
        ({"occlusion": "often"}, "occlusion"),
        ({"violation": "teleport"}, "violation"),
        ({"max_head_speed": -1.0}, "max_head_speed"),
        ({"loops": 0}, "loops"),
        ({"violation": "colour"}, "occlusion"),
    ],
)
def test_bad_constructor_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        NaoObserveEnv(**kwargs)


def test_bad_reset_options_and_actions() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth")
    for options, match in [
        ({"speed": 2}, "unknown reset options"),
        ({"primitive": "zigzag"}, "primitive"),
        ({"colour": "red"}, "colour"),
        ({"violation": "teleport"}, "violation"),
        ({"occlusion": "often"}, "occlusion"),
        ({"violation": "colour"}, "occlusion"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0, options=options)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    for bad in (np.array([np.nan, 0.0]), np.array([0.0, np.inf])):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    env.close()
    assert not env._scene.client.connected
    env.close()  # idempotent


def test_episode_length_and_truncation() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth")
    env.reset(seed=0)
    steps, trunc = 0, False
    while not trunc:
        *_, trunc, _ = env.step(np.zeros(2, np.float32))
        steps += 1
    assert steps == 79
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    env.close()


def _make_analytic() -> gym.Env:
    return gym.make("NaoObserve-v0", vision="analytic", timing="smooth")


def test_subproc_vec_env_two_workers() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([_make_analytic, _make_analytic], start_method="fork")
    vec.seed(0)
    obs = vec.reset()
    assert obs.shape == (2, 8)
    for _ in range(5):
        obs, rewards, _dones, infos = vec.step(np.zeros((2, 2), np.float32))
    assert rewards.shape == (2,) and "ball_uv" in infos[0]
    vec.close()


def _make_rendered() -> gym.Env:
    return gym.make("NaoObserveOccluded-v0")


@pytest.mark.slow
def test_subproc_vec_env_spawn_rendered() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([_make_rendered, _make_rendered], start_method="spawn")
    vec.reset()
    for _ in range(20):
        vec.step(np.zeros((2, 2), np.float32))
    vec.close()


# -- violations happen out of sight --------------------------------------------------------
@pytest.fixture(scope="module")
def analytic_envs() -> Iterator[dict[str, NaoObserveEnv]]:
    envs = {t: NaoObserveEnv(vision="analytic", timing=t, occlusion="random") for t in TIMINGS}
    yield envs
    for env in envs.values():
        env.close()


def _run_to_violation(env: NaoObserveEnv, seed: int, options: dict) -> dict[int, tuple]:
    """Zero-action rollout up to one step after the violation: step -> (obs, info)."""
    obs, info = env.reset(seed=seed, options=options)
    plan = env._plan
    assert plan is not None
    last = plan.violation_step + 1 if plan.violation_step >= 0 else plan.n_steps - 1
    rows = {0: (obs, info)}
    for k in range(1, last + 1):
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        rows[k] = (obs, info)
    return rows


def _assert_hidden_around_violation(env: NaoObserveEnv, rows: dict[int, tuple]) -> None:
    plan = env._plan
    assert plan is not None
    n = len(env.colours)
    covered = np.zeros(plan.n_steps, bool)  # steps with the screen fully in (not sliding)
    for w in plan.windows:
        t = plan.times
        covered |= (t >= w.start_s + w.slide_s - 1e-9) & (t <= w.end_s - w.slide_s + 1e-9)
    for k, (obs, info) in rows.items():
        if covered[k]:
            assert not obs[2 * n : 3 * n].any(), (k, info["t"], obs)
            assert info["occluded"] and not info["visible"], (k, info["t"])
    v = plan.violation_step
    if plan.violation != "none":
        assert covered[v - 1] and covered[v]
        for k in (v - 1, v):
            obs, info = rows[k]
            assert not obs[2 * n : 3 * n].any() and not obs[: 2 * n].any()
            assert info["occluded"]
        assert rows[v][1]["violation_active"] and not rows[v - 1][1]["violation_active"]


@pytest.mark.parametrize("timing", TIMINGS)
@pytest.mark.parametrize("primitive", ["cosine", "square", "circle"])
@pytest.mark.parametrize("violation", VIOLATIONS)
def test_violations_are_hidden_analytic(
    analytic_envs: dict[str, NaoObserveEnv], timing: str, primitive: str, violation: str
) -> None:
    env = analytic_envs[timing]
    for seed in (1, 2):
        options = {"primitive": primitive, "violation": violation}
        _assert_hidden_around_violation(env, _run_to_violation(env, seed, options))


def test_jump_curve_is_hidden_rendered() -> None:
    """The review's case: smooth cosine, seed 2, random window (was visible from 11.4 s)."""
    env = NaoObserveEnv(vision="render", timing="smooth", occlusion="random")
    rows = _run_to_violation(env, 2, {"primitive": "cosine", "violation": "jump_curve"})
    _assert_hidden_around_violation(env, rows)
    env.close()


@pytest.mark.parametrize(
    ("occlusion", "match"),
    [
        ([(20.0, 25.0)], "does not fit the episode"),  # outside a 16 s episode
        ([(1.0, 1.5)], "two consecutive fully hidden steps"),  # too short to hide it
        ([(1.0, 12.0)], "use a shorter window"),  # too long: the ball sweeps out
        (np.array([[20.0, 25.0]]), "does not fit the episode"),
    ],
)
def test_occlusion_windows_that_cannot_hide_a_violation(occlusion: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        NaoObserveEnv(vision="analytic", timing="smooth", occlusion=occlusion, violation="colour")
    env = NaoObserveEnv(vision="analytic", timing="smooth")
    with pytest.raises(ValueError, match=rf"reset options.*{match}"):
        env.reset(
            seed=0, options={"occlusion": occlusion, "violation": "colour", "primitive": "cosine"}
        )
    env.close()


def test_window_fitting_the_real_duration_is_accepted() -> None:
    # 16 s smooth episode: a window up to its end is fine, one past it is not; a paper
    # episode (80 s) accepts what the 16 s one rejects.
    NaoObserveEnv(vision="analytic", timing="smooth", occlusion=[(13.0, 16.0)]).close()
    with pytest.raises(ValueError, match="16 s"):
        NaoObserveEnv(vision="analytic", timing="smooth", occlusion=[(14.0, 17.0)])
    NaoObserveEnv(vision="analytic", timing="paper", occlusion=[(14.0, 17.0)]).close()


def test_closed_env_raises_and_dropped_env_disconnects() -> None:
    import gc

    import pybullet as p

    env = NaoObserveEnv(vision="analytic", timing="smooth", render_mode="rgb_array")
    env.reset(seed=0)
    env.close()
    for call in (lambda: env.reset(seed=0), lambda: env.step(np.zeros(2)), env.render):
        with pytest.raises(RuntimeError, match="closed"):
            call()
    dropped = NaoObserveEnv(vision="analytic")
    cid = dropped._scene.client.id
    del dropped
    gc.collect()
    assert not p.isConnected(physicsClientId=cid)


def test_registered_cap_does_not_cut_longer_episodes() -> None:
    env = gym.make("NaoObserve-v0", vision="analytic", timing="smooth", loops=6, dt=0.1)
    env.reset(seed=0)
    steps, trunc = 0, False
    while not trunc:
        *_, trunc, _ = env.step(np.zeros(2, np.float32))
        steps += 1
    assert steps == 6 * 160 - 1  # the env's own end, not the registered cap
    env.close()
    paper = NaoObserveEnv(vision="analytic", loops=2, speed=0.5)
    assert paper._times.size - 1 == 1599 < nao_observe_env.MAX_EPISODE_STEPS
    paper.close()


def test_none_means_the_default() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth", occlusion="random", violation=None)
    assert env.violation == "none"
    _, info = env.reset(seed=0, options={"occlusion": None, "violation": None, "colour": None})
    assert env._plan.windows and info["violation"] == "none"  # the constructor's occlusion
    env.reset(seed=0, options={"occlusion": "none"})
    assert env._plan.windows == ()
    env.close()
    assert NaoObserveEnv(vision="analytic", occlusion=None).occlusion == "none"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 100.0}, "dt=100.0 leaves no step after the first"),
        ({"dt": 100.0, "timing": "smooth"}, "dt=100.0"),
        # a tiny dt or speed would plan billions of steps up front (tens of GB): refused
        ({"dt": 1e-9}, r"give 8e\+10 steps an episode .* over the 1,000,000"),
        ({"speed": 5e-324}, "give inf steps an episode"),
        ({"loops": 10**6}, "use a larger dt or speed, or fewer loops"),
        ({"colours": ("green",), "violation": "colour", "occlusion": "random"}, "2 colours"),
        ({"layout": "x"}, "layout must be a SceneLayout"),
        ({"occlusion": np.array([[1.0, 30.0]]), "timing": "smooth"}, "does not fit"),
        ({"violation": "jump_off", "occlusion": np.zeros((0, 2))}, "needs occlusion"),
    ],
)
def test_constructor_errors_surface_in_the_constructor(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match) as err:
        NaoObserveEnv(vision="analytic", **kwargs)
    assert "reset options" not in str(err.value)


def test_array_occlusion_is_accepted() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth", occlusion=np.array([[3.0, 6.0]]))
    env.reset(seed=0)
    assert [(w.start_s, w.end_s) for w in env._plan.windows] == [(3.0, 6.0)]
    env.close()


def test_metadata_time_grid_and_physics_step() -> None:
    env = NaoObserveEnv(vision="analytic", dt=0.1, presenter="dynamic", timing="smooth")
    assert env.metadata["render_fps"] == pytest.approx(10.0)
    assert NaoObserveEnv.metadata["render_fps"] == 5  # the class dict is not mutated
    # Simulated time per env step is dt, also where dt is no multiple of 1/240 s (0.21 s).
    assert env._substeps * env._scene.client.time_step == pytest.approx(0.1)
    env.close()
    odd = NaoObserveEnv(vision="analytic", dt=0.21, presenter="dynamic", timing="smooth")
    assert odd._substeps == 51 and odd._substeps * odd._scene.client.time_step == pytest.approx(
        0.21
    )
    odd.close()
    paper = NaoObserveEnv(vision="analytic")
    paper.reset(seed=0)
    for _ in range(399):
        *_, info = paper.step(np.zeros(2, np.float32))
    assert info["t"] == 79.8 and info["step"] == 399  # on the grid, not 79.80000000000001
    paper.close()

"""The tracking benchmark's statistics (IQM, stratified bootstrap), its training plan, and the
long id's occlusion windows."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from benchmarks.common.rl_stats import iqm, iqm_ci
from benchmarks.tracking_train import DEFAULT_POLICIES, Run, plan
from nao_observe_env.geometry.episode import LONG_WINDOW_S, loop_windows, parse_occlusion
from nao_observe_env.policies.tracking import (
    FRAME_STACKS,
    LEARNED,
    LONG_ENV_ID,
    TRACKING_IDS,
    policy_name,
    train_flags,
)


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm(np.arange(1, 10)) == pytest.approx(5.0)  # 2 cut from each end of 9: 3..7
    assert iqm([[1.0, 100.0, 2.0, 3.0]]) == pytest.approx(2.5)  # the outlier is cut
    assert iqm([1.0, np.nan, 3.0, 2.0, 4.0]) == pytest.approx(2.5)  # non-finite left out
    assert np.isnan(iqm([np.nan]))


def test_the_stratified_bootstrap_resamples_seeds_per_episode() -> None:
    # one episode, two seeds scoring 0 and 1: each resample holds one of them
    point, (lo, hi) = iqm_ci(np.array([[0.0], [1.0]]))
    assert point == 0.5 and (lo, hi) == (0.0, 1.0)
    # one seed: no seed-to-seed variation, an interval of zero width
    row = np.array([[1.0, 2.0, 3.0, 10.0]])
    assert iqm_ci(row) == (iqm(row), (iqm(row), iqm(row)))
    # seeds that agree episode by episode: zero width however the episodes differ
    same = np.tile(np.arange(10.0), (3, 1))
    assert iqm_ci(same)[1] == (iqm(same), iqm(same))
    scores = np.random.default_rng(0).normal(size=(3, 20)) + np.array([[0.0], [1.0], [2.0]])
    point, (lo, hi) = iqm_ci(scores)
    assert lo < point < hi and iqm_ci(scores) == iqm_ci(scores)  # deterministic
    with pytest.raises(ValueError, match="seeds, episodes"):
        iqm_ci(np.arange(3.0))


def test_the_report_gives_an_interval_only_where_there_are_seeds_to_resample() -> None:
    from benchmarks.tracking import _ci

    one = {"iqm": {"hidden_deg": 4.951}, "ci95": {"hidden_deg": [4.951, 4.951]}, "seeds": [{}]}
    assert _ci(one, "hidden_deg", 2) == "4.95"
    three = {**one, "ci95": {"hidden_deg": [4.5, 5.25]}, "seeds": [{}, {}, {}]}
    assert _ci(three, "hidden_deg", 2) == "4.95 [4.50, 5.25]"


def test_a_run_without_a_recorded_forward_model_is_said_to_run_with_the_default() -> None:
    from benchmarks.tracking import _setting

    runs = [{"record": {}}, {"record": {"forward_model_file": "forward_tracking.pt"}}]
    models = _setting("NaoObserveTracking-v0", {"ppo_forward": runs, "ppo_stack": runs})
    assert models["forward_models"] == {
        "ppo_forward": [
            "forward_tracking.pt",
            "forward_tracking.pt (the default: the record names none)",
        ]
    }
    # the memory baselines' sizes, from their records
    stack = [{"record": {"frame_stack": 8}}, {"record": {"frame_stack": 16}}]
    lstm = [{"record": {"hyperparams": {"batch_size": 256}}}, {"record": {}}]
    memory = _setting(LONG_ENV_ID, {"ppo_stack": stack, "recurrent_ppo": lstm})["memory"]
    assert memory == {"ppo_stack": {"frame_stack": [8, 16]}, "recurrent_ppo": {"batch_size": [256]}}


def test_the_training_plan_goes_seed_by_seed_and_names_real_variants(tmp_path) -> None:
    runs = plan(tmp_path, ["a", "b"], ["ppo_forward", "recurrent_ppo"], [0, 1])
    assert [(r.seed, r.env_id, r.name) for r in runs[:3]] == [
        (0, "a", "ppo_forward"),
        (0, "a", "recurrent_ppo"),
        (0, "b", "ppo_forward"),
    ]
    for env_id, name in itertools.product(TRACKING_IDS, LEARNED):
        flags = train_flags(name, env_id)
        algo = flags[flags.index("--algo") + 1]
        stack = int(flags[flags.index("--frame-stack") + 1]) if "--frame-stack" in flags else None
        assert policy_name(algo, "--forward-model" in flags, stack) == name
        assert stack == (FRAME_STACKS[env_id] if name == "ppo_stack" else None)
    with pytest.raises(ValueError, match="env_id"):
        train_flags("ppo_stack", "NaoObserve-v0")
    assert set(DEFAULT_POLICIES) <= set(LEARNED)
    run = Run(tmp_path, LONG_ENV_ID, "ppo_stack", 2)
    assert not run.done(100) and "--resume" not in run.command(100)
    words = run.command(100)  # the long id's own K
    assert words[words.index("--frame-stack") + 1] == str(FRAME_STACKS[LONG_ENV_ID])
    (run.folder / "checkpoints").mkdir(parents=True)
    (run.folder / "checkpoints" / "checkpoint_25000_steps.zip").write_bytes(b"")
    assert "--resume" in run.command(100)
    (run.folder / "run.json").write_text('{"timesteps": 100}')
    assert run.done(100) and not run.done(200)


def test_long_windows_last_two_to_four_seconds_once_a_loop() -> None:
    rng = np.random.default_rng(0)
    windows = loop_windows(21.6, 5.4, rng, length_s=LONG_WINDOW_S)
    assert len(windows) == 4
    for i, w in enumerate(windows):
        assert 2.0 <= w.end_s - w.start_s <= 4.0
        assert i * 5.4 + 0.54 - 1e-9 <= w.start_s and w.end_s <= (i + 1) * 5.4
    drawn = parse_occlusion("per_loop_long", 21.6, np.random.default_rng(0), loop_s=5.4)
    assert drawn == windows
    with pytest.raises(ValueError, match="needs the loop duration"):
        parse_occlusion("per_loop_long", 21.6, rng)

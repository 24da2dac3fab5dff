"""What a newcomer meets first: threads, progress lines, defaults that agree with the
reports, Gymnasium and SB3 conventions, and errors that name the cause."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import torch

from hpcommon.progress import LogProgress, progress_bar
from hprnnpb import HPRNNPB, HPConfig, fit, generate, recognize

from .conftest import toy_sequences

SMALL = HPConfig(n_dorsal=6, n_ventral=6)


def test_the_modes_run_small_networks_on_one_thread_and_restore_the_callers() -> None:
    seqs, labels = toy_sequences()
    torch.set_num_threads(2)
    seen: list[int] = []
    model = HPRNNPB(SMALL, seed=0)
    fit(
        model,
        seqs,
        labels,
        epochs=3,
        progress=False,
        callback=lambda e, l: seen.append(torch.get_num_threads()),
    )
    assert seen == [1, 1, 1] and torch.get_num_threads() == 2
    recognize(model, seqs[0], iterations=2)
    generate(model, recognize(model, seqs[0], iterations=2), seqs[0][:1], 3)
    assert torch.get_num_threads() == 2
    seen.clear()
    fit(
        model,
        seqs,
        labels,
        epochs=2,
        progress=False,
        threads=2,
        callback=lambda e, l: seen.append(torch.get_num_threads()),
    )
    assert seen == [2, 2]
    torch.set_num_threads(1)


def test_progress_off_a_terminal_is_one_line_per_interval() -> None:
    out = io.StringIO()
    bar = LogProgress(range(4), desc="fit[adam]", unit="epochs", interval=0.0, stream=out)
    for i in bar:
        bar.set_postfix(C=f"{1 / (i + 1):.2g}")
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("fit[adam]: 1/4 epochs (25%)")
    assert lines[-1].startswith("fit[adam]: 4/4 epochs (100%)") and "C=0.25" in lines[-1]
    assert len(lines) == 4  # no repeated last line
    quiet = io.StringIO()
    for _ in LogProgress(range(3), interval=3600.0, stream=quiet):
        pass
    assert quiet.getvalue() == ""  # nothing before the first interval has passed
    assert progress_bar(range(2), enabled=False).disable  # silenced: tqdm, disabled


def test_train_ends_with_the_pb_summary(tmp_path: Path, capsys, toy_dataset) -> None:
    from hprnnpb.cli.main import main, pb_summary

    data = tmp_path / "d.npz"
    toy_dataset.save(data)
    args = ["train", str(data), "--out", str(tmp_path / "m.pt"), "--epochs", "30", "--quiet"]
    assert main([*args, "--n-dorsal", "4", "--n-ventral", "4", "--restarts", "1"]) == 0
    out = capsys.readouterr().out
    assert "PB separation scores" in out and "on PB^d" in out
    assert "labels do not read" in pb_summary(np.zeros((2, 2)), ["a", "b"], 1)


def test_recognize_defaults_to_the_reproductions_method() -> None:
    from hprnnpb.cli.main import build_parser

    args = build_parser().parse_args(["recognize", "m.pt", "d.npz"])
    assert args.method == "adam"


def test_pretrain_help_shows_the_recipes_values(capsys) -> None:
    from nao_observe_env.cli.main import main

    assert main(["pretrain", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--epochs INT maximum number of epochs (full-batch updates) (default: 3000" in text
    assert "``" not in text


def test_render_without_a_render_mode_warns_and_actions_have_one_shape() -> None:
    from nao_observe_env.envs.env import NaoObserveEnv

    env = NaoObserveEnv(vision="analytic")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None
    for bad in (np.zeros((2, 1)), np.zeros((1, 2)), np.zeros(3)):
        with pytest.raises(ValueError, match=r"shape \(2,\)"):
            env.step(bad)
    env.step(np.zeros(2))
    env.close()


def test_occlusion_windows_say_the_form_they_want() -> None:
    from nao_observe_env.envs.env import NaoObserveEnv

    env = NaoObserveEnv(vision="analytic")
    with pytest.raises(ValueError, match=r"list of \(start_s, end_s\) windows.*\[\(30, 33\)\]"):
        env.reset(options={"occlusion": (30, 33)})
    env.close()


def test_the_wrapper_names_the_fields_that_differ() -> None:
    import gymnasium as gym

    import nao_observe_env  # noqa: F401
    from nao_observe_env.wrappers import ForwardModelObservation

    with pytest.raises(ValueError, match=r"forward_paper\.pt: speed: checkpoint 1\.0, env 2\.0"):
        ForwardModelObservation(gym.make("NaoObserve-v0", speed=2.0))
    with pytest.raises(ValueError, match=r"forward_family_paper\.pt: speed"):
        ForwardModelObservation(gym.make("NaoObserve-v0", speed=2.0))
    # a movement no paper-data model was trained on: the family model serves it
    env = ForwardModelObservation(gym.make("NaoObserve-v0", primitives=("circle",)))
    assert env.model_metadata["data"]["family"]["name"] == "mixed"
    env.close()


def test_tracking_envs_default_to_the_policies_vision_and_zips_load_by_path(tmp_path) -> None:
    from nao_observe_env.policies.tracking import (
        load_policy,
        make_tracking_env,
        policy_path,
    )

    env = make_tracking_env("ppo")
    assert env.unwrapped.vision == "analytic"
    env.close()
    zip_path = policy_path("ppo")
    policy = load_policy(zip_path)  # a path: a user's own run loads the same way
    assert type(policy).__name__ == "PPO"
    assert type(load_policy(str(zip_path))).__name__ == "PPO"
    with pytest.raises(ValueError, match="no such policy file"):
        load_policy(tmp_path / "missing.zip")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not an SB3 policy zip"):
        load_policy(junk)


def test_ship_refuses_an_installed_package(tmp_path, monkeypatch) -> None:
    from nao_observe_env.training import train_tracker

    train_tracker.check_ship_target()  # this checkout: fine
    fake = tmp_path / "site-packages" / "nao_observe_env" / "models"
    fake.mkdir(parents=True)
    monkeypatch.setattr(train_tracker, "MODELS_DIR", fake)
    with pytest.raises(ValueError, match="only a source checkout may change"):
        train_tracker.check_ship_target()

"""Recording the paper's data set from the simulator, and the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hprnnpb.data.dataset import SequenceDataset
from nao_observe_env.cli.main import main
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.analytic import observe_trajectory
from nao_observe_env.geometry.camera import Intrinsics, project
from nao_observe_env.geometry.episode import plan_episode
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT
from nao_observe_env.geometry.primitives import sample_path
from nao_observe_env.training.record import record_dataset, record_episode


def test_record_layout_matches_the_model() -> None:
    data = record_dataset(
        ("cosine", "square"),
        ("yellow", "green"),
        per_class=1,
        timing="smooth",
        vision="render",
        progress=False,
    )
    assert data.labels == ("cosine,yellow", "cosine,green", "square,yellow", "square,green")
    assert data.features == ("yellow", "green") and data.dt == 0.2
    assert data.lengths.tolist() == [80] * 4
    for seq, label in zip(data.sequences, data.labels, strict=True):
        layer = 0 if label.endswith("yellow") else 1
        assert seq.dtype == np.float32
        assert (seq[:, 2 * (1 - layer) : 2 * (1 - layer) + 2] == 0).all()
        assert (seq[:, 2 * layer : 2 * layer + 2] > 0.1).all()


def test_record_is_seeded_and_matches_analytic_vision() -> None:
    kw = {
        "per_class": 1,
        "timing": "smooth",
        "progress": False,
        "primitives": ("circle",),
        "colours": ("green",),
    }
    a = record_dataset(vision="render", seed=4, **kw)
    b = record_dataset(vision="render", seed=4, **kw)
    c = record_dataset(vision="analytic", seed=4, **kw)
    assert np.array_equal(a.sequences[0], b.sequences[0])
    assert np.abs(a.sequences[0] - c.sequences[0]).max() * 160 < 1.0


def test_env_ball_path_matches_the_analytic_path() -> None:
    plan = plan_episode(
        "square",
        0,
        n_colours=2,
        rng=np.random.default_rng(0),
        layout=DEFAULT_LAYOUT,
        timing="paper",
        noise_std=0.0,
    )
    target = DEFAULT_LAYOUT.presenter_to_world(sample_path("square", timing="paper"))
    assert np.abs(plan.ball - target).max() < 5e-4
    intr = Intrinsics.for_resolution((160, 120))
    px, _ = project(plan.ball, DEFAULT_LAYOUT.observer_camera_pose(), intr)
    uv, in_view = observe_trajectory("square", noise_std=0.0)
    assert in_view.all()
    assert np.abs(px / [160, 120] - uv).max() * 160 < 0.2  # IK error < 0.5 mm


@pytest.mark.parametrize(
    ("vision", "primitive", "colour"),
    [("render", "square", "green"), ("analytic", "cosine", "yellow")],
)
def test_recorded_observations_match_the_analytic_projection(
    vision: str, primitive: str, colour: str
) -> None:
    """A noise-free recording is the analytic projection of the same curve (within 1 px)."""
    env = NaoObserveEnv(vision=vision, timing="smooth", noise_std=0.0)
    seq = record_episode(env, primitive, colour, seed=0)
    env.close()
    uv, in_view = observe_trajectory(primitive, timing="smooth", noise_std=0.0)
    layer = env.colours.index(colour)
    assert seq.shape == (80, 4) and in_view.all()
    err_px = np.abs(seq[:, 2 * layer : 2 * layer + 2] - uv) * [160, 120]
    assert err_px.max() < 1.0, err_px.max()
    assert not seq[:, 2 * (1 - layer) : 2 * (1 - layer) + 2].any()


def test_cli_record_writes_a_loadable_file(tmp_path: Path) -> None:
    out = tmp_path / "sim.npz"
    status = main(
        [
            "record",
            "--out",
            str(out),
            "--per-class",
            "2",
            "--primitives",
            "circle",
            "--colours",
            "yellow",
            "--timing",
            "smooth",
            "--vision",
            "analytic",
            "--quiet",
            "--seed",
            "1",
        ]
    )
    assert status == 0
    data = SequenceDataset.load(out)
    assert data.labels == ("circle,yellow", "circle,yellow") and data.lengths.tolist() == [80, 80]
    assert not np.array_equal(*data.sequences)  # different presenter noise per recording


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--primitives", "zigzag"], "primitive"),
        (["--colours", "red"], "colour"),
        (["--per-class", "0"], "--per-class"),
        (["--dt", "-1"], "dt"),
    ],
)
def test_cli_bad_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], match: str
) -> None:
    status = main(["record", "--out", str(tmp_path / "x.npz"), "--quiet", *argv])
    assert status == 2 and match in capsys.readouterr().err


def test_cli_checks_the_output_name_before_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import nao_observe_env.training.record

    def no_recording(**_: object) -> None:
        raise AssertionError("recorded before checking --out")

    monkeypatch.setattr(nao_observe_env.training.record, "record_dataset", no_recording)
    status = main(["record", "--out", str(tmp_path / "data.csv"), "--quiet"])
    assert status == 2 and "--out must end in .npz" in capsys.readouterr().err


def test_record_dataset_applies_further_env_keywords() -> None:
    """Speed (and any other env keyword) reaches the recording env: twice the speed, half
    the steps of a loop."""
    slow = record_dataset(per_class=1, timing="smooth", vision="analytic", progress=False)
    fast = record_dataset(
        per_class=1, timing="smooth", vision="analytic", progress=False, env_kwargs={"speed": 2.0}
    )
    assert slow.lengths.tolist() == [80] * 4 and fast.lengths.tolist() == [40] * 4

"""The benchmarks run end to end and write their reports (small, fast variants)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import reproduce_paper, speed
from hprnnpb import paper

CELLS = {"cosine,yellow", "cosine,green", "square,yellow", "square,green"}


def _check_run(R: dict) -> None:
    for prop in ("colour", "movement"):
        assert R["pb_separation"][prop]["unit"] in ("pb_d", "pb_v")
        assert R["pb_separation"][prop]["score"] >= 0
    assert 0.0 <= R["recognition_accuracy"] <= 1.0
    assert set(R["prediction_error"]) == CELLS
    assert all(len(v) == 4 for v in R["prediction_error"].values())
    assert len(R["generalisation"]["circles"]) == 4
    assert R["coarse_sampling"]["steps"] == 40
    assert set(R["goals"]) >= {"recognition_accuracy_1", "prediction_cells_within_paper_max"}


def test_reproduce_paper_quick_writes_the_report(tmp_path: Path) -> None:
    assert (
        reproduce_paper.main(["--quick", "--epochs", "200", "--quiet", "--out", str(tmp_path)]) == 0
    )
    payload = json.loads((tmp_path / "reproduce_paper.json").read_text())
    assert set(payload["runs"]) == {"adam"} and payload["meta"]["train_steps"] == 80
    assert payload["meta"]["recorded_steps"] == 400 and payload["meta"]["mode"] == "quick"
    _check_run(payload["runs"]["adam"])
    md = (tmp_path / "reproduce_paper.md").read_text()
    for png in ("adam_pb", "adam_recognition", "adam_prediction", "adam_loss"):
        assert (tmp_path / f"reproduce_paper_{png}.png").stat().st_size > 1000
        assert f"reproduce_paper_{png}.png" in md


def test_reproduce_paper_from_the_simulator(tmp_path: Path) -> None:
    """--source sim records in the PyBullet scene (analytic vision here, for speed)."""
    args = ["--quick", "--source", "sim", "--sim-vision", "analytic", "--per-class", "1"]
    args += ["--epochs", "50", "--quiet", "--out", str(tmp_path)]
    assert reproduce_paper.main(args) == 0
    payload = json.loads((tmp_path / "reproduce_paper.json").read_text())
    assert payload["meta"]["source"] == "sim" and payload["meta"]["train_sequences"] == 4
    assert payload["meta"]["recorded_steps"] == 400
    _check_run(payload["runs"]["adam"])
    _check_run(payload["analytic_comparison"]["adam"])
    assert "Simulated robot vs analytic" in (tmp_path / "reproduce_paper.md").read_text()


@pytest.mark.slow
def test_reproduce_paper_quick_meets_the_goals(tmp_path: Path) -> None:
    """The full quick run (3000 Adam epochs): every goal of the issue is met."""
    reproduce_paper.main(["--quick", "--quiet", "--out", str(tmp_path)])
    R = json.loads((tmp_path / "reproduce_paper.json").read_text())["runs"]["adam"]
    assert all(R["goals"].values()), R["goals"]
    worst = max(max(v) for v in R["prediction_error"].values())
    assert worst <= paper.PREDICTION_ERROR_MAX


def test_full_mode_adds_the_paper_run_and_the_seed_sweep(tmp_path: Path) -> None:
    args = ["--epochs", "30", "--paper-seconds", "0.5", "--seeds", "3", "--per-class", "1"]
    assert reproduce_paper.main([*args, "--quiet", "--out", str(tmp_path)]) == 0
    payload = json.loads((tmp_path / "reproduce_paper.json").read_text())
    assert set(payload["runs"]) == {"adam", "paper"} and payload["meta"]["mode"] == "full"
    _check_run(payload["runs"]["paper"])
    assert payload["runs"]["paper"]["training"]["stopped_early"]  # time cap
    assert [r["seed"] for r in payload["seed_sweep"]] == [0, 1, 2]
    main_run = payload["runs"]["adam"]  # seed 2 is the main run's, reused
    assert payload["seed_sweep"][2]["recognition_accuracy"] == main_run["recognition_accuracy"]
    summary = payload["seed_sweep_summary"]
    assert summary["seeds"] == 3 and 0 <= summary["all_goals_met"] <= 3
    assert "Robustness over model seeds" in (tmp_path / "reproduce_paper.md").read_text()


def test_speed_writes_its_json(tmp_path: Path) -> None:
    args = ["--out", str(tmp_path), "--repeats", "2", "--no-env", "--naive-iterations", "3"]
    assert speed.main(args) == 0
    data = json.loads((tmp_path / "speed.json").read_text())
    epoch = data["train_epoch_ms"]
    assert epoch["ratio"] == pytest.approx(epoch["fast"] / epoch["reference"])
    assert data["recognition_s"] == data["recognition"]["fast"] > 0 and "goals" in data
    assert (tmp_path / "speed_times.png").exists()


def test_novel_shapes_vary_the_restarts_with_the_seed(monkeypatch: pytest.MonkeyPatch) -> None:
    # every restart after the first draws from FitConfig.seed: a sweep over model seeds that
    # left it at its default would train the same restarts for every seed
    from benchmarks.paper import novel as paper_novel

    seen = []

    def fit(*args, **kwargs):
        seen.append(kwargs.get("seed"))
        return real_fit(*args, **kwargs)

    real_fit = paper_novel.fit
    monkeypatch.setattr(paper_novel, "fit", fit)
    out = paper_novel.novel_shapes((0, 1), epochs=6, restarts=2, restart_epochs=3)
    assert seen == [0, 1]
    assert [r["seed"] for r in out["seeds"]] == [0, 1]
    assert out["seeds"][0]["train_median"] != out["seeds"][1]["train_median"]
    assert set(out["goal"]) == {"median_le", "worst_le", "met"}

"""Metrics against hand-computed values, and the hprnnpb command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hprnnpb import SequenceDataset, load
from hprnnpb.cli.main import main
from hprnnpb.evaluation.metrics import (
    conditional_separation,
    nearest_centroid,
    pb_separation,
    per_unit_mse,
    separation_score,
)


def test_per_unit_mse() -> None:
    got = per_unit_mse(np.array([[1.0, 0.0], [3.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 1.0]]))
    np.testing.assert_allclose(got, [(1 + 4) / 2, (0 + 1) / 2])
    with pytest.raises(ValueError, match="shapes differ"):
        per_unit_mse(np.zeros((2, 2)), np.zeros((2, 3)))


def test_separation_score_literal() -> None:
    # A: 0, 2 (mean 1, std 1); B: 5, 5 (mean 5, std 0) -> |1 - 5| / 1 = 4
    assert separation_score(np.array([0.0, 2.0, 5.0, 5.0]), ["a", "a", "b", "b"]) == 4.0
    with pytest.raises(ValueError, match="exactly two groups"):
        separation_score(np.zeros(3), ["a", "b", "c"])


def test_pb_separation_picks_the_unit_per_property() -> None:
    labels = ["cos,y", "cos,g", "sq,y", "sq,g"] * 2
    colour = np.array([1.0 if lab.endswith("y") else -1.0 for lab in labels])
    movement = np.array([1.0 if lab.startswith("sq") else -1.0 for lab in labels])
    values = np.stack([colour + 0.01 * np.arange(8), movement - 0.01 * np.arange(8)], 1)
    sep = pb_separation(values, labels)
    assert sep["colour"]["unit"] == "pb_d" and sep["movement"]["unit"] == "pb_v"
    assert sep["colour"]["score"] > 10 and sep["colour"]["scores"]["pb_v"] < 1


def test_conditional_separation_sees_an_entangled_code() -> None:
    """Movement ordered alike within each colour, but shifted by colour along the same unit."""
    labels = ["cos,y", "cos,y", "cos,g", "cos,g", "sq,y", "sq,y", "sq,g", "sq,g"]
    pb_d = np.array([-1.28, -1.29, -0.24, -0.25, -1.44, -1.45, -0.68, -0.67])
    pb_v = np.array([0.60, 0.59, -1.17, -1.18, 0.53, 0.54, -1.07, -1.08])
    values = np.stack([pb_d, pb_v], 1)
    assert pb_separation(values, labels)["movement"]["score"] < 1
    within = conditional_separation(values, labels)
    # within yellow: |-1.285 - -1.445| / 0.005 = 32; within green: |-0.245 - -0.675| / 0.005 = 86
    assert within["movement"]["unit"] == "pb_d"
    assert within["movement"]["score"] == pytest.approx(32.0)
    assert within["movement"]["scores"]["pb_v"] == 0.0  # cos > sq for yellow, < for green
    assert within["colour"]["unit"] == "pb_v"


def test_nearest_centroid() -> None:
    train = np.array([[0.0, 0.0], [0.2, 0.0], [5.0, 5.0]])
    assert nearest_centroid(train, ["a", "a", "b"], np.array([[4.0, 4.0], [0.0, 1.0]])) == [
        "b",
        "a",
    ]


def test_cli_train_recognize_predict(
    tmp_path: Path, capsys: pytest.CaptureFixture, toy_dataset: SequenceDataset
) -> None:
    data = toy_dataset.save(tmp_path / "toy.npz")
    ckpt = tmp_path / "m.pt"
    assert (
        main(
            [
                "train",
                str(data),
                "--out",
                str(ckpt),
                "--epochs",
                "60",
                "--n-dorsal",
                "6",
                "--n-ventral",
                "6",
                "--quiet",
            ]
        )
        == 0
    )
    model, result = load(ckpt)
    assert model.config.n_dorsal == 6 and result.epochs == 60 and len(result.pb) == 8
    out_json = tmp_path / "pb.json"
    assert (
        main(["recognize", str(ckpt), str(data), "--iterations", "20", "--out", str(out_json)]) == 0
    )
    rows = json.loads(out_json.read_text())["sequences"]
    assert len(rows) == 8 and {"label", "pb", "nearest_class"} <= set(rows[0])
    out_npz = tmp_path / "pred.npz"
    assert main(["predict", str(ckpt), str(data), "--iterations", "5", "--out", str(out_npz)]) == 0
    pred = SequenceDataset.load(out_npz)
    assert pred.lengths.tolist() == [11] * 8
    assert "per-unit MSE" in capsys.readouterr().out


def _train_toy(tmp_path: Path, dataset: SequenceDataset, n_ventral: int = 4) -> tuple[Path, Path]:
    """The toy dataset saved and a 3-epoch model trained on it with the CLI."""
    data = dataset.save(tmp_path / "toy.npz")
    ckpt = tmp_path / "m.pt"
    args = ["train", str(data), "--out", str(ckpt), "--epochs", "3", "--n-dorsal", "4"]
    assert main([*args, "--n-ventral", str(n_ventral), "--quiet", "--target-loss", "0"]) == 0
    return data, ckpt


def test_cli_checks_prefix_before_working(
    tmp_path: Path, capsys: pytest.CaptureFixture, toy_dataset: SequenceDataset
) -> None:
    data, ckpt = _train_toy(tmp_path, toy_dataset)
    for prefix, extra in (("12", []), ("11", ["--out", str(tmp_path / "p.npz")])):
        assert main(["predict", str(ckpt), str(data), "--prefix", prefix, *extra]) == 2
        assert "--prefix must be in" in capsys.readouterr().err
    assert not (tmp_path / "p.npz").exists()
    assert main(["recognize", str(ckpt), str(data), "--out", str(tmp_path), "--quiet"]) == 2
    assert "error" in capsys.readouterr().err


def test_cli_reports_bad_files(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    assert main(["train", str(bad), "--out", str(tmp_path / "m.pt")]) == 2
    assert "not an .npz dataset" in capsys.readouterr().err
    assert main(["recognize", str(bad), str(bad)]) == 2
    assert "hprnnpb recognize: error" in capsys.readouterr().err


def test_cli_info_says_how_a_checkpoint_was_made(
    tmp_path: Path, capsys: pytest.CaptureFixture, toy_dataset: SequenceDataset
) -> None:
    from hprnnpb import save
    from hprnnpb.cli.main import checkpoint_info

    data, trained = _train_toy(tmp_path, toy_dataset, n_ventral=5)
    model, result = load(trained)
    meta = {
        "kind": "forward_model",
        "command": "nao-observe pretrain --seed 2",
        "recognition_command": "nao-observe set-recognition m.pt --hold 1",
        "recognition_commands": ["nao-observe set-recognition m.pt --mixture 3", "second"],
    }
    path = save(tmp_path / "with_meta.pt", model, result, metadata=meta)
    capsys.readouterr()
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    parameters = sum(p.numel() for p in model.parameters())
    assert f"{parameters:,} parameters" in out
    assert '"n_dorsal": 4, "n_ventral": 5' in out
    assert f"{result.epochs} epochs ({result.optimizer})" in out
    assert "  command:\n    nao-observe pretrain --seed 2\n" in out
    history = (
        "recognition_commands (oldest first):\n    nao-observe set-recognition m.pt --mixture 3\n"
    )
    assert history + "    second\n" in out
    assert main(["info", str(path), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == json.loads(json.dumps(checkpoint_info(str(path))))
    assert got["metadata"] == meta and got["parameters"] == parameters
    assert got["fit"]["final_loss"] == pytest.approx(result.loss_history[-1])
    assert got["fit"]["config"]["epochs"] == 3
    # no file, or a file that is not a checkpoint: one line, status 2
    assert main(["info", str(tmp_path / "missing.pt")]) == 2
    assert "hprnnpb info: error:" in capsys.readouterr().err
    assert main(["info", str(data)]) == 2
    assert "is not a readable hprnnpb checkpoint" in capsys.readouterr().err


def test_cli_info_reads_a_learned_baseline(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A baseline's file (Elman / GRU) is described from its own config and metadata."""
    from hprnnpb.baselines import PredictorConfig, RecurrentPredictor, save_predictor
    from hprnnpb.cli.main import checkpoint_info

    net = RecurrentPredictor(PredictorConfig("gru", 4, 7), seed=0)
    meta = {
        "kind": "gru",
        "fit": {"epochs": 12, "optimizer": "adam", "seed": 3},
        "seconds": 4.2,
        "final_loss": 0.125,
        "command": "nao-observe pretrain --baselines-only --seed 3",
    }
    path = save_predictor(tmp_path / "gru_paper.pt", net, meta)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    count = sum(p.numel() for p in net.parameters())
    assert f"gru_paper.pt: gru, {count:,} parameters" in out
    assert '{"kind": "gru", "n_io": 4, "hidden": 7}' in out
    assert "12 epochs (adam), final loss 0.125, 4 s" in out and "labels" not in out
    assert "  command:\n    nao-observe pretrain --baselines-only --seed 3\n" in out
    info = checkpoint_info(str(path))
    assert info["kind"] == "gru" and info["parameters"] == count
    assert info["fit"]["config"] == meta["fit"] and info["metadata"] == meta
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(info))
    # a baseline without a training record still reads
    bare = save_predictor(tmp_path / "bare.pt", net)
    assert main(["info", str(bare)]) == 0
    assert "- epochs (-), final loss -, - s" in capsys.readouterr().out


def test_a_reader_that_stops_reading_is_not_an_error() -> None:
    """``hprnnpb info model.pt | head``: when the reader goes away, the command stops with
    status 1 and writes nothing to stderr (no traceback, no "error: Broken pipe" line)."""
    import subprocess
    import sys

    from nao_observe_env.wrappers.pretrained import MODELS_DIR

    path = str(MODELS_DIR / "forward_paper.pt")
    script = f"from hprnnpb.cli.main import main; raise SystemExit(main(['info', {path!r}]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 1 and err == ""

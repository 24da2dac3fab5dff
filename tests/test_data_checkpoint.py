"""Datasets (.npz layout) and checkpoints: round trips and bad files."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from hprnnpb import (
    HPRNNPB,
    PB,
    CheckpointError,
    DatasetError,
    HPConfig,
    SequenceDataset,
    encode,
    fit,
    load,
    pad,
    save,
)


def _dataset() -> SequenceDataset:
    seqs = (
        encode(np.random.default_rng(0).random((5, 2)), 0, 2),
        encode(np.ones((3, 2)) * 0.5, 1, 2),
    )
    return SequenceDataset(seqs, ("cosine,yellow", "square,green"), ("yellow", "green"), 0.2)


def test_encode_puts_coordinates_in_one_layer() -> None:
    x = encode(np.array([[0.1, 0.2]]), 1, 3)
    assert x.dtype == np.float32 and x.tolist() == [
        [0, 0, pytest.approx(0.1), pytest.approx(0.2), 0, 0]
    ]
    with pytest.raises(ValueError, match="layer must be in"):
        encode(np.zeros((2, 2)), 2, 2)


def test_dataset_round_trip(tmp_path: Path) -> None:
    data = _dataset()
    path = data.save(tmp_path / "sub" / "d.npz")
    back = SequenceDataset.load(path)
    assert back.labels == data.labels and back.features == data.features and back.dt == 0.2
    for a, b in zip(back.sequences, data.sequences, strict=True):
        np.testing.assert_array_equal(a, b)
    assert back.lengths.tolist() == [5, 3] and back.classes == ["cosine,yellow", "square,green"]
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["d.npz"]  # no temporary left
    with np.load(path, allow_pickle=False) as npz:
        assert npz["sequences"].shape == (8, 4) and npz["lengths"].tolist() == [5, 3]


def test_subset_and_concat() -> None:
    data = _dataset()
    assert data.subset([1]).labels == ("square,green",)
    assert len(data.concat(data)) == 4
    other = SequenceDataset(data.sequences, data.labels, data.features, 0.4)
    with pytest.raises(DatasetError, match="cannot join"):
        data.concat(other)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sequences": (np.zeros((4, 3)),), "labels": ("a",)}, r"expected \(T, 4\)"),
        ({"sequences": (np.zeros((1, 4)),), "labels": ("a",)}, "at least 2 are needed"),
        ({"sequences": (np.full((3, 4), np.nan),), "labels": ("a",)}, "NaN"),
        ({"sequences": (np.zeros((3, 4)),), "labels": ()}, "0 labels for 1"),
        ({"sequences": (np.zeros((3, 4)),), "labels": ("a",), "dt": 0.0}, "dt must be"),
        ({"sequences": (), "labels": (), "features": ("y", "y")}, "distinct"),
    ],
)
def test_invalid_datasets_are_refused(kwargs: dict, match: str) -> None:
    args = {"features": ("yellow", "green"), "dt": 0.2, **kwargs}
    with pytest.raises(DatasetError, match=match):
        SequenceDataset(**args)


def _raw_npz(path: Path, **overrides: np.ndarray) -> Path:
    """A hand-made one-sequence file in the layout, with some arrays replaced."""
    arrays = {
        "sequences": np.zeros((3, 4), np.float32),
        "lengths": np.array([3]),
        "labels": np.array(["a"]),
        "features": np.array(["y", "g"]),
        "dt": np.float64(0.2),
        **overrides,
    }
    np.savez(path, **arrays)
    return path


def test_bad_files_give_clear_errors(tmp_path: Path) -> None:
    data = _dataset()
    with pytest.raises(DatasetError, match=r"end in \.npz"):
        data.save(tmp_path / "d.txt")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match=r"not an \.npz dataset"):
        SequenceDataset.load(junk)
    partial = tmp_path / "partial.npz"
    np.savez(partial, sequences=np.zeros((3, 4), np.float32))
    with pytest.raises(DatasetError, match="lacks the keys"):
        SequenceDataset.load(partial)
    pickled = _raw_npz(tmp_path / "pickled.npz", labels=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(DatasetError, match="unsupported type"):
        SequenceDataset.load(pickled)
    wrong = _raw_npz(tmp_path / "wrong.npz", lengths=np.array([5]))
    with pytest.raises(DatasetError, match="format 'other'"):
        SequenceDataset.load(_raw_npz(tmp_path / "other.npz", format=np.str_("other")))
    with pytest.raises(DatasetError, match="lengths sum to 5"):
        SequenceDataset.load(wrong)
    with pytest.raises(FileNotFoundError):
        SequenceDataset.load(tmp_path / "missing.npz")
    with pytest.raises(DatasetError, match="layout version 99"):
        SequenceDataset.load(_raw_npz(tmp_path / "future.npz", version=np.int64(99)))
    with pytest.raises(DatasetError, match="dt must be a scalar"):
        SequenceDataset.load(_raw_npz(tmp_path / "dt.npz", dt=np.array([0.2, 0.4])))
    single = tmp_path / "single.npz"
    with open(single, "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(DatasetError, match=r"single array \(\.npy\)"):
        SequenceDataset.load(single)


def test_a_damaged_member_is_a_dataset_error(tmp_path: Path) -> None:
    path = _dataset().save(tmp_path / "d.npz")
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("sequences.npy")
    raw = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 140
    raw[start] ^= 0xFF  # flip a byte inside the stored array: its CRC no longer matches
    path.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match="damaged"):
        SequenceDataset.load(path)


def test_pad_masks_the_missing_targets() -> None:
    batch = pad([np.ones((4, 2)), 2 * np.ones((2, 2))])
    assert tuple(batch.inputs.shape) == (2, 3, 2)
    assert batch.mask.tolist() == [[1, 1, 1], [1, 0, 0]]
    assert batch.targets[1, 0].tolist() == [2, 2] and batch.lengths.tolist() == [4, 2]
    with pytest.raises(ValueError, match="at least 2 steps"):
        pad([np.ones((1, 2))])


def test_checkpoint_round_trip(tmp_path: Path, trained) -> None:
    model, result, seqs = trained
    path = save(tmp_path / "m.pt", model, result)
    raw = torch.load(path, weights_only=True)  # plain tensors and builtins only
    assert raw["format"] == "hprnnpb-checkpoint"
    model2, result2 = load(path)
    assert model2.config == model.config and result2.labels == result.labels
    assert result2.loss_history == pytest.approx(result.loss_history)
    assert result2.diverged is result.diverged is False
    x = torch.as_tensor(seqs[0])[None]
    with torch.no_grad():
        torch.testing.assert_close(model2(x, result2.pb[0])[0], model(x, result.pb[0])[0])
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_checkpoint_keeps_dtype_and_bias(tmp_path: Path, trained) -> None:
    _, result, _ = trained
    model = HPRNNPB(HPConfig(n_dorsal=8, n_ventral=8, bias=True), seed=0).double()
    model2, _ = load(save(tmp_path / "b.pt", model, result))
    assert model2.dtype == torch.float64 and model2.config.bias
    assert torch.equal(model2.b_d, model.b_d)


def test_foreign_and_damaged_checkpoints_are_refused(tmp_path: Path, trained) -> None:
    model, result, _ = trained
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="not a checkpoint of this toolkit"):
        load(other)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00" * 64)
    with pytest.raises(CheckpointError, match="not a checkpoint: not a torch file"):
        load(junk)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(save(tmp_path / "whole.pt", model, result).read_bytes()[:400])
    with pytest.raises(CheckpointError, match="truncated"):
        load(truncated)
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(CheckpointError, match="truncated"):
        load(empty)
    path = save(tmp_path / "m.pt", model, result)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"].pop("U_v")
    torch.save(payload, tmp_path / "damaged.pt")
    with pytest.raises(CheckpointError, match="damaged"):
        load(tmp_path / "damaged.pt")
    payload = torch.load(path, weights_only=True)
    payload["version"] = 99
    torch.save(payload, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="unsupported version 99"):
        load(tmp_path / "future.pt")
    from hprnnpb.baselines import KINDS, PredictorConfig, RecurrentPredictor, save_predictor

    baseline = save_predictor(
        tmp_path / "gru.pt", RecurrentPredictor(PredictorConfig(KINDS[1], 4, 3)), {}
    )
    with pytest.raises(CheckpointError, match=r"hprnnpb\.baselines\.load_predictor"):
        load(baseline)


def test_checkpoint_with_numpy_labels_round_trips(tmp_path: Path, toy) -> None:
    seqs, labels = toy
    model = HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0)
    result = fit(model, seqs, np.array(labels), epochs=2, progress=False)
    _, back = load(save(tmp_path / "np.pt", model, result))
    assert back.labels == labels and all(type(x) is str for x in back.labels)


def test_checkpoint_tables_must_match(tmp_path: Path, trained) -> None:
    model, result, _ = trained
    from dataclasses import replace

    with pytest.raises(ValueError, match="1 labels for 8 PB rows"):
        save(tmp_path / "x.pt", model, replace(result, labels=["a"]))
    wide = replace(result, pb=PB(torch.zeros(8, 3), torch.zeros(8, 1)))
    with pytest.raises(ValueError, match="PB widths"):
        save(tmp_path / "x.pt", model, wide)
    payload = torch.load(save(tmp_path / "m.pt", model, result), weights_only=True)
    payload["labels"] = "abc"
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="labels must be a list of str"):
        load(tmp_path / "bad.pt")


def test_checkpoint_refuses_an_empty_pb_table(tmp_path: Path, trained) -> None:
    model, result, _ = trained
    from dataclasses import replace

    empty = replace(result, pb=PB(torch.zeros(0, 1), torch.zeros(0, 1)))
    with pytest.raises(ValueError, match="no PB rows"):
        save(tmp_path / "e.pt", model, empty)

"""Hostile files: checkpoints and datasets that are random bytes, truncated, of the wrong
dtypes, shapes or lengths, object arrays, or pickles with a payload. Each is refused with
one clean line naming the file and the problem; the payload never runs; the CLIs exit 2."""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hprnnpb import CheckpointError, DatasetError, SequenceDataset, load, save
from hprnnpb.cli.main import main as cli_main
from hprnnpb.training.state import load_training_state
from nao_observe_env.cli.main import main as nao_main

FILE_SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


class _Payload:
    """Unpickling this creates a file: proof that a payload ran."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def _one_line(exc: BaseException, path: Path) -> str:
    text = str(exc)
    assert "\n" not in text, text
    assert str(path) in text, text
    assert "weights_only" not in text and "Re-running" not in text, text
    return text


@pytest.fixture
def checkpoint(tmp_path: Path, trained) -> Path:
    model, result, _ = trained
    return save(tmp_path / "good.pt", model, result, metadata={"features": ["yellow", "green"]})


# torch warns that the hostile file's pickle protocol is not its own: expected here
@pytest.mark.filterwarnings("ignore:Detected pickle protocol:UserWarning")
def test_a_pickle_payload_in_a_checkpoint_never_runs(tmp_path: Path, checkpoint: Path) -> None:
    marker = tmp_path / "payload_ran"
    evil = tmp_path / "evil.pt"
    payload = torch.load(checkpoint, weights_only=True)
    payload["metadata"] = {"x": _Payload(str(marker))}
    torch.save(payload, evil)
    for loader in (load, lambda p: load_training_state(p, None, None, "")):
        with pytest.raises(CheckpointError) as err:
            loader(evil)
        text = _one_line(err.value, evil)
        assert "pickled Python objects" in text and "nothing in it was run" in text
    assert not marker.exists()
    raw = tmp_path / "raw.pkl"  # a plain pickle (no zip) with the payload
    raw.write_bytes(pickle.dumps(_Payload(str(marker))))
    with pytest.raises(CheckpointError) as err:
        load(raw)
    _one_line(err.value, raw)
    assert not marker.exists()


@FILE_SETTINGS
@given(data=st.binary(max_size=300))
def test_random_bytes_are_refused(tmp_path_factory, data: bytes) -> None:
    folder = tmp_path_factory.mktemp("bytes")
    for name, loader, error in (
        ("x.pt", load, CheckpointError),
        ("x.npz", SequenceDataset.load, DatasetError),
    ):
        path = folder / name
        path.write_bytes(data)
        with pytest.raises(error) as err:
            loader(path)
        _one_line(err.value, path)


@FILE_SETTINGS
@given(cut=st.floats(0.0, 0.99))
def test_truncated_files_are_refused(tmp_path_factory, checkpoint: Path, toy_dataset, cut) -> None:
    folder = tmp_path_factory.mktemp("cut")
    data = folder / "d.npz"
    toy_dataset.save(data)
    for source, loader, error in (
        (checkpoint, load, CheckpointError),
        (data, SequenceDataset.load, DatasetError),
    ):
        whole = source.read_bytes()
        path = folder / f"cut{source.suffix}"
        path.write_bytes(whole[: int(cut * len(whole))])
        with pytest.raises(error) as err:
            loader(path)
        _one_line(err.value, path)


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


GOOD = {
    "sequences": np.zeros((6, 4), np.float32),
    "lengths": np.array([3, 3]),
    "labels": np.array(["a,b", "a,b"]),
    "features": np.array(["yellow", "green"]),
    "dt": np.float64(0.2),
}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"sequences": np.zeros((6, 3), np.float32)}, "expected"),
        ({"sequences": np.zeros(24, np.float32)}, "2-D"),
        ({"sequences": np.array([["a"] * 4] * 6)}, "numbers"),
        ({"sequences": np.full((6, 4), np.nan, np.float32)}, "NaN"),
        ({"lengths": np.array([3, 4])}, "sum"),
        ({"lengths": np.array([-3, 9])}, "lengths"),
        ({"lengths": np.array([3.0, 3.0])}, "integers"),
        ({"lengths": np.array([[3, 3]])}, "1-D"),
        ({"labels": np.array(["a,b"])}, "labels"),
        ({"labels": np.array([1, 2])}, "labels"),
        ({"features": np.array(["yellow"])}, "expected"),
        ({"features": np.array([[1, 2]])}, "features"),
        ({"dt": np.array([0.2, 0.3])}, "dt"),
        ({"dt": np.array("soon")}, "dt"),
        ({"dt": np.float64(-1)}, "dt"),
        ({"lengths": None}, "lacks the keys"),
    ],
)
def test_damaged_datasets_are_refused(tmp_path: Path, change: dict, match: str) -> None:
    arrays = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    path = _npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(DatasetError, match=match) as err:
        SequenceDataset.load(path)
    _one_line(err.value, path)


def test_object_arrays_are_refused_without_unpickling(tmp_path: Path) -> None:
    marker = tmp_path / "payload_ran"
    objects = np.empty(2, dtype=object)
    objects[0], objects[1] = _Payload(str(marker)), "x"
    path = tmp_path / "objects.npz"
    np.savez(path, **{**GOOD, "labels": objects})
    with pytest.raises(DatasetError) as err:
        SequenceDataset.load(path)
    _one_line(err.value, path)
    assert not marker.exists()


@pytest.mark.parametrize(
    "damage",
    [
        lambda p: p["state_dict"].update(U_v=torch.zeros(3, 3)),
        lambda p: p["state_dict"].update(U_v=torch.zeros(4, 8, dtype=torch.int64)),
        lambda p: p["state_dict"].update(W_d=torch.full((8, 4), float("nan"))),
        lambda p: p.update(labels=[1, 2]),
        lambda p: p.update(labels="abc"),
        lambda p: p["pb"].update(rho_d=torch.zeros(3, 5)),
        lambda p: p.update(config={"n_features": "two"}),
        lambda p: p.update(config=[1, 2]),
        lambda p: p.update(metadata=[1, 2]),
        lambda p: p["fit"].update(loss_history="x"),
        lambda p: p.pop("fit"),
    ],
)
def test_damaged_checkpoints_are_refused_in_one_line(tmp_path: Path, checkpoint: Path, damage):
    payload = torch.load(checkpoint, weights_only=True)
    damage(payload)
    path = tmp_path / "damaged.pt"
    torch.save(payload, path)
    with pytest.raises(CheckpointError) as err:
        load(path)
    _one_line(err.value, path)


def test_clis_exit_2_with_one_line(tmp_path: Path, checkpoint: Path, toy_dataset, capsys) -> None:
    marker = tmp_path / "payload_ran"
    evil = tmp_path / "evil.pt"
    payload = torch.load(checkpoint, weights_only=True)
    payload["labels"] = [_Payload(str(marker))] * len(payload["labels"])
    torch.save(payload, evil)
    data = tmp_path / "d.npz"
    toy_dataset.save(data)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(os.urandom(100))
    for argv in (
        ["recognize", str(evil), str(data)],
        ["predict", str(evil), str(data)],
        ["train", str(junk), "--out", str(tmp_path / "m.pt")],
        ["recognize", str(checkpoint), str(junk)],
    ):
        assert cli_main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "error" in err, err
    assert not marker.exists()
    pre = ["pretrain", "--out", str(tmp_path / "x.pt"), "--env-kwargs", "[1]"]
    assert nao_main(pre) == 2


def test_a_dataset_with_other_features_is_refused_by_recognize_and_predict(
    tmp_path: Path, checkpoint: Path, toy_dataset, capsys
) -> None:
    swapped = SequenceDataset(toy_dataset.sequences, toy_dataset.labels, ("green", "yellow"), 0.2)
    path = tmp_path / "swapped.npz"
    swapped.save(path)
    for command in ("recognize", "predict"):
        assert cli_main([command, str(checkpoint), str(path), "--iterations", "2"]) == 2
        err = capsys.readouterr().err
        assert "['green', 'yellow']" in err and "['yellow', 'green']" in err


def test_zip_members_that_lie_about_their_size(tmp_path: Path, toy_dataset) -> None:
    path = tmp_path / "d.npz"
    toy_dataset.save(path)
    buf = io.BytesIO()
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(buf, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            dst.writestr(item, data[: len(data) // 2] if "sequences" in item.filename else data)
    bad = tmp_path / "lies.npz"
    bad.write_bytes(buf.getvalue())
    with pytest.raises(DatasetError) as err:
        SequenceDataset.load(bad)
    _one_line(err.value, bad)

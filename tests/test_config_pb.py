"""HPConfig validation and the PB container."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hprnnpb import PB, HPConfig


def test_defaults_follow_the_papers_table() -> None:
    c = HPConfig()
    assert (c.n_features, c.n_dorsal, c.n_ventral, c.n_pb_dorsal, c.n_pb_ventral, c.bias) == (
        2,
        50,
        50,
        1,
        1,
        False,
    )
    assert c.n_io == 4
    assert HPConfig.from_dict(c.to_dict()) == c


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_dorsal": 0}, ValueError, "n_dorsal must be positive"),
        ({"n_pb_ventral": -1}, ValueError, "n_pb_ventral must be positive"),
        ({"n_features": 2.5}, TypeError, "n_features must be an int"),
        ({"n_ventral": True}, TypeError, "n_ventral must be an int"),
        ({"bias": 1}, TypeError, "bias must be a bool"),
    ],
)
def test_bad_config_is_refused(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        HPConfig(**kwargs)


def test_numpy_integers_are_ints() -> None:
    c = HPConfig(n_dorsal=np.int64(5))
    assert c.n_dorsal == 5 and type(c.n_dorsal) is int


def test_from_dict_rejects_unknown_keys() -> None:
    with pytest.raises(ValueError, match="unknown HPConfig keys"):
        HPConfig.from_dict({"n_hidden": 3})


def test_pb_values_are_the_scaled_tanh_of_rho() -> None:
    pb = PB(torch.tensor([[0.5], [-2.0]]), torch.tensor([[1.0], [0.0]]))
    pb_d, pb_v = pb.values
    np.testing.assert_allclose(
        pb_d.numpy()[:, 0], 1.7159 * np.tanh(2 / 3 * np.array([0.5, -2.0])), rtol=1e-6
    )
    np.testing.assert_allclose(pb.numpy()[:, 1], [1.7159 * np.tanh(2 / 3), 0.0], rtol=1e-6)
    back = PB.from_values(pb_d, pb_v)
    torch.testing.assert_close(back.rho_d, pb.rho_d, atol=1e-5, rtol=0)


def test_pb_indexing_and_cat() -> None:
    pb = PB(np.arange(3.0)[:, None], np.zeros((3, 1)))
    assert len(pb) == 3 and len(pb[1]) == 1 and float(pb[1].rho_d) == 1.0
    assert float(pb[-1].rho_d) == 2.0 and float(pb[-3].rho_d) == 0.0
    for bad in (3, -4):
        with pytest.raises(IndexError, match="out of range for 3"):
            pb[bad]
    assert len(PB.cat([pb, pb[0]])) == 4


@pytest.mark.parametrize(
    ("rho_d", "rho_v", "match"),
    [
        (np.zeros((2, 1)), np.zeros((3, 1)), "disagree on N"),
        (np.zeros((2, 1, 1)), np.zeros((2, 1)), r"shape \(N, n_pb\)"),
        (np.array([[np.nan]]), np.zeros((1, 1)), "NaN"),
    ],
)
def test_bad_pb_is_refused(rho_d: np.ndarray, rho_v: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PB(rho_d, rho_v)


def test_from_values_outside_the_range_is_refused() -> None:
    with pytest.raises(ValueError, match="strictly inside"):
        PB.from_values([[2.0]], [[0.0]])

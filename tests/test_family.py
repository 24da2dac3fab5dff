"""Movement families: members, names, the band, the env, and pretraining on a family."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import nao_observe_env  # noqa: F401  (registers the ids)
from hprnnpb import read_metadata
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.geometry.analytic import observe_trajectory
from nao_observe_env.geometry.family import (
    BAND_CM,
    FAMILIES,
    SEED_RANGES,
    member,
    member_names,
    parse_member,
)
from nao_observe_env.geometry.primitives import PRIMITIVES, get_primitive, is_closed
from nao_observe_env.training.pretrain import RECIPES, FamilySpec, baseline_out, pretrain
from nao_observe_env.wrappers.forward_model import ForwardModelObservation
from nao_observe_env.wrappers.pretrained import compatibility_errors

T = np.linspace(-math.pi, math.pi, 1201)


@pytest.mark.parametrize("family", FAMILIES)
def test_members_are_closed_continuous_and_in_the_band(family: str) -> None:
    (y0, y1), (z0, z1) = BAND_CM
    for name in member_names(family, 30):
        prim = get_primitive(name)
        pts = prim(T) * 100
        assert is_closed(prim), name
        assert np.allclose(pts[:, 0], 12.0)
        assert y0 - 1e-9 <= pts[:, 1].min() and pts[:, 1].max() <= y1 + 1e-9, name
        assert z0 - 1e-9 <= pts[:, 2].min() and pts[:, 2].max() <= z1 + 1e-9, name
        # continuous: no jump of more than 0.5 cm between 1201 samples of a loop
        assert np.abs(np.diff(pts[:, 1:], axis=0)).max() < 0.5, name
        # it moves: spans at least 2 cm both ways (half-extents >= 2 cm, up to 0.7 for polygons)
        assert np.ptp(pts[:, 1]) > 2.0 and np.ptp(pts[:, 2]) > 2.0, name


def test_members_are_deterministic_and_differ() -> None:
    a, b = member("spline", 3)(T), member("spline", 3)(T)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(member("spline", 3)(T), member("spline", 4)(T))
    assert not np.allclose(member("lissajous", 3)(T), member("mixed", 3)(T))
    # the same curve in a fresh process (seeded from the name alone)
    code = (
        "import numpy as np, math; from nao_observe_env.geometry.family import member;"
        "print(repr(float(member('polygon', 9)(np.linspace(-math.pi, math.pi, 1201)).sum())))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) == float(member("polygon", 9)(T).sum())


def test_mixed_cycles_through_the_kinds() -> None:
    # a polygon's speed is piecewise constant: few distinct segment lengths at even sampling
    for seed in (2, 5, 8):
        steps = np.linalg.norm(np.diff(member("mixed", seed)(T), axis=0), axis=1)
        assert np.allclose(steps[:40], steps[0], rtol=1e-6)


def test_names_seed_ranges_and_lazy_registration() -> None:
    assert member_names("mixed", 3) == ("mixed-0", "mixed-1", "mixed-2")
    assert member_names("mixed", 2, use="test") == ("mixed-2000", "mixed-2001")
    assert parse_member("lissajous-17") == ("lissajous", 17)
    for bad in ("mixed", "mixed-", "spiral-3", "mixed-x", "circle", 3):
        assert parse_member(bad) is None  # type: ignore[arg-type]
    train = set(member_names("mixed", SEED_RANGES["dev"]))
    assert train.isdisjoint(member_names("mixed", 50, use="dev"))
    PRIMITIVES.pop("mixed-777", None)
    prim = get_primitive("mixed-777")
    assert PRIMITIVES["mixed-777"] is prim
    np.testing.assert_allclose(prim(T), member("mixed", 777)(T))
    with pytest.raises(ValueError, match="movement family"):
        get_primitive("spiral-3")
    with pytest.raises(ValueError, match="family"):
        member("spiral", 0)
    with pytest.raises(ValueError, match="use"):
        member_names("mixed", 2, use="eval")


@pytest.mark.parametrize("family", FAMILIES)
def test_members_stay_in_the_observers_image(family: str) -> None:
    for name in member_names(family, 10, use="test"):
        uv, in_view = observe_trajectory(name, timing="smooth", rng=np.random.default_rng(0))
        assert in_view.all(), name
        assert np.isfinite(uv).all()


def test_the_env_draws_and_accepts_members() -> None:
    env = NaoObserveEnv(vision="analytic", timing="smooth", primitives=("mixed-2003",))
    try:
        _, info = env.reset(seed=0)
        assert info["primitive"] == "mixed-2003"
        _, info = env.reset(seed=0, options={"primitive": "spline-2"})
        assert info["primitive"] == "spline-2"
        with pytest.raises(ValueError, match=r"options\['primitive'\].*unknown primitive"):
            env.reset(seed=0, options={"primitive": "spiral-1"})
    finally:
        env.close()


def test_baseline_names_follow_the_model() -> None:
    assert baseline_out("m/forward_family_smooth.pt", "gru", "smooth").name == (
        "gru_family_smooth.pt"
    )
    assert baseline_out("m/model.pt", "elman", "paper").name == "elman_paper.pt"


def test_family_spec_checks() -> None:
    assert FamilySpec("mixed", 3).members == ("mixed-0", "mixed-1", "mixed-2")
    with pytest.raises(ValueError, match="family"):
        FamilySpec("spiral")
    with pytest.raises(ValueError, match="movements"):
        FamilySpec("mixed", 0)


@pytest.fixture(scope="module")
def family_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny forward model pretrained on 2 members of the mixed family (smooth timing)."""
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("family") / "forward_smooth.pt"
    result = pretrain(
        "NaoObserve-v0",
        {"vision": "analytic", "timing": "smooth", "colours": ("yellow",)},
        out=out,
        per_class=1,
        loops=1,
        config=RECIPES["smooth"][0].replace(epochs=5),
        network={"n_dorsal": 6, "n_ventral": 6, "n_pb_ventral": 2},
        progress=False,
        command="test",
        family=FamilySpec("mixed", 2),
    )
    # 2 paper primitives + 2 members, one colour, one episode each
    assert [label.split(",")[0] for label in result.data.labels] == [
        "cosine",
        "square",
        "mixed-0",
        "mixed-1",
    ]
    return out


def test_a_family_model_serves_new_movements(family_model: Path) -> None:
    meta = read_metadata(family_model)
    assert meta["data"]["family"] == {"name": "mixed", "movements": 2, "per_class": 1}
    assert meta["env"]["family"] == "mixed"
    assert meta["env"]["primitives"] == ["cosine", "square", "mixed-0", "mixed-1"]
    assert meta["network"]["n_pb_ventral"] == 2
    new = EnvSettings(
        vision="analytic", timing="smooth", colours=("yellow",), primitives=("circle",)
    )
    assert compatibility_errors(meta["env"], new) == []
    assert any(
        "timing" in e for e in compatibility_errors(meta["env"], new.replace(timing="paper"))
    )
    paper_data = {k: v for k, v in meta["env"].items() if k != "family"}
    assert any("primitives" in e for e in compatibility_errors(paper_data, new))
    env = ForwardModelObservation(
        gym.make(
            "NaoObserve-v0",
            vision="analytic",
            timing="smooth",
            colours=("yellow",),
            primitives=("circle",),
        ),
        model=family_model,
    )
    try:
        obs, info = env.reset(seed=0)
        assert info["primitive"] == "circle"
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_pretrain_cli_validates_the_family(capsys: pytest.CaptureFixture[str]) -> None:
    from nao_observe_env.cli.main import main

    assert main(["pretrain", "--out", "x.pt", "--family", "spiral"]) == 2
    assert "invalid choice: 'spiral'" in capsys.readouterr().err
    assert main(["pretrain", "--out", "x.pt", "--family", "mixed", "--movements", "0"]) == 2
    assert "--movements" in capsys.readouterr().err
    assert main(["pretrain", "--out", "x.pt", "--network", '{"n_pb": 3}']) != 0
    assert "unknown HPConfig keys ['n_pb']" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("suffix", "env_id", "timing"),
    [
        ("paper", "NaoObserve-v0", "paper"),
        ("smooth", "NaoObserve-v0", "smooth"),
        ("tracking", "NaoObserveTracking-v0", "smooth"),
    ],
)
def test_the_shipped_family_models_and_the_default(suffix: str, env_id: str, timing: str) -> None:
    """Each timing and the tracking id ship a family model (with the command that made it)
    and the baselines trained on its data; the wrapper's default is the paper-data model for
    the paper's movements and the family model for any other."""
    from nao_observe_env.training.pretrain import env_settings
    from nao_observe_env.wrappers.pretrained import MODELS_DIR, find_forward_model

    path = MODELS_DIR / f"forward_family_{suffix}.pt"
    meta = read_metadata(path)
    assert meta["data"]["family"]["name"] == "mixed" and "--family mixed" in meta["command"]
    assert meta["env"]["timing"] == timing and meta["env"]["family"] == "mixed"
    assert meta["env_id"] == env_id
    from hprnnpb.baselines.files import load_predictor

    for kind in ("elman", "gru"):
        _, base = load_predictor(MODELS_DIR / f"{kind}_family_{suffix}.pt")
        assert base["kind"] == kind and base["data"] == meta["data"]
    settings = env_settings(env_id, {"vision": "analytic", "timing": timing})
    assert find_forward_model(settings).name == f"forward_{suffix}.pt"
    new = settings.replace(primitives=("circle", "mixed-2000"))
    assert find_forward_model(new) == path


@pytest.mark.parametrize("timing", ["paper", "smooth"])
def test_the_shipped_paper_data_baselines_share_the_default_models_data(timing: str) -> None:
    """The Elman and GRU files beside the wrapper's default model were trained on its
    recordings (same data record, same dwell timing), each by a recorded pretrain command,
    with the fit recipe's settings but for the training seed, chosen for each network on
    development episodes (design notes, "The baselines' training seeds")."""
    from hprnnpb.baselines.files import load_predictor
    from nao_observe_env.wrappers.pretrained import MODELS_DIR

    meta = read_metadata(MODELS_DIR / f"forward_{timing}.pt")
    for kind in ("elman", "gru"):
        _, base = load_predictor(MODELS_DIR / f"{kind}_{timing}.pt")
        assert base["kind"] == kind and base["command"].startswith("nao-observe pretrain ")
        data = {k: v for k, v in base["data"].items() if k != "family"}
        assert data == {k: v for k, v in meta["data"].items() if k != "family"}
        assert base["dwell_timing"] == meta["dwell_timing"] and base["env"] == meta["env"]
        # every setting but the seed (a file made before a FitConfig field existed lacks it)
        shared = (base["fit"].keys() & meta["fit"].keys()) - {"seed"}
        assert len(shared) > 20 and all(base["fit"][k] == meta["fit"][k] for k in shared)

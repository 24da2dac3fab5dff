"""The forward-model benchmarks, the sweep, the soak run and the demo run end to end (small
variants) and write their reports with the JSON keys other tools read."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from benchmarks import demo, ensemble, fill_in_parts, model_seeds, occlusion, soak, tracking, voe
from benchmarks.common.fill_in import fill_in_text
from benchmarks.common.models import QUICK_EPOCHS, model_paths
from benchmarks.common.movements import held_out_movements
from benchmarks.common.recordings import family_tracker, pretraining_data, recording_period
from benchmarks.common.report import Report
from benchmarks.common.streams import record_stream
from benchmarks.common.trackers import (
    METHODS,
    EventTime,
    FamilyGaussianTracker,
    HoldLast,
    KalmanTracker,
    MeanTracker,
    TemplateTracker,
    ensemble_trackers,
    learned_trackers,
)
from benchmarks.sweep import main as sweep
from hpcommon.encoding import encode
from hprnnpb import read_metadata
from hprnnpb.inference.posterior import recognition_of
from hprnnpb.inference.timing import dwell_timing_of
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.training.pretrain import FamilySpec, record_forward_data
from nao_observe_env.wrappers.pretrained import MODELS_DIR, find_forward_model


def test_occlusion_quick(tmp_path: Path) -> None:
    assert occlusion.main(["--quick", "--timings", "smooth", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "occlusion.json").read_text())
    T = data["timings"]["smooth"]
    assert data["episodes"] == T["episodes"] == 8  # 4 classes x 2 head conditions
    for key in ("rmse_hidden_px", "rmse_visible_px", "by_window_s", "error_vs_steps"):
        assert set(T[key]) == set(occlusion.ALL_METHODS)
    # the best Kalman filter of each column is the lowest of the variants
    bk = T["best_kalman"]["hidden"]
    assert bk["rmse_px"] == min(T["rmse_hidden_px"][m] for m in occlusion.KALMANS)
    assert T["rmse_hidden_px"][bk["method"]] == bk["rmse_px"]
    # the novel part: held-out movements, the same keys
    novel = data["novel"]
    assert novel["movements"] == ["circle", "figure_eight"] and novel["use"] == "test"
    N = novel["timings"]["smooth"]
    assert set(N) >= set(T) - {"goals"} and set(N["goals"]) == {
        "hidden_le_0.8_gru",
        "hidden_le_half_best_kalman",
        "moving_le_0.8_gru",
        "moving_le_half_best_kalman",
    }
    assert N["episodes"] == 8  # 2 movements x 2 colours x 2 head conditions
    assert (tmp_path / "occlusion_novel_episode_smooth.png").exists()
    assert "# Movements the models never saw" in (tmp_path / "occlusion.md").read_text()
    assert set(T["by_window_s"]["hprnnpb"]) == {"1", "2", "4", "8"}
    assert len(T["error_vs_steps"]["gru"]) == 40
    assert set(T["head_moving"]["rmse_hidden_px"]) >= set(METHODS)
    assert T["rmse_hidden_px"]["hprnnpb"] < T["rmse_hidden_px"]["hold_last"]
    assert (tmp_path / "occlusion_error_vs_steps.png").exists()


@pytest.mark.parametrize("folder", ["docs/results", "docs/results/family"])
def test_occlusion_pages_are_what_their_json_says(folder: str) -> None:
    """The shipped occlusion pages re-render from their JSON unchanged (a generator edited
    without regenerating the pages fails here), and each links its training-seed page."""
    root = Path(__file__).resolve().parents[1] / folder
    payload = json.loads((root / "occlusion.json").read_text())
    figs = {"error": "occlusion_error_vs_steps.png"}
    for t in ("paper", "smooth"):
        figs |= {f"{k}_{t}": f"occlusion_{k}_{t}.png" for k in ("episode", "novel_episode")}
    text = occlusion.markdown(payload, figs)
    assert text == (root / "occlusion.md").read_text()
    assert "[model_seeds.md](model_seeds.md)" in text and (root / "model_seeds.md").is_file()


def test_occlusion_quick_paper_timing_meets_its_goals(tmp_path: Path) -> None:
    """The shipped paper-timing model runs in event time (hprnnpb.inference.timing): it fills in at
    under half the constant-velocity Kalman filter's error (every step, it held still)."""
    args = ["--quick", "--timings", "paper", "--novel", "off", "--out", str(tmp_path)]
    assert occlusion.main(args) == 0
    T = json.loads((tmp_path / "occlusion.json").read_text())["timings"]["paper"]
    hidden = T["rmse_hidden_px"]
    assert hidden["hprnnpb"] <= 0.5 * hidden["kalman_cv"], hidden
    goals = T["goals"]
    against_kalman = ("hidden_le_half_best_kalman", "moving_le_half_best_kalman")
    assert all(goals[g] for g in against_kalman), goals
    # the report says how the model fills in: the recognition its checkpoint records
    fm = T["forward_model"]
    meta = read_metadata(MODELS_DIR / fm["file"])
    assert fm["recognition"] == recognition_of(meta, complete=True)
    assert fill_in_text(fm) in (tmp_path / "occlusion.md").read_text()


def test_fill_in_parts_scores_the_ball_layer_in_pixels() -> None:
    """Errors in px at 160x120 on the layer that shows the ball; the other layer is not
    scored (as the occlusion benchmark scores)."""
    truth = encode(np.array([[0.5, 0.5], [0.25, 0.75]]), 1, 2)
    estimate = truth.copy()
    estimate[0, 2:] += (0.1, 0.0)  # 16 px along u
    estimate[1, 3] -= 0.05  # 6 px along v
    estimate[:, :2] = 0.9  # the empty layer: not scored
    assert fill_in_parts._squared_px(estimate, truth) == pytest.approx([256.0, 36.0])


def test_fill_in_parts_quick(tmp_path: Path) -> None:
    """Both parts on the long id's model: the offline part on one recording in 51 of its
    training data, the env part on its own movements and on its training members."""
    assert fill_in_parts.main(["--quick", "--out", str(tmp_path)]) == 0
    payload = json.loads((tmp_path / "fill_in_parts.json").read_text())
    off, env = payload["offline"], payload["env"]
    meta = read_metadata(MODELS_DIR / "forward_family_tracking.pt")
    assert payload["model"] == "forward_family_tracking.pt"
    assert off["of"] == meta["data"]["sequences"] and off["sequences"] == 4  # 0, 51, 102, 153
    assert set(off["rmse_px"]) == set(fill_in_parts.OFFLINE_METHODS)
    assert all(np.isfinite(v["10"]) and v["10"] > 0 for v in off["rmse_px"].values())
    assert off["loop_rows"] == pytest.approx(80 / 3, rel=0.01)  # 3 loops in 80 rows
    assert env["training_members"] == 96 and set(env["sets"]) == {"held_out", "training"}
    held, trained = (env["sets"][k]["p_forward"]["hidden_deg"] for k in ("held_out", "training"))
    assert np.isfinite(held) and np.isfinite(trained) and held != trained  # other movements
    text = (tmp_path / "fill_in_parts.md").read_text()
    assert "| own PB |" in text and (tmp_path / "fill_in_parts_parts.png").exists()


def test_fill_in_parts_refuses_a_table_the_data_no_longer_makes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    one = SimpleNamespace(sequences=[np.zeros((80, 4))], labels=["cosine,yellow"], dt=0.2)
    monkeypatch.setattr(fill_in_parts, "record_training_data", lambda meta: one)
    with pytest.raises(ValueError, match="PB table has 204 rows for 1 recordings"):
        fill_in_parts.offline_part(MODELS_DIR / "forward_family_tracking.pt")


def test_fill_in_parts_refuses_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for args, message in (
        (["--model", str(tmp_path / "none.pt")], "none.pt: no such file"),
        (["--seen", "100", "--episodes", "1"], "no recording has 100 + 15 rows"),
        (["--every", "0"], "--every: must be an int >= 1"),
        (["--env-id", "NaoObserveTracking-v0"], "trained on no movement family's member"),
    ):
        with pytest.raises(SystemExit):
            fill_in_parts.main([*args, "--out", str(tmp_path)])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "fill_in_parts.json").exists()  # nothing written


def test_ensemble_quick(tmp_path: Path) -> None:
    """The long id's model alone, a member trained again from another seed alone, and the
    two as an ensemble, in the env; the step's cost for both sizes."""
    assert ensemble.main(["--quick", "--out", str(tmp_path)]) == 0
    payload = json.loads((tmp_path / "ensemble.json").read_text())
    assert payload["env_id"] == "NaoObserveTrackingLong-v0" and payload["quick"]
    assert payload["model"] == "forward_family_tracking.pt" and payload["model_seed"] == 2
    assert payload["seeds"] == [1] and payload["episodes"] == 1
    assert [m["size"] for m in payload["ensemble"]] == [2] and len(payload["single"]) == 2
    for m in payload["single"] + payload["ensemble"]:
        assert set(ensemble.SHOWN) <= set(m) and np.isfinite(m["hidden_deg"])
    alone = {m["hidden_deg"] for m in payload["single"]}
    assert payload["ensemble"][0]["hidden_deg"] not in alone  # the mean is neither member
    assert set(payload["step_ms"]) == {"1", "2"} and min(payload["step_ms"].values()) > 0
    text = (tmp_path / "ensemble.md").read_text()
    assert "| ensemble of the first 2 |" in text and (tmp_path / "ensemble_sizes.png").exists()


def test_ensemble_members_keep_the_shipped_recipe(tmp_path: Path) -> None:
    """A member is the shipped model's recipe with only the fit seed changed (quick: fewer
    epochs, members and recordings), and it keeps the shipped model's recognition."""
    shipped = MODELS_DIR / "forward_family_tracking.pt"
    files, seconds = ensemble.train_members(shipped, [5], tmp_path, quick=True)
    want, got = read_metadata(shipped), read_metadata(files[0])
    assert got["fit"]["seed"] == 5 and got["fit"]["epochs"] == QUICK_EPOCHS
    assert {k: v for k, v in got["fit"].items() if k not in ("seed", "epochs")} == {
        k: v for k, v in want["fit"].items() if k not in ("seed", "epochs")
    }
    assert got["network"] == want["network"] and got["env_id"] == want["env_id"]
    assert got["data"]["family"]["movements"] == ensemble.QUICK_MOVEMENTS
    assert recognition_of(got) == recognition_of(want) == {"mixture": 10.0}
    assert got["command"].startswith("benchmarks.ensemble: nao-observe pretrain") and seconds[0] > 0
    assert got["command"].endswith("--seed 5")


def test_ensemble_refuses_bad_seeds(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for args, message in (
        (["--seeds", "2"], "seed 2 is the one forward_family_tracking.pt was trained from"),
        (["--seeds", "1", "1"], "seeds must differ, got [1, 1]"),
        (["--seeds", "-1"], "--seeds: must be an int >= 0"),
        (["--episodes", "0"], "--episodes: must be an int >= 1"),
    ):
        with pytest.raises(SystemExit):
            ensemble.main([*args, "--out", str(tmp_path)])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "ensemble.json").exists()  # nothing written


def test_model_seeds_quick(tmp_path: Path) -> None:
    """Every network retrained from each seed with the shipped recipe and scored: the seed
    reaches each network (the GRU's seeds differ), the summaries follow the seeds' values, and
    the shipped files are scored beside them."""
    args = ["--quick", "--seeds", "1-2", "--timings", "paper", "--ensembles", "1", "2"]
    assert model_seeds.main([*args, "--out", str(tmp_path)]) == 0
    payload = json.loads((tmp_path / "model_seeds.json").read_text())
    T = payload["timings"]["paper"]
    assert (
        payload["seeds"] == [1, 2]
        and T["episodes"] == 4
        and T["forward_model"] == "forward_paper.pt"
    )
    assert T["network"] == {
        k: v
        for k, v in read_metadata(MODELS_DIR / "forward_paper.pt")["network"].items()
        if k != "n_features"
    }
    hidden = T["per_seed"]["hidden_px"]
    assert set(hidden) == set(model_seeds.METHODS) and all(len(v) == 2 for v in hidden.values())
    assert hidden["gru"][0] != hidden["gru"][1]  # the seed reaches the baselines
    for method, values in hidden.items():
        assert T["mean"]["hidden_px"][method] == pytest.approx(np.mean(values))
        assert T["sd"]["hidden_px"][method] == pytest.approx(np.std(values, ddof=1))
        assert np.isfinite(T["shipped"][method]["hidden_px"])
    # one episode seed: the occlusion benchmark's own episodes are these
    assert payload["episode_seeds"] == [10000, 10000]
    assert T["shipped_occlusion_episodes"] == T["shipped"]
    better = [min(a, b) for a, b in zip(hidden["gru"], hidden["gru_hold"], strict=True)]
    assert T["p_hprnnpb_beats_gru"] == model_seeds.superiority(hidden["hprnnpb"], better)
    # an ensemble of one seed is that seed's networks; of two, every method's mean
    ensembles = T["ensembles"]
    assert payload["ensembles"] == [1, 2] and [E["seeds"] for E in ensembles.values()] == [
        [1],
        [1, 2],
    ]
    for metric in ("hidden_px", "visible_px"):
        assert ensembles["1"][metric] == {m: v[0] for m, v in T["per_seed"][metric].items()}
    two = ensembles["2"]["hidden_px"]
    assert set(two) == set(model_seeds.METHODS) and two["gru"] not in hidden["gru"]
    assert T["hprnnpb_ensemble_over_gru"]["2"] == pytest.approx(
        two["hprnnpb"] / min(two["gru"], two["gru_hold"])
    )
    text = (tmp_path / "model_seeds.md").read_text()
    assert (
        "quick run" in text
        and "| hprnnpb |" in text
        and "| method | 1 seeds | 2 seeds |" in text
        and (tmp_path / "model_seeds_paper.png").exists()
    )


def test_model_seeds_refuses_bad_ensembles(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for args, message in (
        (["--seeds", "1-2", "--ensembles", "3"], "ensemble sizes must be 1 to the 2 training"),
        (["--ensembles", "0"], "--ensembles: must be an int >= 1"),
    ):
        with pytest.raises(SystemExit):
            model_seeds.main([*args, "--quick", "--out", str(tmp_path)])
        assert message in capsys.readouterr().err
    assert not (tmp_path / "model_seeds.json").exists()  # nothing written


def test_model_seeds_quick_family_models(tmp_path: Path) -> None:
    """``--family-models``: the family model's recipe, trained on the family's recordings,
    scored on held-out movements that are in no network's training data."""
    args = ["--quick", "--family-models", "--seeds", "1", "--timings", "paper"]
    assert model_seeds.main([*args, "--out", str(tmp_path)]) == 0
    payload = json.loads((tmp_path / "model_seeds.json").read_text())
    T = payload["timings"]["paper"]
    shipped = read_metadata(MODELS_DIR / "forward_family_paper.pt")
    assert payload["family_models"] and T["forward_model"] == "forward_family_paper.pt"
    assert T["data"]["family"] == shipped["data"]["family"]  # trained on the family
    members = set(FamilySpec(**shipped["data"]["family"]).members)
    assert T["movements"] == held_out_movements("mixed")[:2]
    assert not members & set(T["movements"]) and {"cosine", "square"}.isdisjoint(T["movements"])
    assert T["episodes"] == 2 * 2  # two movements x two colours, one episode seed
    hidden = T["per_seed"]["hidden_px"]
    better = min(hidden["gru"][0], hidden["gru_hold"][0])
    assert T["hprnnpb_over_gru"] == pytest.approx(hidden["hprnnpb"][0] / better)
    text = (tmp_path / "model_seeds.md").read_text()
    assert "--family-models" in text and "`circle`, `figure_eight`" in text


def test_model_paths_names_each_set_of_files(tmp_path: Path) -> None:
    """The shipped family files, a folder of pretrain --baselines output, and a clear refusal
    of a folder that lacks one."""
    family = model_paths("smooth", family=True)
    assert {k: p.name for k, p in family.items()} == {
        "hprnnpb": "forward_family_smooth.pt",
        "elman": "elman_family_smooth.pt",
        "gru": "gru_family_smooth.pt",
    }
    assert all(p.is_file() for p in family.values())
    assert model_paths("paper")["hprnnpb"] == find_forward_model(
        EnvSettings(vision="analytic", timing="paper")
    )
    for name in ("forward_paper.pt", "elman_paper.pt"):
        (tmp_path / name).write_bytes(b"")
    with pytest.raises(ValueError, match=r"gru_paper\.pt does not exist.*--baselines"):
        model_paths("paper", tmp_path)
    (tmp_path / "gru_paper.pt").write_bytes(b"")
    assert model_paths("paper", tmp_path)["gru"] == tmp_path / "gru_paper.pt"


def test_superiority_counts_every_pair() -> None:
    assert model_seeds.superiority([1.0, 2.0], [3.0, 0.0]) == 0.5  # 1<3, 2<3 of four pairs
    assert model_seeds.superiority([1.0], [1.0]) == 0.5  # a tie counts half
    assert model_seeds.superiority([1.0, 1.5], [2.0, 4.0, 8.0]) == 1.0


def test_pretraining_data_is_the_models_data_with_gaps_cut_in() -> None:
    """The recordings the template and family baselines learn from and the Kalman filters
    are tuned on: the shipped model's own training episodes, recorded once per process."""
    path = find_forward_model(EnvSettings(vision="analytic", timing="smooth"))
    meta = read_metadata(path)
    recordings, tuning = pretraining_data("smooth", path, quick=True)
    assert pretraining_data("smooth", str(path), quick=True)[0] is recordings
    env = meta["env"]
    rows = meta["data"]["steps"] // meta["data"]["sequences"]
    assert len(recordings) == len(tuning) == len(env["primitives"]) * len(env["colours"])
    for rec, (seq, hidden) in zip(recordings, tuning, strict=True):
        assert rec.shape == (rows, 2 * len(env["colours"]))
        np.testing.assert_array_equal(seq, rec)  # the smooth timing has no event rows
        edges = np.flatnonzero(np.diff(np.r_[0, hidden.astype(int), 0]))
        gaps = edges[1::2] - edges[::2]
        assert len(gaps) >= 2 and set(gaps.tolist()) <= {5, 10, 20, 40}
    # recorded with the checkpoint's own seed: another seed draws other noise
    data = meta["data"]
    settings = EnvSettings(vision="analytic", timing="smooth")
    args = {"per_class": 1, "loops": data["loops"], "progress": False}
    own = record_forward_data(settings, seed=data["seed"], **args).sequences
    other = record_forward_data(settings, seed=data["seed"] + 1, **args).sequences
    np.testing.assert_array_equal(own[0], recordings[0])
    assert not np.array_equal(other[0], recordings[0])


def test_voe_family_tracker_starts_afresh_on_every_stream() -> None:
    """The VoE's family Gaussian is built once and reused: each stream's surprises are the
    same whatever ran before."""
    path = find_forward_model(EnvSettings(vision="analytic", timing="paper"))
    meta = read_metadata(path)
    recordings, _ = pretraining_data("paper", path, quick=True)
    tracker = EventTime(
        family_tracker("paper", meta, recordings), dwell_timing_of(meta), "family_gaussian"
    )
    env = NaoObserveEnv(vision="analytic", timing="paper", occlusion="random")
    try:
        first, second = (record_stream(env, seed, {"colour": "green"}) for seed in (3, 4))
    finally:
        env.close()
    once = voe.surprises(tracker, first)
    voe.surprises(tracker, second)
    np.testing.assert_array_equal(voe.surprises(tracker, first), once)
    assert once.max() > 0


def test_recording_period_is_two_loops() -> None:
    """Two loops: 160 steps of 0.2 s on the smooth timing (a 16 s loop); on the paper timing
    the event rows are its waypoints, one every 4 s of the 80 s loop: 40 over two loops."""
    for timing, rows in (("smooth", 160), ("paper", 40)):
        meta = read_metadata(find_forward_model(EnvSettings(vision="analytic", timing=timing)))
        assert recording_period(timing, meta) == rows


def test_fill_in_text_names_the_recognition() -> None:
    assert fill_in_text({"recognition": {"mixture": None}}) == (
        "fill-in: the working PB's prediction"
    )
    assert fill_in_text({}) == "fill-in: the working PB's prediction"
    assert fill_in_text({"recognition": {"mixture": 3.0}}).endswith("tau = 3 steps")
    assert fill_in_text({"recognition": {"mixture": 3.0, "hold": 1.0}}) == (
        "fill-in: the PB bank's posterior mean, tau = 3 steps; weighed against the ball's "
        "holding still, tempered by 1 checked step(s)"
    )
    assert fill_in_text({"recognition": {"hold": None}}) == "fill-in: the working PB's prediction"
    # the EKF's settings where they are not the recogniser's defaults
    defaults = {"mixture": None, "hold": None, "ekf_noise": 0.01, "ekf_drift": 0.002}
    assert fill_in_text({"recognition": defaults}) == "fill-in: the working PB's prediction"
    assert fill_in_text({"recognition": {**defaults, "ekf_noise": 0.02, "ekf_drift": 2e-4}}) == (
        "fill-in: the working PB's prediction; EKF noise 0.02, drift 0.0002"
    )


def test_voe_quick(tmp_path: Path) -> None:
    assert voe.main(["--quick", "--pairs", "3", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "voe.json").read_text())
    assert data["pairs"] == 3 and set(data["auc"]) == set(data["kalman_auc"]) == set(voe.KINDS)
    assert all(0.0 <= v <= 1.0 for v in data["auc"].values())
    # the family Gaussian of the same recordings: its surprise counts the colour layers, so a
    # colour change behind the screen surprises it in every pair (the position-only Kalman
    # filter cannot tell)
    assert set(data["family_auc"]) == set(voe.KINDS) and data["family_auc"]["colour"] == 1.0
    assert "family Gaussian AUC" in (tmp_path / "voe.md").read_text()
    assert (tmp_path / "voe_surprise.png").exists()
    d = data["dissociation"]
    assert set(d["per_stream"]) == set(voe.KINDS) and set(d["lesion"]) == set(voe.LESIONS)
    assert all(set(v) == {"what_auc", "where_auc"} for v in d["per_stream"].values())
    assert all(set(v) == set(voe.KINDS) for v in d["lesion"].values())
    assert set(d["lesion_parts"]) == set(voe.LESIONS)
    assert d["lesion_parts"]["none"]["what_auc"] == {
        k: v["what_auc"] for k, v in d["per_stream"].items()
    }
    # the unlesioned recogniser's surprise is the report's own
    assert d["lesion"]["none"] == data["auc"]
    # a colour change is a "what" surprise, not a "where" one; a jump the other way round
    assert d["per_stream"]["colour"]["what_auc"] > d["per_stream"]["jump_off"]["what_auc"]
    assert d["per_stream"]["jump_off"]["where_auc"] > d["per_stream"]["colour"]["where_auc"]
    assert set(d["colour_free"]) == set(voe.KINDS)
    assert all(0.0 <= v <= 1.0 for v in d["colour_free"].values())
    assert (tmp_path / "voe_lesions.png").exists() and (tmp_path / "voe_pb_traces.png").exists()
    text = (tmp_path / "voe.md").read_text()
    assert "## What and where" in text and "A ceiling for a lesion that takes the colour" in text
    fm = data["forward_model"]
    assert fm["file"].endswith(".pt") and fill_in_text(fm) in text
    # the held-out movements: the same pairs of violations, on movements no model saw
    novel = data["novel"]
    assert (
        set(novel["auc"]) == set(novel["kalman_auc"]) == set(novel["family_auc"]) == set(voe.KINDS)
    )
    assert novel["movements"][:3] == ["circle", "figure_eight", "triangle"]
    assert all(0.0 <= v <= 1.0 for v in novel["auc"].values())
    assert "## Held-out movements" in (tmp_path / "voe.md").read_text()


def test_auc_is_the_mann_whitney_statistic() -> None:
    assert voe.auc([3, 4], [1, 2]) == 1.0 and voe.auc([1], [2]) == 0.0
    assert voe.auc([1, 2], [1, 2]) == 0.5


def test_colour_free_surprises_against_literal_rows() -> None:
    from benchmarks.common.streams import Stream
    from hprnnpb.inference.online import Prediction

    rows = np.array([[0.0, 0.0, 0.4, 0.5], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.6, 0.5]])
    stream = Stream(rows, rows, np.array([False, True, False]), np.zeros((3, 2)))

    def pred(nxt: list[float]) -> Prediction:
        z = np.zeros(4)
        return Prediction(z, np.array(nxt), z[None], 0.0, False, np.zeros(2), 1)

    # each row against the one-step-earlier prediction, its colour spread evenly
    preds = [pred([0.0, 0.0, 0.4, 0.5]), pred([0.0, 0.0, 0.5, 0.5]), pred([0.0] * 4)]
    out = voe.colour_free_surprises(stream, preds)
    seen, spread = rows[2], np.array([0.25, 0.25, 0.25, 0.25])  # (0.5, 0.5), half in each
    np.testing.assert_allclose(out, [0.0, 0.0, ((seen - spread) ** 2).sum()])


def test_kalman_filters_predict_constant_motion() -> None:
    import numpy as np

    for order in (2, 3):
        kf = KalmanTracker(order, q=1e-6, r=1e-4)
        for t in range(30):
            kf.step(np.array([0.2 + 0.01 * t, 0.5, 0, 0]))
        hidden = [kf.step(None).estimate[0] for _ in range(5)]
        np.testing.assert_allclose(hidden, 0.2 + 0.01 * np.arange(30, 35), atol=2e-3)
    hold = HoldLast()
    hold.reset()
    hold.step(np.array([0.3, 0.4, 0, 0]))
    assert hold.step(None).estimate[0] == 0.3


def test_template_fills_in_a_recording_it_holds() -> None:
    t = np.arange(200)
    rec = np.stack([0.5 + 0.2 * np.sin(t / 7), 0.5 + 0.1 * np.cos(t / 5), 0 * t, 0 * t], 1)
    other = rec[:, [2, 3, 0, 1]]  # the same path in the other colour layer
    tracker = TemplateTracker([other, rec], history=12, period=70)
    tracker.reset()
    for row in rec[30:60]:
        tracker.step(row)
    hidden = [tracker.step(None) for _ in range(20)]
    np.testing.assert_allclose([h.estimate for h in hidden], rec[60:80])
    assert np.allclose(hidden[-1].next, rec[80])
    # past a recording's end it wraps back one period
    tracker.reset()
    for row in rec[170:200]:
        tracker.step(row)
    np.testing.assert_allclose(tracker.step(None).estimate, rec[200 - 70])
    with pytest.raises(ValueError, match="longer than history"):
        TemplateTracker([rec[:5]], history=12, period=70)


def test_a_mean_tracker_is_the_mean_of_its_members_run_alone() -> None:
    """Members on their own fill-in, the means step by step, the surprise against the mean
    prediction, and the refusals."""
    rows = [np.array([0.2 + 0.01 * t, 0.5, 0, 0]) for t in range(12)]
    stream = [*rows[:8], None, None, None, rows[11]]

    def members() -> list[KalmanTracker]:
        return [KalmanTracker(2, q=1e-4, r=1e-3), KalmanTracker(3, q=1e-5, r=1e-2)]

    alone = []
    for member in members():
        member.reset()
        alone.append([member.step(row) for row in stream])
    mean = MeanTracker(members(), "kalman_mean")
    mean.reset()
    prev_next = None
    for t, row in enumerate(stream):
        step = mean.step(row)
        np.testing.assert_allclose(step.estimate, (alone[0][t].estimate + alone[1][t].estimate) / 2)
        np.testing.assert_allclose(step.next, (alone[0][t].next + alone[1][t].next) / 2)
        if row is None or prev_next is None:
            assert step.surprise == 0.0
        else:
            assert step.surprise == pytest.approx(float(((row - prev_next) ** 2).sum()))
        prev_next = step.next
    mean.reset()  # a reset starts every member afresh
    assert mean.step(stream[0]).surprise == 0.0
    with pytest.raises(ValueError, match="at least one member"):
        MeanTracker([], "empty")

    class Clocked(HoldLast):  # a tracker that takes the row's time, as the family Gaussian
        name, timed = "clocked", True

    with pytest.raises(ValueError, match=r"take the row.s time.*clocked"):
        MeanTracker([HoldLast(), Clocked()], "timed")


def test_ensemble_trackers_run_every_method_of_several_files() -> None:
    """The HP-RNNPBs through one EnsembleRecognizer, each baseline as the mean of its
    networks; one member is learned_trackers of it, step for step."""
    from hprnnpb import load
    from hprnnpb.baselines.files import load_predictor
    from hprnnpb.inference.ensemble import EnsembleRecognizer

    files = [model_paths("smooth"), model_paths("smooth", family=True)]
    members = [
        {"hprnnpb": load(f["hprnnpb"])} | {k: load_predictor(f[k]) for k in ("elman", "gru")}
        for f in files
    ]
    both, one, single = (
        ensemble_trackers(members),
        ensemble_trackers(members[:1]),
        (learned_trackers(members[0])),
    )
    assert set(both) == set(single) == set(one)
    assert isinstance(both["hprnnpb"].recognizer, EnsembleRecognizer)
    assert all(isinstance(both[m], MeanTracker) for m in both if m != "hprnnpb")
    t = np.arange(10)
    rows = list(encode(np.stack([0.5 + 0.1 * np.sin(t / 4), 0.5 + 0 * t], 1), 0, 2))
    stream = [*rows[:6], None, None, rows[8], rows[9]]
    for name in single:
        for tracker in (both[name], one[name], single[name]):
            tracker.reset()
        for row in stream:
            a, b = one[name].step(row), single[name].step(row)
            np.testing.assert_allclose(a.estimate, b.estimate)
            np.testing.assert_allclose(a.next, b.next)
            assert np.all(np.isfinite(both[name].step(row).estimate))
    with pytest.raises(ValueError, match="at least one member"):
        ensemble_trackers([])


def _sinusoid_paths(n: int, length: int, period: int, seed: int) -> list[np.ndarray]:
    """Paths (length, 4) of a linear family in layer 0: u, v = 0.5 + a sin + b cos 2, ..."""
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(length) / period
    out = []
    for a, b, c in rng.uniform(-0.1, 0.1, (n, 3)):
        u = 0.5 + a * np.sin(phase) + b * np.cos(2 * phase)
        v = 0.5 + c * np.cos(phase)
        out.append(np.stack([u, v, 0 * u, 0 * u], 1))
    return out


def test_the_family_gaussian_fills_in_a_new_member_from_part_of_its_loop() -> None:
    period = 128
    recordings = _sinusoid_paths(10, 200, period, seed=0)
    # a member of the same family in the other colour layer, first seen 37 rows into its
    # loop (an offset the tracker's grid of 64 holds: 2 pi 37 / 128 = 2 pi 18.5 / 64)
    member = _sinusoid_paths(1, 400, period, seed=1)[0][37:][:, [2, 3, 0, 1]]
    tracker = FamilyGaussianTracker(recordings, period, harmonics=2, phase_offsets=64)
    assert tracker.sigma == 1e-4  # noise-free recordings: the floor
    tracker.reset()
    assert tracker.step(None).estimate.tolist() == [0.0] * 4  # nothing seen: no guess
    tracker.reset()
    for row in member[:40]:  # a third of a loop
        step = tracker.step(row)
    np.testing.assert_allclose(step.next, member[40], atol=1e-4)
    hidden = [tracker.step(None) for _ in range(60)]  # half a loop it never saw
    np.testing.assert_allclose([h.estimate for h in hidden], member[40:100], atol=1e-3)
    assert np.all(np.array([h.estimate for h in hidden])[:, :2] == 0)  # the layer seen
    # seen again, the surprise is its error against the prediction made for that row
    back = tracker.step(member[100] + np.array([0, 0, 0.01, 0]))
    assert back.surprise == pytest.approx(1e-4, rel=0.05)
    # off the grid of offsets (36 rows in: half a spacing from the nearest) it is still close,
    # where the nearest training recording is far off
    late = _sinusoid_paths(1, 400, period, seed=1)[0][36:][:, [2, 3, 0, 1]]
    template = TemplateTracker(recordings, history=12, period=period)
    for t in (tracker, template):
        t.reset()
        for row in late[:40]:
            t.step(row)
    errors = [
        np.abs(np.array([t.step(None).estimate for _ in range(60)]) - late[40:100]).max()
        for t in (tracker, template)
    ]
    assert errors[0] < 0.03 < 0.3 < errors[1]
    with pytest.raises(ValueError, match="at least 2 paths"):
        FamilyGaussianTracker(recordings[:1], period)
    with pytest.raises(ValueError, match="cannot fix 13 coefficients"):
        FamilyGaussianTracker([r[:10] for r in recordings], period)


def test_in_event_time_the_family_gaussian_is_told_the_stream_s_cycles() -> None:
    from hprnnpb.inference.timing import DwellTiming

    class Spy(FamilyGaussianTracker):
        def step(self, row: np.ndarray | None, t: float | None = None) -> Any:
            self.times.append(t)
            return super().step(row, t)

    period, loop = 5, 16  # steps a cycle, waypoints a loop
    profile = (0.0, 0.5, 1.0, 1.0, 1.0, 1.0)
    timing = DwellTiming(period, profile, (1.0, 1.0, 0.0, 0.0, 0.0))
    waypoints = _sinusoid_paths(1, 60, loop, seed=1)[0][5:]  # 5 waypoints into its loop
    rows = [a + (b - a) * profile[j] for a, b in itertools.pairwise(waypoints) for j in range(5)]
    inner = Spy(_sinusoid_paths(10, 48, loop, seed=0), loop, harmonics=2)
    inner.times = []
    tracker = EventTime(inner, timing, "family_gaussian")
    tracker.reset()
    for row in rows[:100]:
        tracker.step(row)
    assert inner.times[:20] == [float(k) for k in range(20)]  # one a cycle, in cycles
    est = [tracker.step(None).estimate for _ in range(30)]
    np.testing.assert_allclose(est, rows[100:130], atol=2e-3)


def test_event_time_steps_the_filter_on_the_waypoints() -> None:
    from hprnnpb.inference.timing import DwellTiming

    period = 5
    profile = (0.0, 0.5, 1.0, 1.0, 1.0, 1.0)  # move in two steps, hold for three
    timing = DwellTiming(period, profile, (1.0, 1.0, 0.0, 0.0, 0.0))
    waypoints = np.stack([0.2 + 0.02 * np.arange(12), np.full(12, 0.5)], 1)
    rows = []
    for a, b in itertools.pairwise(waypoints):
        for j in range(period):
            uv = a + (b - a) * profile[j]
            rows.append(np.r_[uv, 0.0, 0.0])
    tracker = EventTime(KalmanTracker(2, q=1e-6, r=1e-4), timing, "kalman_cv_event")
    tracker.reset()
    for row in rows[:40]:
        tracker.step(row)
    # hidden: the filter extrapolates the waypoints' constant velocity and the rows follow
    # the profile between them
    est = [tracker.step(None).estimate[0] for _ in range(10)]
    np.testing.assert_allclose(est, [r[0] for r in rows[40:50]], atol=2e-3)
    plain = EventTime(KalmanTracker(2, q=1e-6, r=1e-4), None, "kalman_cv")
    plain.reset()
    kf = KalmanTracker(2, q=1e-6, r=1e-4)
    kf.reset()
    for row in rows[:10]:
        np.testing.assert_array_equal(plain.step(row).next, kf.step(row).next)


def test_event_time_weighs_its_inner_tracker_against_holding_still() -> None:
    """``EventTime(hold=tau)`` gives the hold hypothesis's posterior mean of the inner
    tracker's prediction and the last row seen (a literal replay of the weight), every step
    without a timing and on the waypoints with one; the inner tracker and the profile run
    on their own fill-in while hidden, as without ``hold``."""
    from hprnnpb.inference.hold import HoldHypothesis
    from hprnnpb.inference.timing import DwellTiming

    t = 0.6 * np.arange(12)
    rows = [np.array([0.5 + 0.2 * np.cos(a), 0.5 + 0.2 * np.sin(a), 0.0, 0.0]) for a in t]
    plain = KalmanTracker(2, q=1e-3, r=1e-2)
    held = EventTime(KalmanTracker(2, q=1e-3, r=1e-2), None, "kalman_cv_hold", hold=100.0)
    plain.reset()
    held.reset()
    reference = HoldHypothesis(100.0)
    last_row = last_next = None
    for i, row in enumerate(rows):
        if i >= 2:  # the first prediction is not scored
            reference.check(row, last_next, last_row)
        a, b = plain.step(row).next, held.step(row).next
        g = reference.weight()
        np.testing.assert_allclose(b, row + g * (a - row), rtol=1e-9, atol=1e-12)
        last_row, last_next = row, a
    assert 0.05 < g < 0.95
    for _ in range(3):  # hidden: the filter's own extrapolation, weighed against the last row
        filled = held._stepper.next
        a, step = plain.step(None).next, held.step(None)
        np.testing.assert_array_equal(step.estimate, filled)
        np.testing.assert_allclose(step.next, last_row + g * (a - last_row), atol=1e-12)

    period, profile = 3, (0.0, 0.5, 1.0, 1.0)
    timing = DwellTiming(period, profile, (1.0, 1.0, 0.0))
    waypoints = [np.array([0.5 + 0.2 * np.cos(a), 0.5, 0.0, 0.0]) for a in 0.7 * np.arange(9)]
    moves = [
        w0 + (w1 - w0) * profile[j] for w0, w1 in itertools.pairwise(waypoints) for j in range(3)
    ]
    plain_e = EventTime(KalmanTracker(2, q=1e-3, r=1e-2), timing, "kalman_cv_event")
    held_e = EventTime(KalmanTracker(2, q=1e-3, r=1e-2), timing, "kalman_cv_event_hold", hold=1.0)
    for tracker in (plain_e, held_e):
        tracker.reset()
    for row in moves[:15]:
        plain_e.step(row)
        held_e.step(row)
    g = held_e.hold.weight()
    assert 0.0 < g < 1.0
    for _ in range(6):
        a, step = plain_e.step(None).next, held_e.step(None)
        np.testing.assert_allclose(held_e._stepper.free, a, atol=1e-12)  # the inner ran on its own
        np.testing.assert_allclose(step.next, moves[14] + g * (a - moves[14]), atol=1e-12)


def test_tracking_quick(tmp_path: Path) -> None:
    args = ["--episodes", "1", "--vision", "analytic", "--out", str(tmp_path)]
    assert tracking.main(args) == 0
    data = json.loads((tmp_path / "tracking.json").read_text())
    assert data["episodes"] == 1 and {"p_centroid", "p_forward"} <= set(data["policies"])
    assert set(data["ids"]) == {"NaoObserveTracking-v0", "NaoObserveTrackingLong-v0"}
    assert data["policies"] == data["ids"]["NaoObserveTracking-v0"]["policies"]
    keys = set(tracking.METRICS)
    for env_id, part in data["ids"].items():
        assert part["episodes"] == 1
        for result in part["policies"].values():
            assert keys | {"train_minutes", "env_steps", "seeds", "iqm", "ci95"} <= set(result)
            assert set(result["iqm"]) == set(result["ci95"]) == keys
            assert all(keys <= set(seed) for seed in result["seeds"])
        # the floors: a perfect model of the movement is beaten only by knowing the noise too
        # and, on the family id, what the visible history allows
        floors = part["floors"]
        family = ["family_gaussian", "family_kinds"] if env_id.endswith("Long-v0") else []
        assert list(floors) == ["oracle_next", "oracle_curve", *family]
        assert set(floors["oracle_curve"]["iqm"]) <= keys
        assert floors["oracle_next"]["hidden_deg"] < floors["oracle_curve"]["hidden_deg"]
        for name in family:
            assert floors["oracle_curve"]["hidden_deg"] < floors[name]["hidden_deg"]
    # what each id shows, and which forward model serves it
    short, long = (data["ids"][i] for i in ("NaoObserveTracking-v0", "NaoObserveTrackingLong-v0"))
    assert short["movements"] == ["cosine", "square"]
    assert short["forward_models"]["p_forward"] == ["forward_tracking.pt"]
    assert len(long["movements"]) == 100 and long["movements"][0] == "mixed-2000"
    assert long["forward_models"]["p_forward"] == ["forward_family_tracking.pt"]
    text = (tmp_path / "tracking.md").read_text()
    assert "100 movements, `mixed-2000` to `mixed-2099`" in text
    assert text.count("| `oracle_curve` |") == 2 and "x what `oracle_curve` reaches" in text
    assert text.count("| `family_gaussian` |") == text.count("| `family_kinds` |") == 1
    assert "From the visible ball, `family_" in text
    # the shipped memory baselines' sizes, each id's own (FRAME_STACKS)
    assert "Memory baselines: `ppo_stack`: K = 16;" in text
    assert "Memory baselines: `ppo_stack`: K = 8;" in text
    for name in ("tracking_gaze.png", "tracking_long_gaze.png", "tracking_iqm.png"):
        assert (tmp_path / name).exists()
    assert (tmp_path / "tracking_ppo_forward.gif").stat().st_size > 10_000
    assert "(tracking_ppo_forward.gif)" in text
    # what made the report, and what trained each learned seed
    assert data["meta"]["command"] == "python -m benchmarks.tracking " + " ".join(args)
    assert f"Made by `{data['meta']['command']}`" in text
    trained = short["policies"]["ppo_forward"]["seeds"][0]["command"]
    assert trained.startswith("nao-observe train-tracker --algo ppo")
    assert short["policies"]["p_forward"]["seeds"][0]["command"] is None  # a controller
    # --no-gif: the same report without the GIF
    quiet = tmp_path / "no_gif"
    args = ["--episodes", "1", "--vision", "analytic", "--ids", "NaoObserveTracking-v0"]
    assert tracking.main([*args, "--policies", "ppo_forward", "--no-gif", "--out", str(quiet)]) == 0
    assert not list(quiet.glob("*.gif")) and (quiet / "tracking_gaze.png").exists()
    assert ".gif" not in (quiet / "tracking.md").read_text()
    with pytest.raises(SystemExit):
        tracking.main(["--ship", "--out", str(tmp_path)])  # the median of what seeds?


def test_tracking_merge_keeps_checked_rows_and_refuses_stale_ones(tmp_path: Path) -> None:
    base = ["--episodes", "1", "--vision", "analytic", "--ids", "NaoObserveTrackingLong-v0"]
    first, second = tmp_path / "first", tmp_path / "second"
    args = [*base, "--policies", "p_centroid", "p_forward", "--out", str(first)]
    assert tracking.main(args) == 0
    earlier = json.loads((first / "tracking.json").read_text())
    assert earlier["meta"]["policies"] == ["p_centroid", "p_forward"]
    assert "Only `p_centroid`, `p_forward` were evaluated" in (first / "tracking.md").read_text()
    args = [*base, "--policies", "p_forward", "--merge", str(first / "tracking.json")]
    assert tracking.main([*args, "--out", str(second)]) == 0
    merged = json.loads((second / "tracking.json").read_text())
    long = "NaoObserveTrackingLong-v0"
    part, was = merged["ids"][long], earlier["ids"][long]
    assert list(part["policies"]) == ["p_centroid", "p_forward"]  # the policies' own order
    assert part["policies"]["p_centroid"] == was["policies"]["p_centroid"]  # kept as it was
    assert part["forward_models"] == was["forward_models"]
    assert merged["meta"]["merged"]["kept"] == {"NaoObserveTrackingLong-v0": ["p_centroid"]}
    assert "Kept from the run of" in (second / "tracking.md").read_text()
    # an id this run does not evaluate keeps its rows (checked) and its figures
    (first / "tracking_long_gaze.png").write_bytes(b"the earlier figure")
    args = ["--episodes", "1", "--vision", "analytic", "--ids", "NaoObserveTracking-v0"]
    args += ["--policies", "p_centroid", "--merge", str(first / "tracking.json")]
    assert tracking.main([*args, "--out", str(tmp_path / "whole")]) == 0
    assert (tmp_path / "whole" / "tracking_long_gaze.png").read_bytes() == b"the earlier figure"
    whole = json.loads((tmp_path / "whole" / "tracking.json").read_text())
    assert whole["ids"][long]["policies"] == was["policies"]
    assert whole["ids"][long]["floors"] == was["floors"]  # kept with the id's rows
    assert list(whole["ids"]) == ["NaoObserveTracking-v0", long]
    # the ids keep their order, whichever this run evaluates
    args = ["--episodes", "1", "--vision", "analytic", "--ids", long, "--policies", "p_centroid"]
    args += ["--merge", str(tmp_path / "whole" / "tracking.json"), "--out", str(second)]
    assert tracking.main(args) == 0
    again = json.loads((second / "tracking.json").read_text())
    assert list(again["ids"]) == ["NaoObserveTracking-v0", long]
    # a row kept through two merges keeps the date it was evaluated on
    assert again["ids"][long]["policies"]["p_forward"]["evaluated"] == earlier["meta"]["date"]
    # a kept row must still be what its policy does on the same episodes
    stale = json.loads(json.dumps(earlier))
    stale["ids"][long]["policies"]["p_centroid"]["seeds"][0]["hidden_deg"] += 0.5
    with pytest.raises(ValueError, match=r"p_centroid seed None: hidden_deg is .* says"):
        tracking.run(1, "analytic", ids=[], previous=stale)
    (tmp_path / "stale.json").write_text(json.dumps(stale))
    with pytest.raises(SystemExit):  # a usage error, before anything is evaluated
        tracking.main([*base, "--policies", "p_forward", "--merge", str(tmp_path / "stale.json")])
    # and rows of other episodes, ids or policies are not merged at all
    with pytest.raises(SystemExit):
        tracking.main(["--episodes", "2", "--merge", str(first / "tracking.json")])
    with pytest.raises(ValueError, match=r"episodes 1 \(this run: 2\)"):
        tracking.check_previous(earlier, 2, "analytic")
    with pytest.raises(ValueError, match=r"not a tracking\.json"):
        tracking.check_previous([], 1, "analytic")
    with pytest.raises(ValueError, match="an id this benchmark does not run: Other-v0"):
        tracking.check_previous({**earlier, "ids": {"Other-v0": {}}}, 1, "analytic")
    gone = {long: {"policies": {"dqn": {}}}}
    with pytest.raises(ValueError, match=r"policies that no longer exist: \['dqn'\]"):
        tracking.check_previous({**earlier, "ids": gone}, 1, "analytic")


def test_tracking_merge_checks_a_learned_row_against_the_shipped_run(tmp_path: Path) -> None:
    long = "NaoObserveTrackingLong-v0"
    args = ["--episodes", "1", "--vision", "analytic", "--ids", long, "--policies", "ppo"]
    assert tracking.main([*args, "--out", str(tmp_path / "first")]) == 0  # the shipped ppo
    earlier = json.loads((tmp_path / "first" / "tracking.json").read_text())
    (tmp_path / "first" / "tracking_long_gaze.png").write_bytes(b"the earlier figure")
    row = earlier["ids"][long]["policies"]["ppo"]
    payload = tracking.run(1, "analytic", ids=[], previous=earlier)
    assert payload["ids"][long]["policies"]["ppo"] == row
    assert payload["meta"]["merged"]["unchecked"] == {}  # checked: it is the shipped run
    stale = json.loads(json.dumps(earlier))
    stale["ids"][long]["policies"]["ppo"]["seeds"][0]["visible_px"] += 1.0
    seed = row["seeds"][0]["seed"]  # the shipped run's
    with pytest.raises(ValueError, match=rf"ppo seed {seed}: visible_px is .* says"):
        tracking.run(1, "analytic", ids=[], previous=stale)
    # a row whose median seed is not the shipped run is kept, and said unchecked
    other = {**row, "median_seed": 99, "seeds": [{**row["seeds"][0], "seed": 99}]}
    stale["ids"][long]["policies"] = {"ppo": other}
    payload = tracking.run(1, "analytic", ids=[], previous=stale)
    assert payload["ids"][long]["policies"]["ppo"] == other
    assert payload["meta"]["merged"]["unchecked"] == {long: ["ppo"]}
    steps = row["seeds"][0]["env_steps"]
    assert list(payload["_examples"][long]) == [f"ppo (shipped: seed {seed}, {steps / 1000:.0f}k)"]
    # its curves are the ones stored for its seeds, never the shipped run's
    assert payload["_curves"][long] == {"ppo": [other["seeds"][0]["learning_curve"]]}
    figures = tracking.figures(Report("tracking", tmp_path / "third"), payload, tmp_path / "first")
    assert (tmp_path / "third" / "tracking_long_gaze.png").read_bytes() == b"the earlier figure"
    text = tracking.markdown(payload, figures)
    assert "Every row and figure kept from the run of" in text
    assert "Not checked: `ppo` (the package ships another run of them" in text
    # a figure of an id kept whole comes from the merged file's folder, never from elsewhere
    (tmp_path / "fourth").mkdir()
    (tmp_path / "fourth" / "tracking_long_gaze.png").write_bytes(b"some other run's figure")
    with pytest.raises(FileNotFoundError, match="kept whole"):
        tracking.figures(Report("tracking", tmp_path / "fourth"), payload, tmp_path / "none")


def test_soak_tiny(tmp_path: Path) -> None:
    args = ["--scale", "0.01", "--phases", "analytic_wrapped", "make_close", "--out", str(tmp_path)]
    assert soak.main(args) == 0
    data = json.loads((tmp_path / "soak.json").read_text())
    assert (
        set(data["rss_growth_mb"]) == set(data["fd_growth"]) == {"analytic_wrapped", "make_close"}
    )
    assert data["errors"] == 0 and data["steps"]["analytic_wrapped"] == 1000


def test_sweep_in_process_and_grid_parsing(tmp_path: Path) -> None:
    assert sweep.parse_seeds("0-2,5") == [0, 1, 2, 5]
    assert sweep.parse_grid(["pb_lr=0.03,0.1", "stop_on_divergence=true"]) == {
        "pb_lr": [0.03, 0.1],
        "stop_on_divergence": [True],
    }
    with pytest.raises(Exception, match="not a FitConfig field"):
        sweep.parse_grid(["learning_rate=1"])
    args = ["--seeds", "0-1", "--epochs", "20", "--in-process", "--out", str(tmp_path)]
    assert sweep.main(args) == 0
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["engine"] == "in-process" and len(data["trials"]) == 2
    for t in data["trials"]:
        assert set(t) >= {
            "config",
            "goals",
            "colour_unit",
            "movement_unit",
            "worst_cell",
            "seconds",
        }
        assert t["colour_unit"] in ("pb_d", "pb_v")


def test_sweep_of_the_forward_model_pretraining(tmp_path: Path, monkeypatch) -> None:
    from benchmarks.sweep import forward_trial as ft
    from benchmarks.sweep.forward_trial import forward_trial

    monkeypatch.setattr(ft, "DEFAULTS", {"per_class": 1, "loops": 1, "episodes": 1})
    small = {"seed": 1, "epochs": 15}
    a, b = forward_trial(small), forward_trial(small)
    assert a["rmse_hidden_px"] == b["rmse_hidden_px"] > 0  # deterministic
    assert a["epochs"] == 15 and a["hold_last_hidden_px"] > 0
    assert a["goals"] == {"hidden_below_hold_last": a["rmse_hidden_px"] < a["hold_last_hidden_px"]}
    other = forward_trial({**small, "input_noise": 0.1})  # a grid key reaches the recipe
    assert other["rmse_hidden_px"] != a["rmse_hidden_px"]
    own = forward_trial({**small, "env_id": "NaoObserveTracking-v0"})  # its own occlusion
    assert np.isfinite(own["rmse_hidden_px"]) and own["hold_last_hidden_px"] > 0
    args = ["--task", "forward", "--seeds", "1", "--epochs", "5", "--in-process"]
    assert sweep.main([*args, "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["task"] == "forward" and data["trials"][0]["config"]["env_id"] == "NaoObserve-v0"
    assert "hold-last px" in (tmp_path / "sweep.md").read_text()


def test_the_seed_sweep_runs_in_process_without_ray(monkeypatch) -> None:
    import sys

    from benchmarks.paper.experiment import Settings
    from benchmarks.reproduce_paper import seed_sweep

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    sweep_result = seed_sweep([4], Settings(epochs=10, per_class=1), quiet=True)
    assert sweep_result.engine == "in-process" and len(sweep_result.trials) == 1
    assert sweep_result.trials[0]["config"]["seed"] == 4


def test_sweep_on_a_local_ray_instance(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    args = ["--seeds", "3-4", "--epochs", "10", "--concurrency", "2", "--out", str(tmp_path)]
    assert sweep.main(args) == 0
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["engine"] == "ray" and [t["config"]["seed"] for t in data["trials"]] == [3, 4]
    in_process = sweep.run_in_process([data["trials"][0]["config"]])[0]
    assert in_process["worst_cell"] == pytest.approx(data["trials"][0]["worst_cell"], rel=1e-9)


def test_demo_without_the_occlusion_numbers(tmp_path: Path) -> None:
    assert demo.main(["--no-occlusion-benchmark", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "demo_occluded.gif").stat().st_size > 10_000
    assert "demo_occluded.gif" in (tmp_path / "demo.md").read_text()


def test_tracking_metrics_against_a_literal_episode() -> None:
    import numpy as np

    from benchmarks.common.episodes import metrics

    # 8 steps: hidden at 2-3 and at 6-7 (the episode ends hidden); one reappearance, at 4
    ep = {
        "hidden": np.array([0, 0, 1, 1, 0, 0, 1, 1], dtype=bool),
        "err": np.array([0.05, 0.2, 0.5, 0.3, 0.08, 0.02, 0.4, 0.4]),
        "px": np.array([1.0, 2.0, 9.0, 9.0, 3.0, 4.0, 9.0, 9.0]),
        "deg": np.array([0.1, 0.2, 3.0, 2.0, 0.3, 0.4, 5.0, 7.0]),
    }
    m = metrics([ep])
    assert m["visible_px"] == 2.5  # (1 + 2 + 3 + 4) / 4
    assert m["hidden_deg"] == 4.25  # (3 + 2 + 5 + 7) / 4
    assert m["hidden_end_deg"] == 4.5  # steps 3 and 7
    assert m["reacquire_steps"] == 0.0 and m["anticipation"] == 1.0  # step 4: 0.08 < 0.1
    assert m["on_target"] == 3 / 8
    late = {**ep, "err": np.array([0.05, 0.2, 0.5, 0.3, 0.3, 0.02, 0.4, 0.4])}
    m = metrics([late, ep])
    assert m["reacquire_steps"] == 0.5 and m["anticipation"] == 0.5


def test_tracking_checkpoint_picks_each_finished_runs_file(tmp_path: Path) -> None:
    """``--checkpoint best`` evaluates each finished run's best_model.zip; a run without a
    final model is unfinished either way, and best cannot ship or merge."""
    root = tmp_path / "runs" / "NaoObserveTracking-v0" / "ppo"
    files = {
        0: ("final_model.zip", "best_model.zip"),
        1: ("final_model.zip",),
        2: ("best_model.zip",),
    }
    for seed, names in files.items():
        folder = root / f"seed{seed}"
        folder.mkdir(parents=True)
        (folder / "run.json").write_text(json.dumps({"seed": seed}))
        for name in names:
            (folder / name).write_bytes(b"zip")
    final = tracking.sources("NaoObserveTracking-v0", tmp_path / "runs")["ppo"]
    assert [(e["seed"], e["path"].name) for e in final] == [
        (0, "final_model.zip"),
        (1, "final_model.zip"),
    ]
    best = tracking.sources("NaoObserveTracking-v0", tmp_path / "runs", "best")["ppo"]
    assert [(e["seed"], e["path"].name) for e in best] == [(0, "best_model.zip")]
    with pytest.raises(ValueError, match="checkpoint must be one of"):
        tracking.sources("NaoObserveTracking-v0", tmp_path / "runs", "last")
    for extra in (["--ship"], ["--merge", str(tmp_path / "tracking.json")]):
        with pytest.raises(SystemExit):
            tracking.main(["--runs", str(tmp_path / "runs"), "--checkpoint", "best", *extra])
    earlier = {"ids": {}, "episodes": 1, "meta": {"vision": "analytic", "first_seed": 30000}}
    with pytest.raises(ValueError, match="cannot merge"):
        tracking.run(1, "analytic", ids=[], previous=earlier, checkpoint="best")
    tracking.check_previous(earlier, 1, "analytic")  # a file from before: final models
    with pytest.raises(ValueError, match=r"checkpoint 'best' \(this run: 'final'\)"):
        tracking.check_previous(
            {**earlier, "meta": {**earlier["meta"], "checkpoint": "best"}}, 1, "analytic"
        )

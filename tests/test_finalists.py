"""benchmarks.finalists: every finalist trained and scored; its picks are what fit keeps."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.finalists import main
from benchmarks.paper.experiment import Settings, experiment_data
from benchmarks.paper.finalists import pick, summarise
from hprnnpb import HPRNNPB, HPConfig, fit

TINY = {"restarts": 3, "restart_epochs": 3, "epochs": 6}


def _finalist(restart: int, rank: int, errors: int, recognised: float, closed: float, ok: bool):
    return {
        "restart": restart,
        "rank": rank,
        "errors": errors,
        "recognised_worst": recognised,
        "closed_loop": closed,
        "all_goals": ok,
        "colour_on_pb_d": True,
        "worst_cell": 1e-3,
    }


def test_pick_and_summarise_against_literal_records() -> None:
    a = _finalist(4, 0, 1, 1e-4, 1e-4, False)  # a recognition error
    b = _finalist(2, 0, 0, 5e-3, 2e-3, True)
    c = _finalist(0, 2, 0, 1e-5, 1e-5, True)  # the wrong assignment
    assert pick([a, b, c], "closed_loop") is a and pick([a, b, c], "recognition") is b
    records = [{"seed": 1, "finalists": [a, b, c]}, {"seed": 2, "finalists": [c, a, b]}]
    summary = summarise(records)
    assert summary["per_k"] == [
        {"finalists": 1, "recognition": 1, "closed_loop": 1, "any": 1},
        {"finalists": 2, "recognition": 1, "closed_loop": 0, "any": 2},
        {"finalists": 3, "recognition": 2, "closed_loop": 0, "any": 2},
    ]
    assert (summary["finalists_passing"], summary["finalists"]) == (4, 6)
    with pytest.raises(ValueError, match="criterion must be one of"):
        pick([a], "loss")


def test_every_finalist_is_scored_and_the_pick_is_what_fit_keeps(tmp_path: Path) -> None:
    out = tmp_path / "finalists"
    sets = [f"{k}={v}" for k, v in TINY.items()]
    assert main(["--seeds", "5", "--set", *sets, "--out", str(out)]) == 0
    record = json.loads((out / "seeds" / "seed_5.json").read_text())
    finalists = record["finalists"]
    assert len(finalists) == 3  # every restart trained to the end
    scores = record["screening_scores"]
    assert [f["restart"] for f in finalists] == sorted(range(3), key=lambda i: -scores[i])
    assert json.loads((out / "finalists.json").read_text())["seeds"] == [5]
    assert (out / "finalists.md").read_text().startswith("# Every finalist trained")
    # fit with 2 finalists keeps what the record's criterion picks among the first 2
    s = Settings(model_seed=5)
    data = experiment_data("analytic", s, quiet=True)
    config = s.fit_config("adam").replace(**TINY, restart_finalists=2)
    model = HPRNNPB(HPConfig(n_features=data.train.n_features), seed=config.seed)
    result = fit(model, list(data.train.sequences), list(data.train.labels), config, progress=False)
    assert result.restart_chosen == pick(finalists[:2], config.finalist_criterion)["restart"]
    with pytest.raises(SystemExit):
        main(["--seeds", "5", "--set", "restarts=2,3", "--out", str(out)])


def test_the_halving_measure_tells_when_fit_keeps_its_result(tmp_path: Path) -> None:
    from benchmarks.halving import main as halving_main
    from benchmarks.halving import markdown, run

    s = Settings(model_seed=5)
    config = s.fit_config("adam").replace(
        restarts=4, restart_epochs=4, epochs=6, restart_finalists=1
    )
    payload = run([5], config)
    (record,) = payload["records"]
    assert len(record["survivors"]) == 2 and len(record["finalists"]) == 1
    assert record["keeps_the_best"] == (record["finalists"][0] in record["survivors"])
    assert markdown(payload).startswith("# Successive halving")
    data = experiment_data("analytic", s, quiet=True).train
    results = []
    for halving in (True, False):
        model = HPRNNPB(HPConfig(n_features=data.n_features), seed=5)
        seqs, labels = list(data.sequences), list(data.labels)
        cfg = config.replace(seed=5, restart_halving=halving)
        results.append(fit(model, seqs, labels, cfg, progress=False, workers=1))
    same = results[0].loss_history == results[1].loss_history
    assert same == record["keeps_the_finalists"]  # the measure predicts fit's behaviour
    assert results[0].restart_chosen == results[1].restart_chosen == record["finalists"][0] or (
        not record["keeps_the_finalists"]
    )
    with pytest.raises(SystemExit):
        halving_main(["--seeds", "x", "--out", str(tmp_path)])

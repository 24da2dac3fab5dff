"""Every recipe the README shows gives the quality it implies (slow: run them small)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).parents[1] / "README.md"


def _python_block(after: str) -> str:
    text = README.read_text()
    start = text.index(after)
    return re.search(r"```python\n(.*?)```", text[start:], re.S).group(1)


@pytest.mark.slow
def test_the_model_example_runs_as_written_and_predicts(tmp_path: Path, monkeypatch) -> None:
    """The README's model example, as written but with 1000 epochs (a single run) instead of
    fit's 3000 with restarts."""
    code = _python_block("## The model in a few lines")
    assert "fit(model, sequences, labels)" in code
    code = code.replace(
        "fit(model, sequences, labels)", "fit(model, sequences, labels, epochs=1000)"
    )
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    x, prediction = scope["sequences"][0], scope["prediction"]
    assert np.mean((prediction - x[1:]) ** 2) < 5e-3
    assert (tmp_path / "model.pt").exists()


@pytest.mark.slow
def test_the_simulator_recipe_gives_a_bounded_closed_loop(tmp_path: Path, capsys) -> None:
    """`nao-observe record --dt 1.0` then `hprnnpb train` with its defaults (small: 2
    recordings per class, analytic vision), then `hprnnpb predict`."""
    from hprnnpb.cli.main import main as hprnnpb_main
    from nao_observe_env.cli.main import main as nao_main

    data, model = tmp_path / "sim.npz", tmp_path / "sim_model.pt"
    args = ["record", "--out", str(data), "--dt", "1.0", "--per-class", "2", "--quiet"]
    assert nao_main([*args, "--vision", "analytic"]) == 0
    train = ["train", str(data), "--out", str(model), "--quiet"]
    assert hprnnpb_main(train) == 0
    capsys.readouterr()
    assert hprnnpb_main(["predict", str(model), str(data), "--quiet"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "per-unit MSE" in line]
    worst = max(float(v) for line in lines for v in re.findall(r"[\d.]+e[-+]\d+|\d+\.\d+", line))
    assert len(lines) == 8 and worst < 1e-2

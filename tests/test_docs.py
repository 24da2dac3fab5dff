"""The documentation site's pages run as written (their Python blocks, in a fresh folder)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOCS = Path(__file__).parents[1] / "docs"


def blocks(page: str) -> list[str]:
    """The ```python blocks of a page, in order."""
    return re.findall(r"```python\n(.*?)```", (DOCS / page).read_text(), re.S)


def run(code: str, where: Path) -> dict:
    scope: dict = {"__name__": "__docs__"}
    exec(compile(code, "docs", "exec"), scope)
    return scope


def test_pretraining_on_your_own_movements_runs_end_to_end(tmp_path: Path, monkeypatch) -> None:
    """The "own movements" page as written: register, pretrain, wrap, fill in."""
    monkeypatch.chdir(tmp_path)
    scope = run("\n".join(blocks("own-movements.md")), tmp_path)
    assert (tmp_path / "heart_forward.pt").exists()
    errors = scope["errors"]
    assert errors, "the screen never hid the ball"
    assert float((sum(e * e for e in errors) / len(errors)) ** 0.5) < 10.0  # px at 160x120


def test_getting_started_env_and_wrapper_blocks_run(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    page = blocks("getting-started.md")
    assert len(page) == 3
    scope = run(page[0], tmp_path)  # the first env
    assert scope["obs"].shape == (8,)
    scope = run(page[2], tmp_path)  # the forward model in the loop
    assert scope["info"]["forward_model"]["estimate_uv"].shape == (2,)


def test_the_video_example_writes_an_mp4(tmp_path: Path, monkeypatch) -> None:
    pytest.importorskip("moviepy")
    monkeypatch.chdir(tmp_path)
    (code,) = blocks("env.md")
    run(code, tmp_path)
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_the_tracking_guide_runs_a_shipped_policy(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    scope = run(blocks("tracking-policies.md")[0], tmp_path)
    assert scope["obs"].shape == scope["env"].observation_space.shape


def id_table(text: str) -> dict[str, str]:
    """The rows of a page's env-id table: id -> settings."""
    return dict(re.findall(r"^\| `(NaoObserve\w*-v\d+)` \| (.+?) \|$", text, re.M))


def test_the_env_id_tables_agree_and_name_every_registered_id() -> None:
    from nao_observe_env.envs.registration import ENV_KWARGS

    readme = id_table((DOCS.parent / "README.md").read_text())
    manual = id_table((DOCS / "env.md").read_text())
    assert sorted(readme) == sorted(ENV_KWARGS), "the README's id table and the registered ids"
    assert readme == manual, "README.md and docs/env.md describe the ids differently"

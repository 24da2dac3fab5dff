"""Every option of both command lines refuses bad values before any work: exit status 2 and
one line that names the option (the parser walk)."""

from __future__ import annotations

import argparse
import subprocess
import sys
import typing
from collections.abc import Callable, Iterator

import pytest

from hprnnpb.cli.main import build_parser as hprnnpb_parser
from hprnnpb.cli.main import main as hprnnpb_main
from nao_observe_env.cli.main import _parser as nao_parser
from nao_observe_env.cli.main import main as nao_main

CLIS: dict[str, tuple[Callable[[], argparse.ArgumentParser], Callable]] = {
    "hprnnpb": (hprnnpb_parser, hprnnpb_main),
    "nao-observe": (nao_parser, nao_main),
}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (group,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(group.choices)


def _kind(action: argparse.Action) -> str | None:
    """ "int", "float" or "other" for an option that converts its value, else None."""
    convert = action.type
    if convert is None:
        return "other" if action.choices else None
    settings = getattr(convert, "settings", None)
    if settings is not None:
        cls, name = settings
        hint = typing.get_type_hints(cls)[name]
        args = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
        return {int: "int", float: "float"}.get(args[0], "other")
    return {"int": "int", "float": "float"}.get(getattr(convert, "__name__", ""), "other")


def _required(sub: argparse.ArgumentParser) -> list[str]:
    """Placeholder words for the positionals and required options (never read: a bad value
    must stop the command before it opens anything)."""
    words: list[str] = []
    for action in sub._actions:
        if not action.option_strings and action.dest != "help":
            words.append("missing.npz")
        elif action.required:
            words += [action.option_strings[0], "missing.pt"]
    return words


def _cases() -> Iterator[tuple[str, str, str, list[str]]]:
    for cli, (make, _) in CLIS.items():
        for name, sub in _subparsers(make()).items():
            for action in sub._actions:
                if not action.option_strings or action.nargs == 0:
                    continue
                kind = _kind(action)
                if kind is None:
                    continue
                bad = ["abc", *{"int": ["-1", "2.5"], "float": ["nan", "inf"]}.get(kind, [])]
                for value in bad:
                    words = [value] * (action.nargs if isinstance(action.nargs, int) else 1)
                    yield cli, name, action.option_strings[0], words


CASES = list(_cases())


def _run(cli: str, argv: list[str]) -> int:
    _, main = CLIS[cli]
    try:
        return int(main(argv) or 0)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_the_walk_covers_every_numeric_option() -> None:
    options = {(cli, sub, opt) for cli, sub, opt, _ in CASES}
    for expected in [
        ("hprnnpb", "train", "--epochs"),
        ("hprnnpb", "train", "--lr"),
        ("hprnnpb", "train", "--n-dorsal"),
        ("hprnnpb", "train", "--checkpoint-every"),
        ("hprnnpb", "recognize", "--iterations"),
        ("hprnnpb", "predict", "--prefix"),
        ("nao-observe", "record", "--dt"),
        ("nao-observe", "record", "--resolution"),
        ("nao-observe", "pretrain", "--per-class"),
        ("nao-observe", "pretrain", "--epochs"),
        ("nao-observe", "train-tracker", "--timesteps"),
        ("nao-observe", "train-tracker", "--n-envs"),
        ("nao-observe", "speed", "--steps"),
    ]:
        assert expected in options, expected
    raw = [
        (cli, name, a.option_strings[0])
        for cli, (make, _) in CLIS.items()
        for name, sub in _subparsers(make()).items()
        for a in sub._actions
        if a.type in (int, float) and a.nargs is None
    ]
    assert not raw, f"options that take any int or float, unchecked: {raw}"


@pytest.mark.parametrize(("cli", "sub", "option", "words"), CASES)
def test_every_option_refuses_a_bad_value_in_one_line(
    cli: str, sub: str, option: str, words: list[str], capsys
) -> None:
    make, _ = CLIS[cli]
    argv = [sub, *_required(_subparsers(make())[sub]), option, *words]
    status = _run(cli, argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2, (argv, err)
    assert len(err) == 1 and option in err[0], (argv, err)
    assert "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("cli", "argv", "says"),
    [
        ("nao-observe", ["train-tracker", "--timesteps", "-1"], "--timesteps"),
        ("nao-observe", ["train-tracker", "--timesteps", "0"], "--timesteps"),
        ("nao-observe", ["train-tracker", "--n-envs", "0"], "--n-envs"),
        ("nao-observe", ["pretrain", "--env-id", "NaoObserve-v9", "--out", "x.pt"], "v9"),
        ("hprnnpb", ["train", "d.npz", "--out", "m.pt", "--closed-loop-span", "5", "2"], "span"),
        ("hprnnpb", ["train", "d.npz", "--out", "m.pt", "--restart-finalists", "0"], "final"),
    ],
)
def test_the_reported_bad_values_stop_with_one_line(cli, argv, says, capsys) -> None:
    status = _run(cli, argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and says in err[0], err


@pytest.mark.parametrize("cli", list(CLIS))
def test_version(cli: str, capsys) -> None:
    from hprnnpb import __version__

    assert _run(cli, ["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"{cli} {__version__}"


def test_a_text_file_is_not_a_dataset(tmp_path, capsys) -> None:
    data = tmp_path / "data.csv"
    data.write_text("1,2,3\n")
    assert _run("hprnnpb", ["train", str(data), "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not an .npz dataset" in err[0] and "pickle" not in err[0]


def test_python_m_runs_the_nao_observe_command_without_a_runpy_warning() -> None:
    """``python -m nao_observe_env.cli`` (what benchmarks.tracking_train starts) is the
    command, and runpy does not warn that the module was imported twice."""
    done = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-m", "nao_observe_env.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "nao-observe" in done.stdout + done.stderr

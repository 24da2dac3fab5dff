"""Files that lose nothing and run nothing: atomic writes, and torch files read as plain data.

Writes go to a temporary file in the same folder, then a rename. Reads of torch files use
``torch.load(weights_only=True)``, which refuses pickled code; every failure becomes one line
that names the file and the problem (never torch's advice to load unsafely).
"""

from __future__ import annotations

import os
import pickle
import re
import zipfile
from pathlib import Path
from typing import Any

import torch

from hpcommon.checks import one_line
from hprnnpb.data.errors import CheckpointError

__all__ = ["FORMATS", "check_format", "load_torch_file"]

#: The toolkit's torch files, by their ``format`` key: what each is and what reads it.
FORMATS: dict[str, str] = {
    "hprnnpb-checkpoint": "an HP-RNNPB checkpoint (read it with hprnnpb.load)",
    "hprnnpb-training": "a training checkpoint (continue it with hprnnpb.fit(..., resume=PATH)"
    " or the CLIs' --resume)",
    "hprnnpb-predictor": "a learned baseline, Elman or GRU (read it with "
    "hprnnpb.baselines.load_predictor)",
}


def _unpickler_reason(exc: BaseException) -> str:
    """The one informative sentence of torch's multi-line ``weights_only`` refusal (what it
    refused), without its advice to load the file unsafely."""
    text = str(exc)
    tail = text.split("WeightsUnpickler error:", 1)[1] if "WeightsUnpickler error:" in text else ""
    candidates = [tail, *(line for line in text.splitlines() if "GLOBAL" in line)]
    for chunk in candidates:
        for line in chunk.splitlines():
            line = re.sub(r"^\(\d+\)\s*", "", line.strip())
            sentence = line.split(". ")[0].strip().rstrip(".")
            if sentence:
                return sentence
    return "not a pickle of plain data"


def _sniff(path: Path, what: str) -> None:
    """Refuse, before torch reads it, a file that cannot be a torch file or is cut short."""
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(8)
    if size == 0:
        raise CheckpointError(f"{path} is truncated: it is empty (0 bytes), not a {what}")
    if head.startswith(b"PK"):  # torch's zip format
        try:
            with zipfile.ZipFile(path) as archive:
                bad = archive.testzip()
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise CheckpointError(
                f"{path} is truncated or damaged: its zip archive is incomplete ({size} "
                f"bytes; {one_line(exc)}), not a readable {what}"
            ) from None
        if bad is not None:
            raise CheckpointError(f"{path} is damaged: its member {bad!r} fails its checksum")
        return
    if head[:1] != b"\x80":  # neither the zip format nor a legacy (pickle) torch file
        kind = "a text file" if head.isascii() and head.strip() else "another kind of file"
        raise CheckpointError(
            f"{path} is not a checkpoint: not a torch file at all ({kind}, starting "
            f"{head!r}); a {what} was expected"
        )


def check_format(payload: Any, path: str | os.PathLike, expected: str, version: int) -> None:
    """Check the ``format`` and ``version`` keys of a loaded torch file.

    :raises CheckpointError: "not a checkpoint" (saying what the file is, and what reads it,
        when it is another of the toolkit's files, :data:`FORMATS`) or "unsupported version".
    """
    what = FORMATS.get(expected, expected)
    found = payload.get("format") if isinstance(payload, dict) else None
    if found != expected:
        if found in FORMATS:
            raise CheckpointError(f"{path} is {FORMATS[found]}; it is not {what}")
        raise CheckpointError(
            f"{path} is not a checkpoint of this toolkit: no format {expected!r} in it "
            f"({what} was expected)"
        )
    if payload.get("version") != version:
        raise CheckpointError(
            f"{path} has unsupported version {payload.get('version')!r} of {expected!r}; "
            f"this reader knows version {version}"
        )


def load_torch_file(
    path: str | os.PathLike, what: str, map_location: str | torch.device = "cpu"
) -> Any:
    """``torch.load(path, weights_only=True)`` with one-line errors.

    :param what: the kind of file expected, for the messages (e.g. "hprnnpb checkpoint").
    :raises FileNotFoundError: if there is no such file.
    :raises CheckpointError: for anything that is not a readable torch file of plain data;
        a pickle that would build Python objects is refused without running it.
    """
    path = Path(path)
    if not path.is_file():
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file")
        raise CheckpointError(f"{path} is not a file (a {what} was expected)")
    _sniff(path, what)
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as exc:
        reason = _unpickler_reason(exc)
        if "GLOBAL" in reason.upper() and "unsupported" in reason.lower():
            raise CheckpointError(
                f"{path} is refused as a {what}: it holds pickled Python objects beyond "
                f"plain data ({reason}); nothing in it was run"
            ) from None
        raise CheckpointError(f"{path} is not a readable {what}: {reason}") from None
    except (RuntimeError, zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise CheckpointError(f"{path} is not a readable {what}: {one_line(exc)}") from None
    except Exception as exc:  # anything else torch's reader raises on a damaged file
        raise CheckpointError(
            f"{path} is not a readable {what}: {type(exc).__name__}: {one_line(exc)}"
        ) from None

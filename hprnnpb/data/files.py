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

__all__ = ["load_torch_file"]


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

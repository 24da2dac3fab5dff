"""The package's exceptions for bad files (each a ``ValueError``)."""

from __future__ import annotations

__all__ = ["CheckpointError", "DatasetError"]


class CheckpointError(ValueError):
    """A file that is not an hprnnpb checkpoint, a damaged one, or one that does not fit."""


class DatasetError(ValueError):
    """A dataset file or object that does not follow the layout."""

"""The ``hprnnpb`` command (train, recognize, predict). May import all of hprnnpb and
hpcommon."""

from hprnnpb.cli.main import build_parser, main

__all__ = ["build_parser", "main"]

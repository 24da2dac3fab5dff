"""Dwell timing (re-exported from :mod:`hprnnpb.inference.timing`)."""

from hprnnpb.inference.timing import *  # noqa: F403

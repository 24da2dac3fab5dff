"""Online recognition (re-exported from :mod:`hprnnpb.inference.online`)."""

from hprnnpb.inference.online import *  # noqa: F403

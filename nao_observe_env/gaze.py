"""The gaze-invariant frame (re-exported from :mod:`nao_observe_env.geometry.gaze`)."""

from nao_observe_env.geometry.gaze import *  # noqa: F403

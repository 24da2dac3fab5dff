"""The motion primitives (re-exported from :mod:`nao_observe_env.geometry.primitives`)."""

from nao_observe_env.geometry.primitives import *  # noqa: F403

"""Tracking policies (re-exported from :mod:`nao_observe_env.policies.tracking`)."""

from nao_observe_env.policies.tracking import *  # noqa: F403

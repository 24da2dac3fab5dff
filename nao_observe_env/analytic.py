"""Analytic observations (re-exported from :mod:`nao_observe_env.geometry.analytic`)."""

from nao_observe_env.geometry.analytic import *  # noqa: F403

"""A simulated NAO observing another NAO move a coloured ball (PyBullet + Gymnasium).

Importing the package registers the Gymnasium ids in :data:`ENV_IDS` (Gymnasium 1.x does not
load plugin entry points); ``gym.make("nao_observe_env:NaoObserve-v0")`` imports it for you.
The layers (``docs/architecture.md``): :mod:`~nao_observe_env.geometry` (NumPy only: the
camera, kinematics, layout, movements, episodes), :mod:`~nao_observe_env.sim` (PyBullet),
:mod:`~nao_observe_env.vision` (OpenCV), :mod:`~nao_observe_env.envs` (the env and its
registration), :mod:`~nao_observe_env.wrappers` (the forward model in the loop),
:mod:`~nao_observe_env.policies`, :mod:`~nao_observe_env.training` and
:mod:`~nao_observe_env.cli`.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from nao_observe_env.envs.registration import (
    ENV_IDS,
    ENV_KWARGS,
    MAX_EPISODE_STEPS,
    TRACKING_KWARGS,
    register_envs,
)

try:  # one version for the whole distribution: pyproject reads hprnnpb.__version__
    __version__ = version("hprnnpb")
except PackageNotFoundError:  # pragma: no cover - running from a source tree, uninstalled
    __version__ = "0+unknown"

__all__ = ["ENV_IDS", "ENV_KWARGS", "MAX_EPISODE_STEPS", "TRACKING_KWARGS", "__version__"]

register_envs()

"""A simulated NAO observing another NAO move a coloured ball (PyBullet + Gymnasium).

Importing the package registers the Gymnasium ids in :data:`ENV_IDS` (Gymnasium 1.x does not
load plugin entry points); ``gym.make("nao_observe_env:NaoObserve-v0")`` imports it for you.
The pure-numpy modules (:mod:`~nao_observe_env.primitives`, :mod:`~nao_observe_env.camera`,
:mod:`~nao_observe_env.layout`, :mod:`~nao_observe_env.analytic`) import no simulator.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium.envs.registration import WrapperSpec

__all__ = ["ENV_IDS", "ENV_KWARGS", "MAX_EPISODE_STEPS"]

#: Registered ids, each with its default constructor keywords.
ENV_KWARGS: dict[str, dict[str, Any]] = {
    "NaoObserve-v0": {},
    "NaoObserveOccluded-v0": {"occlusion": "random"},
}
#: Every registered id (tests are parametrised over this).
ENV_IDS: tuple[str, ...] = tuple(ENV_KWARGS)
#: Step cap at registration (Gymnasium's ``TimeLimit``), only a backstop: the env truncates
#: itself when the presenter finishes its loops (399 steps for one "paper" loop at dt 0.2, 79
#: for one "smooth" loop), and ``loops`` / ``dt`` / ``speed`` change that length, so a cap
#: tied to one setting would silently cut the others. 100000 steps (250 paper loops) is far
#: above any setting in use. (The env cannot warn about a shorter cap: ``gym.make`` gives the
#: unwrapped env a spec without one.)
MAX_EPISODE_STEPS = 100_000

#: The registered ids' env checker (Gymnasium's, robust to a failed first call; see
#: :mod:`nao_observe_env.env_checker`).
_CHECKER = WrapperSpec("PassiveChecker", "nao_observe_env.env_checker:PassiveChecker", {})

for _env_id, _kwargs in ENV_KWARGS.items():
    if _env_id not in gymnasium.registry:
        gymnasium.register(
            id=_env_id,
            entry_point="nao_observe_env.env:NaoObserveEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=_kwargs,
            disable_env_checker=True,
            additional_wrappers=(_CHECKER,),
        )

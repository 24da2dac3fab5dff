"""The registered ids' passive env checker: Gymnasium's, made to survive a failed first call.

Gymnasium's :class:`~gymnasium.wrappers.PassiveEnvChecker` marks its first ``reset`` as
checked before running it; when that reset raises (bad ``options``, say), the next
successful ``reset`` skips the check and the first ``step`` then crashes inside the checker
(``TypeError: cannot unpack non-iterable NoneType object``), so only a new env recovers.
:class:`PassiveChecker` runs the same checks but forgets a check that raised, so a failed
call leaves the env as usable as before it. The registered ids use it in place of
Gymnasium's (``disable_env_checker=True`` plus this wrapper); asking ``gym.make`` for
``disable_env_checker=False`` adds Gymnasium's own checker on top again.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.wrappers import PassiveEnvChecker

__all__ = ["PassiveChecker"]


class PassiveChecker(PassiveEnvChecker, gym.utils.RecordConstructorArgs):
    """:class:`~gymnasium.wrappers.PassiveEnvChecker` that re-checks after a failed call."""

    #: The spec records this wrapper (not ``disable_env_checker=False``), so ``gym.make(spec)``
    #: rebuilds it.
    spec = gym.Wrapper.spec

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        PassiveEnvChecker.__init__(self, env)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        first = not self.checked_reset
        try:
            return super().reset(seed=seed, options=options)
        except Exception:
            if first:
                self.checked_reset = False  # run the check again on the next reset
            raise

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        first = not self.checked_step
        try:
            return super().step(action)
        except Exception:
            if first:
                self.checked_step = False
            raise

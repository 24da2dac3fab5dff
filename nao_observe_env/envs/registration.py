"""The registered Gymnasium ids, each with its default settings, and their registration."""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium.envs.registration import WrapperSpec

from nao_observe_env.geometry.family import member_names

__all__ = [
    "ENV_IDS",
    "ENV_KWARGS",
    "MAX_EPISODE_STEPS",
    "TRACKING_KWARGS",
    "TRACKING_LONG_KWARGS",
    "TRACKING_LONG_MEMBERS",
    "register_envs",
]

#: ``NaoObserveTrackingLong-v0``'s movements: 100 held-out members of the ``mixed`` movement
#: family (seeds 2000-2099, the test range of :data:`~nao_observe_env.geometry.family.
#: SEED_RANGES`), none of them in any forward model's training data; each episode draws one.
TRACKING_LONG_MEMBERS: tuple[str, ...] = member_names("mixed", 100, use="test")

#: Registered ids, each with its default constructor keywords.
ENV_KWARGS: dict[str, dict[str, Any]] = {
    "NaoObserve-v0": {},
    "NaoObserveOccluded-v0": {"occlusion": "random"},
    # Predictive tracking (see TRACKING_KWARGS): fast enough that a reactive head lags, and
    # the screen hides the ball once in every loop.
    "NaoObserveTracking-v0": {
        "timing": "smooth",
        "speed": 3.0,
        "loops": 4,
        "occlusion": "per_loop",
    },
    # Predictive tracking through long occlusions, on movements no forward model was trained
    # on (see TRACKING_LONG_KWARGS).
    "NaoObserveTrackingLong-v0": {
        "timing": "smooth",
        "speed": 3.0,
        "loops": 4,
        "occlusion": "per_loop_long",
        "primitives": TRACKING_LONG_MEMBERS,
    },
}
#: Why ``NaoObserveTracking-v0`` is set as it is (measured, noise-free, head still): at speed
#: 3 the smooth timing moves the ball by up to 3.4 deg a step (cosine) and 2.1 deg (square)
#: as seen from the camera, against 1.15 and 0.69 at speed 1, so a head that only reacts to
#: the last frame lags by at least 2 deg at the fastest point of every curve; a loop lasts
#: 5.3 s (27 steps), an episode 4 loops (21 s, 107 steps), and ``"per_loop"`` hides the ball
#: for 20-35 % of every loop (shortened where the ball would leave the screen's cover).
TRACKING_KWARGS = ENV_KWARGS["NaoObserveTracking-v0"]
#: ``NaoObserveTrackingLong-v0``: the same speed and loops as ``NaoObserveTracking-v0``, but
#: the screen hides the ball for 2-4 s once in every 5.4 s loop (``"per_loop_long"``: 37-74 %
#: of a loop, shortened only where the ball would sweep out from behind the screen), and each
#: episode's movement is one of :data:`TRACKING_LONG_MEMBERS`, held-out members of the movement
#: family that no forward model was trained on. The wrapper's default forward model for it is
#: the family model pretrained at the tracking speed (``forward_family_tracking.pt``), which
#: serves new movements without ``allow_new_primitives``. (Until the family was shipped the
#: id drew the paper's circle, one movement, which a memory policy can learn by heart.)
TRACKING_LONG_KWARGS = ENV_KWARGS["NaoObserveTrackingLong-v0"]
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
#: :mod:`nao_observe_env.envs.checker`).
_CHECKER = WrapperSpec("PassiveChecker", "nao_observe_env.envs.checker:PassiveChecker", {})


def register_envs() -> None:
    """Register every id of :data:`ENV_KWARGS` with Gymnasium (once; later calls do nothing)."""
    for env_id, kwargs in ENV_KWARGS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="nao_observe_env.envs.env:NaoObserveEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs=kwargs,
                disable_env_checker=True,
                additional_wrappers=(_CHECKER,),
            )

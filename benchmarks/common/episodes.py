"""The tracking episodes and metrics live in :mod:`nao_observe_env.policies.episodes` (the
training's learning curves use them too); re-exported here for the benchmarks, with the first
seed of the tracking ids' development episodes."""

from nao_observe_env.policies.episodes import ON_TARGET, metrics, run_episode

__all__ = ["DEV_FIRST_SEED", "ON_TARGET", "metrics", "run_episode"]

#: The first seed of the tracking ids' development episodes (for choosing anything, where
#: ``benchmarks.tracking``'s test episodes start at 30000): seeds 20100-20299 have chosen
#: settings already (``docs/results/design_notes.md``).
DEV_FIRST_SEED = 20_100

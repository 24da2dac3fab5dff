"""The tracking episodes and metrics live in :mod:`nao_observe_env.policies.episodes` (the
training's learning curves use them too); re-exported here for the benchmarks."""

from nao_observe_env.policies.episodes import ON_TARGET, metrics, run_episode

__all__ = ["ON_TARGET", "metrics", "run_episode"]

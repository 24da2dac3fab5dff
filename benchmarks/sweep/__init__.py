"""Seed and hyperparameter sweeps as Ray Tune trials (``python -m benchmarks.sweep``). May
import benchmarks.common, benchmarks.paper, hprnnpb, nao_observe_env, hpcommon."""

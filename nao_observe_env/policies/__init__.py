"""Tracking-head policies, the envs they expect and the shipped policies. May import:
nao_observe_env.geometry, .envs, .wrappers, hpcommon (and SB3); not hprnnpb itself."""

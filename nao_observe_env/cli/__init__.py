"""The ``nao-observe`` command. May import all of nao_observe_env, hprnnpb and hpcommon."""

from nao_observe_env.cli.main import main

__all__ = ["main"]

"""``python -m nao_observe_env.cli``: the ``nao-observe`` command without its entry point."""

from nao_observe_env.cli.main import main

raise SystemExit(main())

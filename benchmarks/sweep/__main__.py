"""``python -m benchmarks.sweep``."""

from benchmarks.sweep.main import main

raise SystemExit(main())

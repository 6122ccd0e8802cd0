"""``python -m benchmarks.perf``: see :mod:`benchmarks.perf`."""

from benchmarks.perf.run import main

raise SystemExit(main())

"""Run the ``rigkit`` command line: ``python -m rigkit``."""

from rigkit.cli.main import main

raise SystemExit(main())

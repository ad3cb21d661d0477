"""The command line as a module: ``python -m tscbench ARGS`` runs :func:`tscbench.cli.main` and exits
with its status (the same as the ``tscbench`` console script)."""

from .cli import main

raise SystemExit(main())

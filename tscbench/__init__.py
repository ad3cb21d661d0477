"""The ``tscbench`` command line (the top layer). Each subcommand imports its stack lazily."""

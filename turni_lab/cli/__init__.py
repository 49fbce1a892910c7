"""Entry points of the ``turni`` command line; each subcommand lives in its own module."""

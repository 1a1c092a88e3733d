"""``python -m liquidplay``: the same command line as the ``liquidplay`` script."""

from liquidplay.cli import run

run()

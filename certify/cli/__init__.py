"""The ``certify`` command line.

- :mod:`~certify.cli.commands`: the argument parser and one handler per verb;
- :mod:`~certify.cli.display`: terminal output and atomic file writes.
"""

from certify.cli.commands import DEMO_EXAMPLE, build_parser, main, main_exit

__all__ = ["DEMO_EXAMPLE", "build_parser", "main", "main_exit"]

"""The ``certify`` command line.

- :mod:`~certify.cli.parser`: the argument parser, one function per verb;
- :mod:`~certify.cli.commands`: one handler per verb, and :func:`main`;
- :mod:`~certify.cli.display`: terminal tables, progress and the run and check summaries.
"""

from certify.cli.commands import HANDLERS, main, main_exit
from certify.cli.parser import DEMO_EXAMPLE, build_parser

__all__ = ["DEMO_EXAMPLE", "HANDLERS", "build_parser", "main", "main_exit"]

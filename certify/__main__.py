"""``python -m certify``: the same as the ``certify`` command."""

from certify.cli import main_exit

main_exit()

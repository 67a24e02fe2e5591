"""``python -m qsatnet``: the command line."""

from qsatnet.cli import entry

entry()

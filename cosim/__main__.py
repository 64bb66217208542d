"""``python -m cosim`` = the ``cosim`` command."""
from cosim.cli import entry

entry()

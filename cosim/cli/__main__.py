"""``python -m cosim.cli`` = the ``cosim`` command."""
from cosim.cli import entry

entry()

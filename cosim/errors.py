"""Error kinds the CLI maps to exit codes (docs/design.md, Contracts)."""


class InputError(Exception):
    """Bad input: a one-line message naming the file, key or value. Exit code 2."""


class SimulationFailed(Exception):
    """The simulation failed part-way; results so far are written. Exit code 1."""

"""What the master and a signal handler (``cosim run``'s) tell each other about interrupts."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

__all__ = ["holding_interrupts", "interrupts_held", "note_interrupt"]

#: reasons noted by signal handlers: a signal raised inside an FMU's Python code surfaces as a
#: failed FMI call of that FMU, which is then reported as the interrupt it was
_INTERRUPTS: list[str] = []

#: > 0 while the master updates its step count, its recorder and its components' counts together
#: (the C loop's write-back): a KeyboardInterrupt raised in between would leave them disagreeing
_HOLD = [0]


def note_interrupt(reason: str) -> None:
    """Called by a signal handler before it raises KeyboardInterrupt."""
    _INTERRUPTS.append(reason)


@contextmanager
def holding_interrupts() -> Iterator[None]:
    """A handler that honours :func:`interrupts_held` raises its KeyboardInterrupt only after this
    block."""
    _HOLD[0] += 1
    try:
        yield
    finally:
        _HOLD[0] -= 1


def interrupts_held() -> bool:
    return _HOLD[0] > 0

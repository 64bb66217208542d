"""The codes of a scan's phase signal (``controller.scan.phase``, docs/interfaces.md): what the
controller writes and the run's metrics read (an FMU's resources carry this module)."""

__all__ = ["PHASE_FREE", "PHASE_CONTACT", "PHASE_SLIDING", "PHASE_WITHDRAWAL"]

#: free space (the approach), contact transition, sliding, withdrawal
PHASE_FREE, PHASE_CONTACT, PHASE_SLIDING, PHASE_WITHDRAWAL = 0, 1, 2, 3

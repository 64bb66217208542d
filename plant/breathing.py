"""Respiration: the tissue surface's displacement along its outward normal (docs/design.md, A
breathing patient).

Breath ``k`` starts at ``t_k`` (``t_0`` the run's start), lasts ``T_k = 1 / (f (1 + sigma_f e_k))``
and lifts the surface by up to ``A_k = A (1 + sigma_A n_k)`` (m, peak to peak)::

    s(t) = A_k (1 - cos(2 pi (t - t_k) / T_k)) / 2,   t_k <= t < t_k + T_k

with ``f`` = ``tissue.breathing_rate`` (Hz), ``A`` = ``tissue.breathing_amplitude`` (m),
``sigma_f``, ``sigma_A`` the breath-to-breath jitters (``tissue.breathing_rate_jitter``,
``tissue.breathing_amplitude_jitter``, relative standard deviations) and ``e_k``, ``n_k`` standard
normals from ``tissue.breathing_seed`` (NumPy's PCG64), each clipped to +-3 so that a breath stays
positive. The surface rests at exhalation (``s = 0``, ``s_dot = 0``) between breaths, so ``s`` and
its rate are continuous. The schedule is a pure function of the parameters: a restored plant
breathes identically without any state of its own.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

__all__ = ["Breathing", "STILL"]

#: the displacement (m) and its rate (m/s) of a surface that does not move
STILL = (0.0, 0.0)

#: breaths drawn per extension of the schedule
_BLOCK = 64
#: normals are clipped to this many standard deviations (a period or amplitude stays positive)
_CLIP = 3.0


class Breathing:
    """The surface displacement ``s(t)`` (m, along the outward normal) and its rate (m/s) of the
    module docstring; ``amplitude_m = 0`` is a still patient."""

    def __init__(self, amplitude_m: float = 0.0, rate_hz: float = 0.25, rate_jitter: float = 0.0,
                 amplitude_jitter: float = 0.0, seed: int = 0, t0: float = 0.0):
        self.amplitude_m = float(amplitude_m)
        self.rate_hz = float(rate_hz)
        self.rate_jitter = float(rate_jitter)
        self.amplitude_jitter = float(amplitude_jitter)
        self.on = self.amplitude_m > 0.0 and self.rate_hz > 0.0
        self._rng = np.random.Generator(np.random.PCG64(int(seed)))
        self._starts = [float(t0)]      # t_k; the last entry is where the next breath starts
        self._periods: list[float] = []
        self._amplitudes: list[float] = []
        # the breath the last call fell in: (t_k, t_k + T_k, 2 pi / T_k, A_k); a step reads the
        # surface twice, and some thousand times within one breath
        self._breath = (math.inf, -math.inf, 0.0, 0.0)

    def _extend(self) -> None:
        e = np.clip(self._rng.standard_normal((_BLOCK, 2)), -_CLIP, _CLIP)
        for ef, ea in e:
            period = 1.0 / (self.rate_hz * max(1.0 + self.rate_jitter * ef, 0.1))
            self._periods.append(period)
            self._amplitudes.append(self.amplitude_m * max(1.0 + self.amplitude_jitter * ea, 0.0))
            self._starts.append(self._starts[-1] + period)

    def at(self, t: float) -> tuple[float, float]:
        """``(s, s_dot)``: the displacement (m) and its rate (m/s) at time ``t`` (s)."""
        t_k, t_end, w, amplitude = self._breath
        if not t_k <= t < t_end:
            if not self.on or t <= self._starts[0]:
                return STILL
            while t >= self._starts[-1]:
                self._extend()
            k = bisect.bisect_right(self._starts, t) - 1
            period, amplitude = self._periods[k], self._amplitudes[k]
            w = 2.0 * math.pi / period
            t_k = self._starts[k]
            self._breath = (t_k, self._starts[k + 1], w, amplitude)
        phase = w * (t - t_k)
        return 0.5 * amplitude * (1.0 - math.cos(phase)), 0.5 * amplitude * w * math.sin(phase)

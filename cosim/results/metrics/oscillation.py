"""Sustained oscillation of the force error in the evaluation window.

An unstable force loop in a co-simulation rarely diverges: it settles on a limit cycle whose RMS
error can look like sensor noise. These metrics make the cycle visible:

``force_error_dominant_frequency_Hz`` (Hz)
    The frequency of the largest peak of the amplitude spectrum of ``e = F_e - F_d`` over the
    evaluation window (mean removed, Hann window, frequencies above 1/T_window).
``force_error_oscillation_amplitude_N`` (N)
    The amplitude of that spectral peak (a sine of amplitude A reads A): the size of the cycle.
``force_error_sign_change_rate_Hz`` (1/s)
    Sign changes of ``e`` per second, counted with a hysteresis of ``SIGN_HYSTERESIS_N`` so that
    noise around zero does not count; twice the frequency of a sustained oscillation larger than
    the hysteresis.
"""
from __future__ import annotations

import numpy as np

from cosim.results.metrics.signals import RunSignals

__all__ = ["SIGN_HYSTERESIS_N", "compute", "oscillation_of", "sign_changes"]

#: N: the error must cross from below -h to above +h (or back) to count as a sign change
SIGN_HYSTERESIS_N = 0.1


def sign_changes(e: np.ndarray, h: float = SIGN_HYSTERESIS_N) -> int:
    """Number of crossings of ``e`` between ``<= -h`` and ``>= +h`` (N)."""
    state = 0
    n = 0
    for x in e:
        s = 1 if x >= h else (-1 if x <= -h else 0)
        if s and s != state:
            if state:
                n += 1
            state = s
    return n


def compute(run: RunSignals) -> dict[str, float | None]:
    """The oscillation metrics over the run's evaluation window (none without one)."""
    if run.window is None:
        return {}
    return oscillation_of(run.time[run.window], run.force_error[run.window])


def oscillation_of(time: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    """The oscillation metrics of the samples ``time`` (s, uniform) and ``e`` (N); ``None`` where
    there are too few samples."""
    m: dict[str, float | None] = {"force_error_dominant_frequency_Hz": None,
                                  "force_error_oscillation_amplitude_N": None,
                                  "force_error_sign_change_rate_Hz": None}
    ok = np.isfinite(e)
    time, e = time[ok], e[ok]
    if time.size < 8:
        return m
    span = float(time[-1] - time[0])
    if span <= 0:
        return m
    dt = span / (time.size - 1)
    x = e - np.mean(e)
    w = np.hanning(x.size)
    spec = np.abs(np.fft.rfft(x * w)) * 2.0 / np.sum(w)
    freq = np.fft.rfftfreq(x.size, dt)
    band = freq > 1.0 / span
    if band.any():
        i = int(np.flatnonzero(band)[np.argmax(spec[band])])
        m["force_error_dominant_frequency_Hz"] = float(freq[i])
        m["force_error_oscillation_amplitude_N"] = float(spec[i])
    m["force_error_sign_change_rate_Hz"] = sign_changes(e) / span
    return m

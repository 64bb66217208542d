"""6-axis force/torque sensor model: white noise, drifting zero offset, first-order low-pass.

Per communication step of length h (s), for each of the 6 channels (Fx, Fy, Fz, Tx, Ty, Tz)::

    offset  += drift_rate * sqrt(h) * N(0, 1)          random walk (N/sqrt(s); N.m/sqrt(s) for torque)
    raw      = true + offset + noise_std * N(0, 1)      white noise (N; N.m for torque)
    measured = measured + (1 - exp(-2 pi f_c h)) (raw - measured)   if f_c > 0, else raw

The torque channels use the same ``noise_std`` and ``drift_rate`` numbers (in N.m) as the force
channels; the filter starts at the first raw sample (no start-up transient). The random stream is
NumPy's PCG64 seeded with ``sensor.seed``; its state, the offsets and the filter state are the
sensor state (:meth:`get_state` / :meth:`set_state`), so a restored plant measures identically.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.ops import PY

__all__ = ["FTSensor", "update"]


#: communication steps of random numbers drawn per refill (12 normals a step): drawing them in
#: blocks gives the same stream as 12 at a time (the Generator keeps no cache between calls)
_BLOCK_STEPS = 64


_NO_NORMALS = [0.0] * 12


def update(true6, offset, out, w, dr, ns, alpha, first, active: bool, filtered: bool, o=PY):
    """One step of the sensor model (module docstring), on floats or CasADi symbols:
    ``(offset, measured)`` after the step, from the true channels ``true6``, the offsets and
    measured channels before it, the step's 12 standard normals ``w`` (6 for the random walk, 6 for
    the white noise), ``dr = drift_rate sqrt(h)``, ``ns = noise_std``, the filter gain ``alpha``
    and ``first`` (1.0 on the first sample: no filter state yet). ``active`` (noise or drift) and
    ``filtered`` (a cut-off set) are the sensor's fixed configuration."""
    if active:
        offset = [offset[i] + dr * w[i] for i in range(6)]
        raw = [true6[i] + offset[i] + ns * w[6 + i] for i in range(6)]
    else:
        offset = [offset[i] for i in range(6)]
        raw = [true6[i] for i in range(6)]
    if not filtered:
        return offset, raw
    direct = o.if_else(first != 0.0, 1.0, o.if_else(alpha == 1.0, 1.0, 0.0))
    return offset, [o.if_else(direct != 0.0, raw[i], out[i] + alpha * (raw[i] - out[i]))
                    for i in range(6)]


class FTSensor:
    """Noise/drift/low-pass model of a 6-axis F/T sensor (see module docstring)."""

    def __init__(self, noise_std: float = 0.0, drift_rate: float = 0.0, cutoff: float = 0.0,
                 seed: int = 0):
        self.noise_std = float(noise_std)
        self.drift_rate = float(drift_rate)
        self.cutoff = float(cutoff)
        self.rng = np.random.Generator(np.random.PCG64(int(seed)))
        self.offset = [0.0] * 6
        self.out = [0.0] * 6
        self.started = False
        self._h = None
        self._alpha = 1.0
        self._sqrt_h = 0.0
        self.active = self.noise_std > 0.0 or self.drift_rate > 0.0
        # random numbers drawn ahead: _buf[_k:] is the rest of the block drawn from state _buf_state
        self._buf = []
        self._k = 0
        self._buf_state = self.rng.bit_generator.state

    def _refill(self) -> None:
        self._buf_state = self.rng.bit_generator.state
        self._buf = self.rng.standard_normal(12 * _BLOCK_STEPS).tolist()
        self._k = 0

    def step_inputs(self, h: float) -> tuple:
        """Advance the sensor's random stream by one step of h (s) and return what
        :func:`update` needs besides the true wrench: ``(offset, out, normals, dr, noise_std,
        alpha, first)``; hand its result to :meth:`commit`."""
        return (self.offset, self.out, *self.step_noise(h))

    def step_noise(self, h: float) -> tuple:
        """:meth:`step_inputs` without the sensor's state (``offset``, ``out``): ``(normals, dr,
        noise_std, alpha, first)``."""
        if h != self._h:
            self._h = h
            self._sqrt_h = math.sqrt(h) if h > 0.0 else 0.0
            self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff * h) if self.cutoff > 0.0 else 1.0
        if self.active:
            k = self._k
            if k >= len(self._buf):
                self._refill()
                k = 0
            self._k = k + 12
            w = self._buf[k:k + 12]
        else:
            w = _NO_NORMALS
        return (w, self.drift_rate * self._sqrt_h, self.noise_std, self._alpha,
                0.0 if self.started else 1.0)

    def commit(self, offset, out) -> None:
        """Take the step's result of :func:`update` (offsets and measured channels)."""
        self.offset = offset
        self.out = out
        self.started = True

    @property
    def config(self) -> tuple:
        """``(active, filtered)``: noise or drift on, a cut-off set (:func:`update`'s fixed part)."""
        return self.active, self.cutoff > 0.0

    def measure(self, true6, h: float) -> list[float]:
        """Advance the sensor by h (s) and return the 6 measured channels for true values true6."""
        offset, out = update(true6, *self.step_inputs(h), *self.config)
        self.commit(offset, out)
        return out

    def get_state(self):
        # the random stream's position: the block's start state and how far into it we are
        return ((self._buf_state, self._k, len(self._buf)), list(self.offset), list(self.out),
                self.started)

    def set_state(self, state) -> None:
        (buf_state, k, n), offset, out, started = state
        self.rng.bit_generator.state = buf_state
        if n:  # redraw the same block, continue at the same place
            self._refill()
        else:
            self._buf, self._buf_state = [], buf_state
        self._k = k
        self.offset = list(offset)
        self.out = list(out)
        self.started = started

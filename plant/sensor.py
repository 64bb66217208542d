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

__all__ = ["FTSensor"]


#: communication steps of random numbers drawn per refill (12 normals a step): drawing them in
#: blocks gives the same stream as 12 at a time (the Generator keeps no cache between calls)
_BLOCK_STEPS = 64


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

    def measure(self, true6, h: float) -> list[float]:
        """Advance the sensor by h (s) and return the 6 measured channels for true values true6."""
        if h != self._h:
            self._h = h
            self._sqrt_h = math.sqrt(h) if h > 0.0 else 0.0
            self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff * h) if self.cutoff > 0.0 else 1.0
        if self.active:
            k = self._k
            if k >= len(self._buf):
                self._refill()
                k = 0
            w = self._buf
            self._k = k + 12
            dr = self.drift_rate * self._sqrt_h
            ns = self.noise_std
            o0, o1, o2, o3, o4, o5 = self.offset
            w0, w1, w2, w3, w4, w5, n0, n1, n2, n3, n4, n5 = w[k:k + 12]
            o0 += dr * w0
            o1 += dr * w1
            o2 += dr * w2
            o3 += dr * w3
            o4 += dr * w4
            o5 += dr * w5
            self.offset = [o0, o1, o2, o3, o4, o5]
            t0, t1, t2, t3, t4, t5 = true6
            raw = (t0 + o0 + ns * n0, t1 + o1 + ns * n1, t2 + o2 + ns * n2,
                   t3 + o3 + ns * n3, t4 + o4 + ns * n4, t5 + o5 + ns * n5)
        else:
            raw = true6
        if not self.started or self._alpha == 1.0:
            self.out = list(raw)
            self.started = True
        else:
            a = self._alpha
            o0, o1, o2, o3, o4, o5 = self.out
            r0, r1, r2, r3, r4, r5 = raw
            self.out = [o0 + a * (r0 - o0), o1 + a * (r1 - o1), o2 + a * (r2 - o2),
                        o3 + a * (r3 - o3), o4 + a * (r4 - o4), o5 + a * (r5 - o5)]
        return self.out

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

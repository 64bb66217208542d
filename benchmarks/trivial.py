"""The trivial block of the master-overhead benchmark (also the simplest block of the tests)."""
from __future__ import annotations

from cosim.block import Block, Variable


class Integrator(Block):
    """x' = u + k * x; output y = x (no feedthrough). The trivial FMU of the overhead benchmark."""

    model_name = "Integrator"
    description = "first-order integrator x' = u + k x, y = x"

    def __init__(self):
        super().__init__([
            Variable("k", "parameter", start=0.0, unit="1/s", description="self-feedback gain"),
            Variable("x0", "parameter", start=0.0, description="initial state"),
            Variable("u", "input", start=0.0, description="input"),
            Variable("y", "output", description="state x", depends_on=()),
        ])
        self._iu, self._iy = self.vr["u"], self.vr["y"]

    def initialize(self, t0):
        self.values[self._iy] = self.param("x0")

    def step(self, t, h):
        v = self.values
        v[self._iy] += h * (v[self._iu] + self.param("k") * v[self._iy])



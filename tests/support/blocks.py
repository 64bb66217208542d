"""Test blocks: tiny blocks for master, fault and FMU tests (no physics of the product)."""
from __future__ import annotations

from cosim.block import Block, BlockError, Variable, real_vector


class Gain(Block):
    """y = g * u: direct feedthrough (used to build algebraic loops in tests)."""

    model_name = "Gain"
    description = "static gain y = g u"

    def __init__(self):
        super().__init__([
            Variable("g", "parameter", start=1.0, description="gain"),
            Variable("u", "input", start=0.0, description="input"),
            Variable("y", "output", description="g * u", depends_on=("u",)),
        ])

    def initialize(self, t0):
        self.step(t0, 0.0)

    def step(self, t, h):
        self.values[2] = self.values[0] * self.values[1]


class Failing(Block):
    """An integrator that raises once time reaches ``fail_at`` (tests of failed runs)."""

    model_name = "Failing"
    description = "fails at a given time"

    def __init__(self):
        super().__init__([
            Variable("fail_at", "parameter", start=1.0, unit="s", description="time of failure"),
            Variable("u", "input", start=0.0, description="input"),
            Variable("y", "output", description="integral of u", depends_on=()),
        ])

    def step(self, t, h):
        if t + h > self.values[0] + 1e-12:
            raise ValueError(f"Failing: deliberate failure at t={t:g} (fail_at={self.values[0]:g})")
        self.values[2] += h * self.values[1]


class VectorIntegrator(Block):
    """Three integrators: y[i]' = u[i] (vector connections ``[*]`` in tests)."""

    model_name = "VectorIntegrator"
    description = "y' = u, 3 components"

    def __init__(self):
        super().__init__(real_vector("y0", 3, "parameter", "1", "initial state")
                         + real_vector("u", 3, "input", "1", "input")
                         + real_vector("y", 3, "output", "1", "state", depends_on=()))

    def initialize(self, t0):
        self.values[6:9] = self.values[0:3]

    def step(self, t, h):
        v = self.values
        for i in range(3):
            v[6 + i] += h * v[3 + i]


class Keeper(Block):
    """y = u, keeping each input's float object: ``changed`` counts the kept floats whose value is
    no longer the one they had when kept (a writer of the inputs that changed a float in place
    that the block still holds)."""

    model_name = "Keeper"
    description = "passes u through and keeps every input float it was given"

    def __init__(self):
        super().__init__([
            Variable("u", "input", start=0.0, description="input"),
            Variable("y", "output", description="the last input", depends_on=()),
            Variable("changed", "output", description="kept inputs whose value changed", depends_on=()),
        ])
        self.kept = []

    def step(self, t, h):
        v = self.values
        u = v[0]
        self.kept.append((u, float.hex(u)))
        v[1] = float(u)
        v[2] = float(sum(1 for x, text in self.kept if float.hex(x) != text))


class Faulty(Block):
    """An integrator y' = u that misbehaves from ``fail_at`` on (fault-handling tests).

    ``fault`` (String): ``raise`` (do_step raises), ``nan`` / ``inf`` (output becomes NaN / inf),
    ``hang`` (do_step never returns: short sleeps in a loop), ``spin`` (busy loop), ``hang_init``
    (initialisation never returns), ``swallow`` (0.6 s of sleeps that swallow any Exception),
    ``exit`` (the process ends at once: ``os._exit(70)``), ``segfault`` (reads address 0),
    ``none``.
    """

    model_name = "Faulty"
    description = "integrator that raises, outputs NaN/inf or hangs from a given time"

    def __init__(self):
        super().__init__([
            Variable("fault", "parameter", "String", start="none", description="raise | nan | inf | hang | spin | hang_init | swallow | exit | segfault | none"),
            Variable("fail_at", "parameter", start=1.0, unit="s", description="time of the fault"),
            Variable("u", "input", start=0.0, description="input"),
            Variable("y", "output", description="integral of u (until the fault)", depends_on=()),
        ])

    def initialize(self, t0):
        import time

        if self.values[0] == "hang_init":       # hangs in exitInitializationMode
            while True:
                time.sleep(0.002)

    def step(self, t, h):
        import time

        v = self.values
        if t + h > v[1] + 1e-12:
            f = v[0]
            if f == "raise":
                raise RuntimeError(f"Faulty: deliberate failure at t={t:g}")
            if f == "nan":
                v[3] = float("nan")
                return
            if f == "inf":
                v[3] = float("inf")
                return
            if f == "hang":
                while True:
                    time.sleep(0.002)
            if f == "spin":
                while True:
                    pass
            if f == "exit":                     # a component that ends its host process
                import os

                os._exit(70)
            if f == "segfault":                 # a component that crashes its host process
                import ctypes

                ctypes.string_at(0)
            if f == "swallow":                  # 0.6 s of sleeps, catching whatever interrupts them
                end = time.perf_counter() + 0.6
                while time.perf_counter() < end:
                    try:
                        time.sleep(0.002)
                    except Exception:           # noqa: BLE001 - the careless block under test
                        pass
        v[3] += h * v[2]


class DampingServoCommand(Block):
    """A probe command with a viscous gain on the measured velocity, for passivity verdicts.

    Commands ``position_cmd = position`` (no spring) and
    ``velocity_cmd = (1 + beta) velocity + push`` (m/s, W), each element clipped to ``+-v_max``.
    On the probe plant's servo
    ``F = k_s (p_cmd - p) + d_s (v_cmd - v)`` that is a damper ``d_s beta`` plus a constant push
    ``d_s push``: ``beta < 0`` dissipates, ``beta > 0`` is negative damping, an active controller.
    """

    model_name = "DampingServoCommand"
    description = "velocity command (1 + beta) v + push: positive beta is negative damping"

    def __init__(self):
        super().__init__([
            Variable("beta", "parameter", start=-1.0, unit="1", description="velocity gain - 1"),
            Variable("v_max", "parameter", start=0.5, unit="m/s", description="command clip"),
            *real_vector("push", 3, "parameter", "m/s", "constant commanded velocity, W"),
            *real_vector("probe.position", 3, "input", "m", "probe tip position, W"),
            *real_vector("probe.velocity", 3, "input", "m/s", "probe tip velocity, W"),
            *real_vector("probe.position_cmd", 3, "output", "m", "commanded position, W", depends_on=()),
            *real_vector("probe.velocity_cmd", 3, "output", "m/s", "commanded velocity, W", depends_on=()),
        ])
        self._ip = self.vrs("probe.position[*]")
        self._iv = self.vrs("probe.velocity[*]")
        self._ipc = self.vrs("probe.position_cmd[*]")
        self._ivc = self.vrs("probe.velocity_cmd[*]")
        self._ipush = self.vrs("push[*]")

    def initialize(self, t0):
        self.step(t0, 0.0)

    def step(self, t, h):
        v = self.values
        b = 1.0 + v[self.vr["beta"]]
        vmax = v[self.vr["v_max"]]
        for ip, iv, ipc, ivc, ipu in zip(self._ip, self._iv, self._ipc, self._ivc, self._ipush):
            v[ipc] = v[ip]
            v[ivc] = max(-vmax, min(vmax, b * v[iv] + v[ipu]))

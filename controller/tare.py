"""The F/T reading's corrections before the controller uses it (docs/design.md, The probe's mass;
The F/T sensor and Franka's estimate).

* The load's weight: the probe below the sensor weighs ``sensor.load_mass g``, which the sensor
  reads along -z W; it is added back along +z W.
* A tare: a sensor's zero is not the zero of the force (an F/T sensor's tare error, the Panda's
  estimate's bias). Over the first ``sensor.tare_time`` seconds the controller holds the probe
  still in free space and averages the reading, less the load's weight, at its planner samples;
  from then on that average is taken off every reading. A constant bias goes completely; noise
  leaves its average's error (the filtered noise over the window), and a bias that changes with
  the pose or over time is left where it moved to.

The offset and the running sum live in the held state (:class:`controller.state.ControllerState`
``tare_sum``, ``tare_samples``, ``force_offset``), so a restored controller corrects alike.
"""
from __future__ import annotations

__all__ = ["Tare"]


class Tare:
    """The corrections of one controller: ``load_weight`` (N, along +z W) and a tare over the
    planner samples before ``t_end`` (s; ``t_end <= t0``: none)."""

    def __init__(self, load_weight: float, t_end: float, T: float):
        self.load_weight = float(load_weight)
        self.t_end = float(t_end)
        self._eps = 1e-9 * T

    def taring(self, tk: float) -> bool:
        """Whether the planner sample at ``tk`` (s) is one the tare averages over."""
        return tk < self.t_end - self._eps

    def correction(self, st) -> tuple[float, float, float]:
        """What is added to a reading (N, W): the load's weight less the tare's offset."""
        o = st.force_offset
        return (-o[0], -o[1], self.load_weight - o[2])

    def add(self, st, F) -> None:
        """Average the reading ``F`` (N, W, the load's weight added back) into the tare; the
        offset is the mean so far, so the last sample of the window leaves the whole average."""
        s = st.tare_sum
        s[0] += F[0]
        s[1] += F[1]
        s[2] += F[2]
        st.tare_samples += 1
        n = st.tare_samples
        st.force_offset = (s[0] / n, s[1] / n, s[2] / n)

"""6-axis force/torque sensor model a datasheet fills in: white noise, drifting zero offset,
first-order low-pass, constant bias, quantisation and a delay in whole samples.

Per plant step of length h (s), for each of the 6 channels c (Fx, Fy, Fz in N, Tx, Ty, Tz in N.m,
frame W)::

    offset   += drift_rate * sqrt(h) * N(0, 1)              random walk (N/sqrt(s); N.m/sqrt(s))
    raw       = true + offset + sigma_c * N(0, 1)            sigma: noise_std (force), torque_noise_std
    filtered += (1 - exp(-2 pi f_c h)) (raw - filtered)      if f_c > 0, else raw
    published = r_c * floor((filtered + bias_c) / r_c + 1/2) if r_c > 0 (the resolution), else filtered + bias_c
    measured(k) = published(k - d)                           d = delay in samples

The filter starts at the first sample's noise-free value ``true + offset``, where a filter that has
run before t0 has settled (no start-up transient, and no unfiltered noise in the first sample: the
Panda's 0.5 N estimate would read about 1 N at t0 otherwise), and the delay line starts full of the
first published sample, so a sensor at rest reads its rest value from t0. Noise, drift and
the filter (:func:`update`) run inside the Panda's compiled step kernel. The bias and the
quantisation (:func:`biased_quantised`) act on the filter's output, in the kernel too when the
sensor has no delay, else with the delay in Python (:meth:`FTSensor.publish`), and only when they
are set, so the filter's state is the unquantised value and a sensor without them measures what
the filter gives. The bias is added after the linear filter: the same as a bias before it, the
filter starting at its first sample.

Which numbers a sensor has: ``sensor.model`` names a class (:data:`MODELS`: ``custom``, the
values given and zero otherwise; ``ati-mini45``; ``franka-estimate``) whose values fill every
``sensor.*`` parameter left unset (Real NaN, ``sensor.delay`` -1); a value given overrides the
class (:func:`resolve`, docs/design.md, The F/T sensor and Franka's estimate).

The random stream is NumPy's PCG64 seeded with ``sensor.seed``; its state, the offsets, the
filter state and the delay line are the sensor state (:meth:`FTSensor.get_state` /
:meth:`FTSensor.set_state`), so a restored plant measures identically.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from cosim.ops import PY

__all__ = ["FTSensor", "biased_quantised", "MODELS", "SensorModel", "SensorSettings", "SETTINGS", "UNSET", "parameter_sources",
           "resolve", "update"]


#: communication steps of random numbers drawn per refill (12 normals a step): drawing them in
#: blocks gives the same stream as 12 at a time (the Generator keeps no cache between calls); a
#: restore draws its block again
_BLOCK_STEPS = 512


_NO_NORMALS = [0.0] * 12
#: the random block before the first refill
_NO_BLOCK = memoryview(np.empty(0))


def update(true6, offset, out, w, dr, ns, alpha, first, active: bool, filtered: bool, o=PY):
    """One step of the sensor's noise, drift and low-pass (module docstring), on floats or CasADi
    symbols: ``(offset, filtered)`` after the step, from the true channels ``true6``, the offsets
    and filtered channels before it, the step's 12 standard normals ``w`` (6 for the random walk,
    6 for the white noise), ``dr = drift_rate sqrt(h)``, ``ns`` the noise's standard deviations
    ``(force N, torque N.m)``, the filter gain ``alpha`` and ``first`` (1.0 on the first sample: no
    filter state yet). ``active`` (noise or drift) and ``filtered`` (a cut-off set) are the
    sensor's fixed configuration."""
    if active:
        offset = [offset[i] + dr * w[i] for i in range(6)]
        raw = [true6[i] + offset[i] + ns[0 if i < 3 else 1] * w[6 + i] for i in range(6)]
    else:
        offset = [offset[i] for i in range(6)]
        raw = [true6[i] for i in range(6)]
    if not filtered:
        return offset, raw
    # a filter that ran before t0 has settled on the noise-free value: its first sample is that
    settled = [true6[i] + offset[i] for i in range(6)] if active else raw
    return offset, [o.if_else(first != 0.0, settled[i],
                              o.if_else(alpha == 1.0, raw[i], out[i] + alpha * (raw[i] - out[i])))
                    for i in range(6)]


def biased_quantised(filtered, bias, resolution, quantised, o=PY) -> list:
    """The published channels of one sample before the delay (module docstring): the filtered
    channels plus ``bias`` (N, N m), rounded to ``resolution`` (N, N m) on the channels
    ``quantised`` marks (those whose resolution is above 0), on floats or CasADi symbols."""
    return [r * o.floor((x + b) / r + 0.5) if qz else x + b
            for x, b, r, qz in zip(filtered, bias, resolution, quantised)]


# -- the sensor's numbers: classes and their resolution ------------------------------------------
@dataclass(frozen=True)
class SensorSettings:
    """The numbers of one sensor (units in the names' docs, channels Fx, Fy, Fz, Tx, Ty, Tz)."""

    noise_std: float = 0.0                 #: N, white noise of the force channels
    torque_noise_std: float = 0.0          #: N.m, white noise of the torque channels
    drift_rate: float = 0.0                #: N/sqrt(s) (N.m/sqrt(s) for torque), zero-offset random walk
    cutoff: float = 0.0                    #: Hz, first-order low-pass; 0 = off
    force_bias: tuple = (0.0, 0.0, 0.0)    #: N, constant bias of Fx, Fy, Fz
    torque_bias: tuple = (0.0, 0.0, 0.0)   #: N.m, constant bias of Tx, Ty, Tz
    force_resolution: float = 0.0          #: N, quantisation step of the force channels; 0 = none
    torque_resolution: float = 0.0         #: N.m, quantisation step of the torque channels; 0 = none
    delay: int = 0                         #: plant steps between the measurement and its output


@dataclass(frozen=True)
class SensorModel:
    """A named sensor class: its values (``None``: the value of another setting, see
    :func:`resolve`) and, per setting, where the number comes from."""

    name: str
    description: str
    values: dict
    sources: dict


#: a parameter's name -> (SensorSettings field, element or None, unit)
SETTINGS = {
    "sensor.noise_std": ("noise_std", None, "N"),
    "sensor.torque_noise_std": ("torque_noise_std", None, "N.m"),
    "sensor.drift_rate": ("drift_rate", None, "N/s0.5"),
    "sensor.cutoff": ("cutoff", None, "Hz"),
    **{f"sensor.force_bias[{i + 1}]": ("force_bias", i, "N") for i in range(3)},
    **{f"sensor.torque_bias[{i + 1}]": ("torque_bias", i, "N.m") for i in range(3)},
    "sensor.force_resolution": ("force_resolution", None, "N"),
    "sensor.torque_resolution": ("torque_resolution", None, "N.m"),
    "sensor.delay": ("delay", None, "1"),
}

_ATI = ("ATI Industrial Automation, Mini45 F/T sensor, calibration SI-145-5 "
        "(www.ati-ia.com/products/ft/ft_models.aspx?id=Mini45)")
_FRANKA = ("libfranka RobotState O_F_ext_hat_K, the wrench estimated from the filtered external "
           "joint torque tau_ext_hat_filtered (include/franka/robot_state.h)")

MODELS = {
    "custom": SensorModel(
        "custom", "the values given; every other one 0 (the torque noise: the force's number in N.m)",
        {"noise_std": 0.0, "torque_noise_std": None, "drift_rate": 0.0, "cutoff": 0.0,
         "force_bias": (0.0, 0.0, 0.0), "torque_bias": (0.0, 0.0, 0.0), "force_resolution": 0.0,
         "torque_resolution": 0.0, "delay": 0},
        {"torque_noise_std": "sensor.model custom: the force's noise_std in N.m"}),
    "ati-mini45": SensorModel(
        "ati-mini45", "an ATI Mini45 F/T sensor (calibration SI-145-5) at the flange",
        {"noise_std": 1.0 / 32.0, "torque_noise_std": 1.0 / 1504.0, "drift_rate": 0.0, "cutoff": 0.0,
         "force_bias": (0.0, 0.0, 0.0), "torque_bias": (0.0, 0.0, 0.0),
         "force_resolution": 1.0 / 16.0, "torque_resolution": 1.0 / 752.0, "delay": 0},
        {"force_resolution": f"{_ATI}: resolution 1/16 N (Fx, Fy, Fz)",
         "torque_resolution": f"{_ATI}: resolution 1/752 N.m (Tx, Ty, Tz)",
         "noise_std": f"{_ATI}: half a resolution step (ATI's resolution is the smallest change "
                      "its system resolves; it publishes no noise figure)",
         "torque_noise_std": f"{_ATI}: half a resolution step",
         "drift_rate": "sensor.model ati-mini45: no random walk (ATI states a thermal drift, not one)",
         "cutoff": "sensor.model ati-mini45: the sensor's output unfiltered (a filter is the "
                   "scenario's)",
         "force_bias": "sensor.model ati-mini45: tared (no bias)",
         "torque_bias": "sensor.model ati-mini45: tared (no bias)",
         "delay": "sensor.model ati-mini45: read within the plant step"}),
    "franka-estimate": SensorModel(
        "franka-estimate", "the Panda's own estimate of the external wrench, no F/T sensor",
        {"noise_std": 0.5, "torque_noise_std": 0.05, "drift_rate": 0.0, "cutoff": 4.0,
         "force_bias": (0.5, -0.5, 0.7), "torque_bias": (0.0, 0.0, 0.0), "force_resolution": 0.0,
         "torque_resolution": 0.0, "delay": 0},
        {"noise_std": "the project's figure for the Panda's estimate O_F_ext_hat_K: about 0.5 N, ten "
                      "times an F/T sensor's (docs/design.md, The F/T sensor and Franka's estimate)",
         "torque_noise_std": "sensor.model franka-estimate: assumed, the 0.5 N at a 0.1 m lever "
                             "(no published figure)",
         "force_bias": "the project's figure for the Panda's estimate: a bias up to about 1 N (here "
                       "(0.5, -0.5, 0.7) N, 0.99 N in all)",
         "torque_bias": "sensor.model franka-estimate: assumed 0 (no published figure)",
         "cutoff": f"{_FRANKA}: filtered, its cut-off not published; assumed one first-order "
                   "4 Hz stage, the project's F/T scenarios' filter",
         "drift_rate": "sensor.model franka-estimate: no random walk",
         "force_resolution": "sensor.model franka-estimate: published as doubles (no quantisation)",
         "torque_resolution": "sensor.model franka-estimate: published as doubles (no quantisation)",
         "delay": "sensor.model franka-estimate: in the robot state of the same 1 kHz cycle"}),
}

#: the start value of a Real sensor parameter that takes the class's value: one object, so that two
#: blocks' parameter values compare equal (NaN equals only itself by identity)
UNSET = float("nan")

#: the largest delay (plant steps): a delay line longer than this is a mistake, not a sensor
DELAY_MAX = 10000


def _unset(x: Any) -> bool:
    return x is None or isinstance(x, float) and math.isnan(x)


def resolve(given: Mapping[str, Any]) -> tuple[SensorSettings, dict[str, str]]:
    """The sensor's settings and, per parameter of :data:`SETTINGS`, its source, from the
    parameters ``given`` (name -> value; a name absent, a Real NaN or ``sensor.delay`` -1 is
    unset): ``sensor.model``'s class fills what is unset, a value given overrides it (source
    ``given``). Raises ValueError naming the parameter and the value when one is out of range."""
    name = given.get("sensor.model", "custom")
    model = MODELS.get(name) if isinstance(name, str) else None
    if model is None:
        raise ValueError(f"parameter 'sensor.model' must be one of {', '.join(MODELS)}, got {name!r}")
    values = {k: (list(v) if isinstance(v, tuple) else v) for k, v in model.values.items()}
    sources: dict[str, str] = {}
    for key, (field, i, _) in SETTINGS.items():
        x = given.get(key)
        if key == "sensor.delay" and x == -1:
            x = None
        if _unset(x):
            sources[key] = model.sources.get(field, f"sensor.model {model.name}")
            continue
        if key == "sensor.delay":
            if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x <= DELAY_MAX:
                raise ValueError(f"parameter 'sensor.delay' must be an integer in 0..{DELAY_MAX} "
                                 f"(-1: sensor.model's), got {x!r}")
        elif isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ValueError(f"parameter {key!r} must be a finite number, got {x!r}")
        elif i is None and x < 0.0:
            raise ValueError(f"parameter {key!r} must be >= 0, got {x!r}")
        if i is None:
            values[field] = x if field == "delay" else float(x)
        else:
            values[field][i] = float(x)
        sources[key] = "given"
    if values["torque_noise_std"] is None:   # custom: the torque channels take the force's number
        values["torque_noise_std"] = values["noise_std"]
    return SensorSettings(**{k: (tuple(v) if isinstance(v, list) else v)
                             for k, v in values.items()}), sources


def parameter_sources(parameters: Mapping[str, Any]) -> dict[str, tuple[Any, str, str]]:
    """``name -> (value, unit, source)`` of every sensor parameter as the sensor runs with the
    scenario's ``parameters``: the source is ``scenario`` for a value given, else what the class
    cites (:func:`resolve`; ValueError as it raises)."""
    settings, sources = resolve(parameters)
    given = "sensor.model" in parameters
    out = {"sensor.model": (parameters.get("sensor.model", "custom"), "", "scenario" if given else "default")}
    for name, (field, i, unit) in SETTINGS.items():
        value = getattr(settings, field)
        out[name] = (value if i is None else value[i], unit,
                     "scenario" if sources[name] == "given" else sources[name])
    return out


# -- the sensor --------------------------------------------------------------------------------
class FTSensor:
    """The F/T sensor of the module docstring: ``FTSensor(noise_std, drift_rate, cutoff, seed)``
    or, with every setting, :meth:`from_settings`."""

    def __init__(self, noise_std: float = 0.0, drift_rate: float = 0.0, cutoff: float = 0.0,
                 seed: int = 0, settings: SensorSettings | None = None):
        s = settings if settings is not None else SensorSettings(
            noise_std=float(noise_std), torque_noise_std=float(noise_std),
            drift_rate=float(drift_rate), cutoff=float(cutoff))
        self.settings = s
        self.noise_std = (float(s.noise_std), float(s.torque_noise_std))
        self.drift_rate = float(s.drift_rate)
        self.cutoff = float(s.cutoff)
        self.rng = np.random.Generator(np.random.PCG64(int(seed)))
        self.offset = [0.0] * 6
        self.out = [0.0] * 6       # the filter's state: its last output, before bias and quantisation
        self.started = False
        self._h = None
        self._alpha = 1.0
        self._sqrt_h = 0.0
        self.active = s.noise_std > 0.0 or s.torque_noise_std > 0.0 or s.drift_rate > 0.0
        # random numbers drawn ahead: _buf[_k:] is the rest of the block drawn from state
        # _buf_state, a view of a float64 array (the plant's C step reads its step's 12 in place;
        # a memoryview hands C its buffer without NumPy's per-call format string)
        self._buf = _NO_BLOCK
        self._k = 0
        self._buf_state = self.rng.bit_generator.state
        self._bias = (*s.force_bias, *s.torque_bias)
        self._resolution = (s.force_resolution,) * 3 + (s.torque_resolution,) * 3
        self._quantised = tuple(r > 0.0 for r in self._resolution)
        self.delay = int(s.delay)
        #: bias, quantisation or delay set: :meth:`publish` has work to do
        self.publishes = any(self._bias) or any(self._resolution) or self.delay > 0
        self._line = deque()       # the delay line: the published samples not yet measured, oldest first

    @classmethod
    def from_settings(cls, settings: SensorSettings, seed: int = 0) -> "FTSensor":
        """A sensor with every setting of ``settings`` (:func:`resolve`)."""
        return cls(seed=seed, settings=settings)

    def _refill(self) -> None:
        self._buf_state = self.rng.bit_generator.state
        self._buf = memoryview(self.rng.standard_normal(12 * _BLOCK_STEPS))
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
            w = self._buf[k:k + 12].tolist()
        else:
            w = _NO_NORMALS
        return (w, self.drift_rate * self._sqrt_h, self.noise_std, self._alpha,
                0.0 if self.started else 1.0)

    def commit(self, offset, out) -> None:
        """Take the step's result of :func:`update` (offsets and filtered channels)."""
        self.offset = offset
        self.out = out
        self.started = True

    def publish(self, filtered) -> list[float]:
        """The 6 channels the sensor outputs for the filtered channels of this sample: biased,
        quantised and delayed (module docstring). The first sample fills the delay line."""
        now = biased_quantised(filtered, self._bias, self._resolution, self._quantised)
        d = self.delay
        if not d:
            return now
        line = self._line
        if not line:
            line.extend([now] * d)
        line.append(now)
        return line.popleft()

    @property
    def kernel_publish(self) -> tuple | None:
        """``(bias, resolution)`` for a step kernel that publishes the sample itself
        (:func:`biased_quantised`), when the sensor biases or quantises and has no delay; else
        None (:meth:`publish` then does all of it, or there is nothing to do)."""
        if not self.publishes or self.delay:
            return None
        return self._bias, self._resolution

    @property
    def config(self) -> tuple:
        """``(active, filtered)``: noise or drift on, a cut-off set (:func:`update`'s fixed part)."""
        return self.active, self.cutoff > 0.0

    def measure(self, true6, h: float) -> list[float]:
        """Advance the sensor by h (s) and return the 6 measured channels for true values true6."""
        offset, out = update(true6, *self.step_inputs(h), *self.config)
        self.commit(offset, out)
        return self.publish(out) if self.publishes else out

    def get_state(self):
        # the random stream's position: the block's start state and how far into it we are
        return ((self._buf_state, self._k, len(self._buf)), list(self.offset), list(self.out),
                self.started, [list(x) for x in self._line])

    def set_state(self, state) -> None:
        (buf_state, k, n), offset, out, started, line = state
        self.rng.bit_generator.state = buf_state
        if n:  # redraw the same block, continue at the same place
            self._refill()
        else:
            self._buf, self._buf_state = _NO_BLOCK, buf_state
        self._k = k
        self.offset = list(offset)
        self.out = list(out)
        self.started = started
        self._line = deque(list(x) for x in line)

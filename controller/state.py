"""The controller block's internal state: what one sample hands to the next (and, as a dict, what
``get_internal_state``/``set_internal_state`` save and restore)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

__all__ = ["ControllerState", "PlannerStepResult"]


@dataclass
class ControllerState:
    """Held state of :class:`controller.block.ControllerBlock` between samples (SI units, frame W)."""

    #: inner samples taken (the inner grid is ``t0 + k T_in``)
    k: int = 0
    #: planner samples taken (the planner grid is ``t0 + kp T``)
    kp: int = 0
    # The planner's 3-vectors and matrices are tuples of floats: the planner sample computes on
    # floats (NumPy's per-operation cost on 3 elements dominates it); the NumPy laws take arrays
    # of them.
    #: reference xi_a (m, W) for the next planner sample; None until the first sample
    xi_a: tuple | None = None
    #: reference (m, W) at the last planner sample (the inner samples extrapolate from it)
    xi_a_k: tuple | None = None
    #: time of the last planner sample
    t_k: float = 0.0
    #: planner velocity xi_a_dot (m/s, W) of the last planner sample
    xa_dot: tuple = (0.0, 0.0, 0.0)
    #: finite difference of xi_a_dot (m/s^2, W) over the last planner interval
    xa_ddot: tuple = (0.0, 0.0, 0.0)
    #: learned correction of Lambda_P, 3 x 3 row by row (9 floats)
    corr: tuple = (0.0,) * 9
    #: BFNN weights (n_features x 3); views of the compiled inner sample's input buffer when compiled
    W_D: np.ndarray | None = None
    W_C: np.ndarray | None = None
    W_G: np.ndarray | None = None
    #: integral of P_tot
    po_energy: float = 0.0
    #: integral of the port power -xi_dot . F_e
    port_energy: float = 0.0
    #: energy-tank level
    tank: float = 0.0
    contact: bool = False
    #: time of the first contact; None before it
    t_contact: float | None = None
    #: |F_e| measured at the first contact (N): where the force ramp starts
    f_contact: float = 0.0
    #: BFNN input centre (the probe position at the first sample)
    xi0: np.ndarray | None = None
    #: flange orientation to hold (torque mode; the one at the first sample): 3 rows of 3 floats
    R_d: tuple | None = None
    #: smallest barrier margin seen
    margin_min: float = math.inf
    #: last measured outward normal F_e/|F_e| (the retract direction); None before one is measured
    retract_omega: tuple[float, float, float] | None = None
    #: torques of the last inner sample (N m, torque mode): where the next rate limit starts
    tau_prev: np.ndarray = field(default_factory=lambda: np.zeros(7))
    #: the nominal DS's speed bound in effect (m/s): ramps towards the phase's bound at ds.accel_max
    speed_bound: float = 0.0
    #: the planner's output is still moving towards the law's at ds.accel_max
    slewing: bool = False
    #: the inward skin normal's estimate (unit, W) the held orientation turns to (orient.follow)
    normal_estimate: tuple | None = None
    #: at first contact: the output along the normal still moving to the force loop's at
    #: ds.normal_accel_max
    entering: bool = False
    #: the tip's position (m, W) where the sliding segment began (scan.length); None before
    slide_start: tuple | None = None
    #: the scan's lift-off is due (it stays so)
    lifted: bool = False
    #: the tip's position (m, W) where the lift-off began (scan.lift_off_distance); None before
    lift_start: tuple | None = None
    #: the tare (controller.tare): the readings' sum (N, W) and count over its window, and the
    #: offset (N, W) taken off every reading
    tare_sum: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    tare_samples: int = 0
    force_offset: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def start(cls, t0: float, n_features: int, tank: float) -> "ControllerState":
        """The state before the first sample at ``t0``."""
        return cls(t_k=float(t0), W_D=np.zeros((n_features, 3)), W_C=np.zeros((n_features, 3)),
                   W_G=np.zeros((n_features, 3)), tank=float(tank))

    def to_dict(self) -> dict[str, Any]:
        """The fields by name, arrays copied (the weights may be views of a buffer): the block's
        saved internal state, a plain dict so that a saved state does not depend on this class."""
        return {f.name: _copied(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ControllerState":
        """The state of a :meth:`to_dict` snapshot (arrays copied)."""
        return cls(**{k: _copied(v) for k, v in d.items()})


def _copied(v: Any) -> Any:
    return v.copy() if isinstance(v, (np.ndarray, list)) else v


class PlannerStepResult(NamedTuple):
    """Results of one planner evaluation (:func:`controller.laws.planner_step` and the port power)."""

    xa_dot: list          # xi_a_dot (m/s, W), 3 floats
    lambda_norm: float    # Frobenius norm of Lambda_P
    corr: tuple           # learned correction of Lambda_P (3 x 3 row by row, 9 floats)
    P_ref: float          # W
    P_star: float         # W
    P_tot: float          # W
    E_next: float         # tank energy after the sample (J)
    a: float              # tank availability
    port_power: float     # -xi_dot . F_e (W)

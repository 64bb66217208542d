"""Compiled tip and flange kinematics of the Panda plant (one C call per query).

``PandaKinematics(flange_offset, tip_offset)(q, qd, hh)`` returns, for joint angles ``q`` (rad)
and rates ``qd`` (rad/s), the probe tip position (m, W), tip velocity (m/s, W) and flange position
(m, W), and at the mid-step prediction ``q + hh qd`` the tip position, velocity and 3x7
translational Jacobian (m/rad, W; row-major flat list). Offsets (m) are along the z axis of the
stdDH frame of link 7 (whose origin is the plant's flange). The plant uses it for its outputs and
for the contact load ``J_tip^T F`` (N m) on the joints: one compiled call is cheaper than
Exudyn's ``GetMarkerOutput`` queries, and a joint load avoids a force load on a kinematic-tree
marker, which makes every right-hand-side evaluation dearer.

The kinematics are those of the Panda as defined once in :mod:`robots.panda` (stdDH of Exudyn's
``ManipulatorPANDA``, the same model the plant's kinematic tree is built from);
:meth:`PandaKinematics.check` compares them with the Exudyn system's own markers, and the plant
runs it at every initialisation, so the plant's physics stays Exudyn's.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

__all__ = ["PandaKinematics"]

_SOURCE_KEY = hashlib.sha1(Path(__file__).read_bytes()).hexdigest()[:12]
#: what the compiled kinematics are written in (their on-disk cache is keyed by these sources)
_SOURCES = (Path(__file__).resolve(), Path(__file__).resolve().parents[1] / "robots")


def _law(flange_offset: float, tip_offset: float):
    from cosim.ops import ops
    from robots import panda

    def at(q, qd):
        o = ops(q)
        p_tip, _ = panda.forward_kinematics(q, (0.0, 0.0, tip_offset))
        J = panda.jacobian(q, (0.0, 0.0, tip_offset))[0:3, :]
        return o, p_tip, o.mv(J, qd), J

    def kin(q, qd, hh):
        o, p, v, _ = at(q, qd)
        p_fl, _ = panda.forward_kinematics(q, (0.0, 0.0, flange_offset))
        _, pm, vm, Jm = at(q + hh * qd, qd)   # predicted at mid-step: q + (h/2) qd
        return p, v, p_fl, pm, vm, Jm

    return kin


class PandaKinematics:
    """Tip/flange kinematics for a probe ``tip_offset`` (m) past the last link frame along its z
    axis and the flange ``flange_offset`` (m) past it."""

    def __init__(self, flange_offset: float, tip_offset: float):
        from cosim.codegen import fast_function, flat_function

        law = _law(float(flange_offset), float(tip_offset))
        self._ff = fast_function(("plant_kinematics", _SOURCE_KEY, float(flange_offset), float(tip_offset)),
                                 lambda: flat_function("plant_kinematics", law, [(7, 1), (7, 1), (1, 1)]),
                                 sources=_SOURCES)
        self._x = self._ff.x

    def __call__(self, q, qd, hh: float = 0.0):
        """``(p_tip, v_tip, p_flange, p_mid, v_mid, J_mid)`` as lists (3, 3, 3, 3, 3, 21 floats):
        the first three at (q, qd), the rest at the predicted ``q + hh qd`` (``hh`` in s, half the
        coming internal step), ``J_mid`` the tip Jacobian there (row-major 3x7)."""
        x = self._x
        x[0:7] = q
        x[7:14] = qd
        x[14] = hh
        y = self._ff().tolist()
        return y[0:3], y[3:6], y[6:9], y[9:12], y[12:15], y[15:36]

    def check(self, mbs, tip_marker, flange_marker, q, qd, tol: float = 1e-9) -> None:
        """Raise ``RuntimeError`` unless the positions and tip velocity agree with the Exudyn
        system's markers at its current state ``q``, ``qd`` to ``tol`` (m, m/s)."""
        import exudyn as exu

        p, v, pf = self(q, qd)[0:3]
        mo = mbs.GetMarkerOutput
        P, V = exu.OutputVariableType.Position, exu.OutputVariableType.Velocity
        err = max(np.max(np.abs(np.subtract(p, mo(tip_marker, P)))),
                  np.max(np.abs(np.subtract(v, mo(tip_marker, V)))),
                  np.max(np.abs(np.subtract(pf, mo(flange_marker, P)))))
        if not err <= tol:
            raise RuntimeError(f"plant kinematics differ from the Exudyn model by {err:.3g} "
                               f"(tolerance {tol:g})")

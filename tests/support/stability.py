"""Shared pieces of the stability tests: the controller as a python-control system, and the
+/-eps check of a predicted K_r boundary against the nonlinear simulation."""
import control
import numpy as np

from analysis import nonlinear
from analysis.maps import critical_value

EPS = 0.05      # boundary located within 5 % (brief: 10 %)


def controller_ss(lin, H=None):
    """Controller xi_dot = Pxi xi + Py y, u = (xi, phi) as a python-control system (sampled at H)."""
    Pxi, Py = lin.Phi_xi, lin.Phi_y
    Cc = np.vstack([np.eye(2), Pxi])
    Dc = np.vstack([np.zeros((2, 6)), Py])
    if H is None:
        return control.ss(Pxi, Py, Cc, Dc)
    return control.ss(np.eye(2) + H * Pxi, H * Py, Cc, Dc, H)


def assert_kr_boundary(cfg, master, steps=800):
    """The critical K_r exists, the loop stays bounded just inside it and diverges just outside."""
    kc = critical_value(cfg, "K_r", master, hi=100)
    assert kc is not None and kc > 0
    inside = nonlinear.simulate(cfg.with_(K_r=kc * (1 - EPS)), master=master, steps=steps)
    outside = nonlinear.simulate(cfg.with_(K_r=kc * (1 + EPS)), master=master, steps=steps)
    assert inside.verdict == "stable", (kc, inside.amplitude0, inside.amplitude_end)
    assert outside.verdict == "unstable", (kc, outside.amplitude0, outside.amplitude_end)

"""Broad fuzzy neural network (BFNN) approximator for D_c, C_c, G_c (paper eq. 5-6).

Design (small, deterministic)
-----------------------------
Input ``z`` (6): ``[(xi - xi_0)/pos_scale, xi_dot/vel_scale]`` (dimensionless), saturated to
[-2, 2] (so the normalised memberships never underflow to 0/0).

* Fuzzy feature nodes: per input dimension ``n_mf`` Gaussian membership functions with centres
  evenly spaced on [-1, 1] and width ``sigma = 2/(n_mf - 1)``, normalised per dimension (the
  memberships of one input sum to 1: a first-layer fuzzy partition).
* Enhancement nodes (the "broad" part): ``tanh(W_e phi + b_e)`` with fixed weights from a seeded
  generator (scaled 1/sqrt(#features)).
* ``h = [1, phi, enhancement]`` (length ``1 + 6 n_mf + n_enh``).

Estimates (diagonal D and C, as in :func:`controller.blf.blf_force`)::

    D_hat = W_D^T h,  C_hat = W_C^T h,  G_hat = W_G^T h          (each a 3-vector)

Weight laws (eq. 6 with the regressor h made explicit and sigma-modification)::

    W_D_dot = -nu_D h (e_2 o alpha_1_dot)^T - beta_D W_D
    W_C_dot = -nu_C h (e_2 o alpha_1)^T     - beta_C W_C
    W_G_dot = -nu_G h e_2^T                 - beta_G W_G

(``o``: elementwise product). The paper writes ``alpha_1`` in the D-law; D multiplies
``alpha_1_dot`` in eq. 3, so its gradient law uses ``alpha_1_dot``. With ``V_W =
tr(W~^T W~)/(2 nu)`` these cancel the estimation-error terms of the BLF; sigma-modification keeps
the weights bounded: ``|W| <= nu |h| |e_2| |a| / beta`` in steady state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.ops import ops

__all__ = ["BFNNSpec", "make_spec", "features", "estimates", "weight_rates"]


@dataclass(frozen=True)
class BFNNSpec:
    centers: np.ndarray      # (n_mf,)
    sigma: float
    n_in: int
    W_e: np.ndarray          # (n_enh, n_in * n_mf)
    b_e: np.ndarray          # (n_enh,)

    @property
    def n_features(self) -> int:
        return 1 + self.n_in * len(self.centers) + len(self.b_e)


def make_spec(n_mf: int = 3, n_enh: int = 8, seed: int = 0, n_in: int = 6) -> BFNNSpec:
    """Fixed network structure (deterministic for a given seed)."""
    if n_mf < 2:
        raise ValueError("bfnn.n_mf: need at least 2 membership functions")
    if n_enh < 0:
        raise ValueError("bfnn.n_enhance: must be >= 0")
    rng = np.random.default_rng(seed)
    nphi = n_in * n_mf
    return BFNNSpec(np.linspace(-1.0, 1.0, n_mf), 2.0 / (n_mf - 1), n_in,
                    rng.standard_normal((n_enh, nphi)) / np.sqrt(nphi),
                    0.1 * rng.standard_normal(n_enh))


def features(z, spec: BFNNSpec):
    """Regressor ``h(z)`` (length ``spec.n_features``)."""
    o = ops(z)
    z = o.vec(z)
    z = o.fmin(o.fmax(z, -2.0), 2.0)  # saturate: outside [-2, 2] the partition is that of the edge
    phi = []
    for i in range(spec.n_in):
        mu = [o.exp(-((z[i] - c) ** 2) / (2.0 * spec.sigma ** 2)) for c in spec.centers]
        tot = mu[0]
        for m in mu[1:]:
            tot = tot + m
        phi += [m / tot for m in mu]
    phi_v = o.vertcat(*phi)
    parts = [1.0] + phi
    if len(spec.b_e):
        enh = o.tanh(o.mv(o.mat(spec.W_e), phi_v) + o.vec(spec.b_e))
        parts += [enh[j] for j in range(len(spec.b_e))]
    return o.vertcat(*parts)


def estimates(W_D, W_C, W_G, h):
    """``(D_hat, C_hat, G_hat)`` = ``(W_D^T h, W_C^T h, W_G^T h)`` (3-vectors)."""
    o = ops(W_D, W_C, W_G, h)
    h = o.vec(h)
    return (o.mv(o.T(o.mat(W_D)), h), o.mv(o.T(o.mat(W_C)), h), o.mv(o.T(o.mat(W_G)), h))


def weight_rates(W_D, W_C, W_G, h, e2, alpha1, alpha1_dot, nu=(0.3, 0.3, 0.3), beta=(5.0, 5.0, 5.0)):
    """Eq. 6 (resolved, see module doc): ``(W_D_dot, W_C_dot, W_G_dot)``; nu = (nu_D, nu_C, nu_G)."""
    o = ops(W_D, W_C, W_G, h, e2, alpha1, alpha1_dot)
    h, e2 = o.vec(h), o.vec(e2)
    nD, nC, nG = nu
    bD, bC, bG = beta
    return (-nD * o.outer(h, e2 * o.vec(alpha1_dot)) - bD * o.mat(W_D),
            -nC * o.outer(h, e2 * o.vec(alpha1)) - bC * o.mat(W_C),
            -nG * o.outer(h, e2) - bG * o.mat(W_G))

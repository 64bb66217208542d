"""Linearised stability and passivity analysis of the force-controlled contact loop.

Modules: :mod:`.laws` (adapter to controller/ laws), :mod:`.config` (parameters, scenarios),
:mod:`.model` (CasADi closed loop, equilibrium, linearisation, sampled-data composition),
:mod:`.nonlinear` (nonlinear simulation of the same loop), :mod:`.maps` (grids, boundaries),
:mod:`.passivity` (port passivity indices), :mod:`.exudyn_check` (plant cross-check),
:mod:`.report` (stability.json / stability.html).
"""

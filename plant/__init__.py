"""The robot–tissue plant in Exudyn.

Modules
-------
``contact_laws``
    The tissue's contact laws (``tissue.law``: Hunt–Crossley by default, or a law of one's own):
    the normal force, elastic energy and static indentation at an indentation, written once on
    floats and CasADi symbols.
``tissue``
    Environments (``none``, ``flat``, ``force_field``, ``irregular``, ``abdomen``) and the contact
    at the probe tip as plain float functions: signed gap, outward normal, local stiffness,
    contact force of the tissue's law. Written once; used inside the Exudyn user functions and
    for the outputs.
``sensor``
    6-axis F/T sensor model: seeded white noise, random-walk zero drift, first-order low-pass,
    constant bias, quantisation, a delay in samples; named classes (``ati-mini45``,
    ``franka-estimate``) fill what a scenario leaves unset.
``solver``
    Incremental implicit stepping of one Exudyn system (build and ``InitializeSolver`` once,
    ``SolveSteps`` per communication step, no files, no console output).
``probe``
    Probe variant: a 0.5 kg rigid probe body (NodePoint + MassPoint, 3 translational DOF) on a
    stiff Cartesian servo to the commanded position/velocity, plus an external push.
``robot``
    Panda variant: Exudyn's 7-DOF Franka Panda (``ManipulatorPANDA``, stdDH) as an
    ``ObjectKinematicTree``, joint-torque inputs, massless probe at the flange, F/T sensor at the
    flange, gravity on; default start pose and gravity-compensating torques.
``kinematics``
    Compiled tip/flange kinematics of the Panda (outputs, mid-step contact load and its Jacobian).
``limits``
    The Panda's joint and Cartesian limits: torque limits of the inputs, state breaches, the
    reflex and saturate modes.
``step_kernel``
    The Panda plant's per-step work outside the Exudyn solve as one compiled call, and the
    compiled torque limits.
``kernel_layout``
    Where the Panda block finds what the step kernel and the torque law return.
``ports``
    The plant blocks' FMI variables, in declared order.
``block``
    The :class:`~cosim.block.Block` subclasses ``ProbePlant`` (FMU ``PlantProbe``) and
    ``PandaPlant`` (FMU ``PlantPanda``), ports as in docs/interfaces.md.
``checks``
    Static-contact, energy and gravity-hold checks (``python -m plant.checks`` prints them).

The plant's benchmark (wall time per communication step in-process vs. through the FMU) is
``python -m benchmarks.plant``.

Placement (Panda variant, frame W = robot base, z up)
------------------------------------------------------
The abdomen is a horizontal cylinder along y (the patient lies along y), axis at x = 0.5 m,
z = -0.1 m, radius 0.25 m: its top is at z = 0.15 m over x = 0.5 m and it falls to z = 0.10 m at
x = 0.35 m and 0.65 m; the stiffness varies along x as k0 (1 + 0.3 sin(2 pi (x - 0.5) / 0.3 m)).
This is the paper's liver-scan region [0.5..0.75, 0..0.16, 0.05..0.3] m moved 0.1 m towards the
Panda (its reach, 0.855 m, ends near x = 0.75 m at table height with a 0.2 m probe pointing down):
scan x in about [0.35, 0.65] m, y in [0, 0.16] m, surface z in [0.10, 0.15] m.
Start pose: tip at (0.45, 0.05, 0.30) m, probe pointing straight down, 0.155 m above the skin.
"""

"""Where the Panda plant finds what its two compiled calls return (:mod:`plant.step_kernel`).

The step kernel's output vector (:data:`plant.step_kernel.LAYOUT`) goes partly straight into the
block's values (the outputs from ``probe.position`` to ``robot.qd``, the joint-velocity
utilisations, the energies) and partly back to the block: one call returns the run
:data:`KERNEL_READ_BACK`, in which the block reads the mid-step contact load, the breach flag, the
sensor's offsets and the flange's angular velocity. The
torque law's output (:func:`plant.step_kernel.torque_law`) is read by position.
"""
from __future__ import annotations

from plant.step_kernel import LAYOUT

__all__ = ["READ_BACK_COM_VELOCITY", "READ_BACK_SENSOR_FILTERED", "KERNEL_SENSOR_PUBLISHED", "KERNEL_ENERGIES", "KERNEL_PROBE_AXIS", "READ_BACK_FLANGE_OMEGA", "KERNEL_VALUES", "KERNEL_TIP_VELOCITY", "KERNEL_QD_UTILISATION", "KERNEL_SENSOR_READING",
           "KERNEL_JOINT_ANGLES", "KERNEL_READ_BACK", "READ_BACK_CONTACT_LOAD", "READ_BACK_SENSOR_OFFSET",
           "READ_BACK_BREACH", "TORQUE_APPLIED", "TORQUE_UTILISATION", "TORQUE_ACTED", "TORQUE_JOINT_TOTAL"]

#: the outputs from probe.position to robot.qd, in the block's value order
KERNEL_VALUES = LAYOUT["values"]
#: tip velocity (m/s, W), inside KERNEL_VALUES
KERNEL_TIP_VELOCITY = LAYOUT["velocity"]
#: measured sensor force and torque (N, N m, W), inside KERNEL_VALUES: the filtered sample
KERNEL_SENSOR_READING = LAYOUT["sensor"]
#: the sensor's published sample (N, N m, W), biased and quantised when the kernel publishes
KERNEL_SENSOR_PUBLISHED = LAYOUT["sensor_published"]
#: joint angles (rad), inside KERNEL_VALUES
KERNEL_JOINT_ANGLES = LAYOUT["q"]
#: the arm's kinetic energy, the contact's energies and powers, written into the block's values
KERNEL_ENERGIES = LAYOUT["energies"]
#: the probe's axis (unit, W), written into the block's values
KERNEL_PROBE_AXIS = LAYOUT["probe_axis"]
#: |qd_j| / qd_max_j, written into the block's limits.qd_utilisation
KERNEL_QD_UTILISATION = LAYOUT["qd_utilisation"]
#: what a kernel call returns to the block: the mid-step contact load, the breach flag, the
#: sensor's offsets, the flange's angular velocity, the probe centre's velocity and the sensor's
#: filtered sample, adjacent in the output
KERNEL_READ_BACK = slice(LAYOUT["contact_torque"].start, LAYOUT["sensor_filtered"].stop)
#: inside the returned run: the mid-step contact load (N m, 7 joints)
READ_BACK_CONTACT_LOAD = slice(LAYOUT["contact_torque"].start - KERNEL_READ_BACK.start,
                               LAYOUT["contact_torque"].stop - KERNEL_READ_BACK.start)
#: inside the returned run: the sensor's offsets after the step (N, N m)
READ_BACK_SENSOR_OFFSET = slice(LAYOUT["sensor_offset"].start - KERNEL_READ_BACK.start,
                                LAYOUT["sensor_offset"].stop - KERNEL_READ_BACK.start)
#: inside the returned run: the flange's angular velocity (rad/s, W), for the robot's rates
READ_BACK_FLANGE_OMEGA = slice(LAYOUT["flange_omega"].start - KERNEL_READ_BACK.start,
                               LAYOUT["flange_omega"].stop - KERNEL_READ_BACK.start)
#: inside the returned run: the probe centre's velocity (m/s, W), where the next step's sensor
#: reading takes the probe's acceleration from
READ_BACK_COM_VELOCITY = slice(LAYOUT["probe_com_velocity"].start - KERNEL_READ_BACK.start,
                               LAYOUT["probe_com_velocity"].stop - KERNEL_READ_BACK.start)
#: inside the returned run: the sensor's filtered sample (N, N m, W), the filter's state
READ_BACK_SENSOR_FILTERED = slice(LAYOUT["sensor_filtered"].start - KERNEL_READ_BACK.start,
                                  LAYOUT["sensor_filtered"].stop - KERNEL_READ_BACK.start)
#: inside the returned run: 1.0 if the state is beyond a limit of the robot's, else 0.0
READ_BACK_BREACH = LAYOUT["state_breach"].start - KERNEL_READ_BACK.start
if LAYOUT["contact_torque"].stop != LAYOUT["state_breach"].start or \
        LAYOUT["state_breach"].stop != LAYOUT["sensor_offset"].start or \
        LAYOUT["sensor_offset"].stop != LAYOUT["flange_omega"].start or \
        LAYOUT["flange_omega"].stop != LAYOUT["probe_com_velocity"].start or \
        LAYOUT["probe_com_velocity"].stop != LAYOUT["sensor_filtered"].start:
    raise AssertionError("plant.step_kernel.LAYOUT: what the block reads back must be adjacent")

#: the torque law's output: the applied joint torques (N m)
TORQUE_APPLIED = slice(0, 7)
#: the torque law's output: |tau_j| / tau_max_j of the commanded torques
TORQUE_UTILISATION = slice(7, 14)
#: the torque law's output: nonzero if a clip acted or a limit is breached
TORQUE_ACTED = 14
#: the torque law's output: applied torques plus the contact load, what the joints get (N m)
TORQUE_JOINT_TOTAL = slice(15, 22)

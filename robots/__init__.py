"""Robot models shared by the plant and the controller (data and kinematics, no simulation).

``panda``  the Franka Panda: stdDH chain of Exudyn's ``ManipulatorPANDA``, Jacobian, gravity
           torque, start poses and the published limits.
"""

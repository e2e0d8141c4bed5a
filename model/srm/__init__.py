"""Switched reluctance motor drives: magnetics, torque sharing, switching-level simulation.

Public API (see docs/srm.md):

- :class:`MotorParams`, :func:`default_motor`, :func:`motor_6_4_linear`: validated motor data.
- :func:`magnetic_model` / :class:`MagneticModel`: flux linkage, current, co-energy, torque.
- :class:`TorqueSharing`: torque-sharing functions.
- :func:`simulate_drives` -> :class:`DriveResult`: both wheel drives along a trajectory.
- :func:`torque_speed_envelope`, :func:`envelope_torque`: the motor's torque-speed limit.
"""

from model.srm.params import MotorParams, default_motor, motor_6_4_linear

__all__ = ["MotorParams", "default_motor", "motor_6_4_linear"]

"""Switched reluctance motor drives: magnetics, torque sharing, switching-level simulation.

The paper's eq. (11)-(13), corrected (torque is the co-energy derivative; with saturation the
flux linkage is the state), behind a validated parameter model and a compiled simulation of
the asymmetric half-bridge drive with hysteresis current control. See ``docs/srm.md``.

Public API:

- :class:`MotorParams`, :func:`default_motor`, :func:`motor_6_4_linear`: validated motor data
  (``model/data/default_motor.json``, ``model/data/srm_6_4_linear.json``).
- :func:`magnetic_model` -> :class:`MagneticModel`: flux linkage, current, co-energy, torque.
- :class:`TorqueSharing`: torque-sharing functions and ideal current references.
- :func:`simulate_drives` -> :class:`DriveResult`: both wheel drives along a trajectory;
  :func:`simulate_drives_from_direct`, :func:`motor_speeds_from_states`.
- :class:`DriveStepper` -> :class:`DriveStep`: both wheel drives advanced interval by
  interval with their switching-level state (:class:`DriveState`) carried over, for a
  co-simulation with the robot's dynamics.
- :func:`torque_speed_envelope`, :func:`envelope_torque`, :func:`envelope`,
  :func:`base_speed`: the torque-speed limit of a motor at its bus voltage.
- :func:`simulate_speed_loop`, :func:`published_6_4_case`, :func:`locked_rotor_current`,
  :func:`constant_speed_run`: validation harnesses.
"""

from model.srm.drives import (
    DriveResult,
    motor_speeds_from_states,
    simulate_drives,
    simulate_drives_from_direct,
)
from model.srm.envelope import (
    TorqueSpeedEnvelope,
    base_speed,
    envelope,
    envelope_torque,
    torque_speed_envelope,
)
from model.srm.harness import (
    SpeedLoopCase,
    constant_speed_run,
    locked_rotor_current,
    published_6_4_case,
    simulate_speed_loop,
)
from model.srm.magnetics import MagneticModel, magnetic_model
from model.srm.motor import (
    DEFAULT_CONTROL_PERIOD,
    DEFAULT_OUTPUT_PERIOD,
    DEFAULT_STEP,
    DriveState,
    MotorRun,
)
from model.srm.params import MotorParams, default_motor, motor_6_4_linear
from model.srm.stepper import DriveStep, DriveStepper
from model.srm.tsf import TorqueSharing

__all__ = [
    "DEFAULT_CONTROL_PERIOD",
    "DEFAULT_OUTPUT_PERIOD",
    "DEFAULT_STEP",
    "DriveResult",
    "DriveState",
    "DriveStep",
    "DriveStepper",
    "MagneticModel",
    "MotorParams",
    "MotorRun",
    "SpeedLoopCase",
    "TorqueSharing",
    "TorqueSpeedEnvelope",
    "base_speed",
    "constant_speed_run",
    "default_motor",
    "envelope",
    "envelope_torque",
    "locked_rotor_current",
    "magnetic_model",
    "motor_6_4_linear",
    "motor_speeds_from_states",
    "published_6_4_case",
    "simulate_drives",
    "simulate_drives_from_direct",
    "simulate_speed_loop",
    "torque_speed_envelope",
]

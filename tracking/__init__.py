"""Closed-loop tracking of planned trajectories (the paper's Fig. 3); no web code here.

A plan's torque references are open loop in position: a robot whose parameters differ from
the model drifts off the path. This package closes the loop: feed-forward of the plan's
torques plus time-varying LQR feedback on the errors linearised along the plan (CasADi
Jacobians of ``model.dynamics``), integral action, saturation at the motor torque limit with
anti-windup, and a time governor that re-times the reference where the robot cannot keep to
the plan's timing. See ``docs/tracking.md``.

Public API:

- :func:`gains` -> :class:`Gains`: the feedback gains along a plan, (K, 2, 7), for an
  on-board controller.
- :func:`track` -> :class:`Comparison`: closed and open loop of a plan on a perturbed plant;
  :func:`closed_loop`, :func:`open_loop` -> :class:`RunResult`.
- :class:`TrackingController`: the controller itself, period by period.
- Torque loops (:class:`TorqueLoop`): :class:`IdealTorqueLoop` (the default) and
  :class:`SrmTorqueLoop`, the switching-level SRM drives of :mod:`model.srm` co-simulated
  period by period.
- Options: :class:`ControllerOptions`, :class:`Weights`, :class:`PlantPerturbation`,
  :class:`SimulationOptions`.
"""

from tracking.controller import Command, TrackingController, saturate
from tracking.lqr import STATE_NAMES, STATE_UNITS, Gains, compute_gains, gains
from tracking.metrics import PathErrors, kinematic_inconsistency, path_errors
from tracking.options import ControllerOptions, PlantPerturbation, SimulationOptions, Weights
from tracking.plant import IdealTorqueLoop, Plant, TorqueLoop
from tracking.reference import Reference
from tracking.simulate import Comparison, RunResult, closed_loop, open_loop, track
from tracking.srm_loop import SrmLoopStats, SrmTorqueLoop

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "Command",
    "Comparison",
    "ControllerOptions",
    "Gains",
    "IdealTorqueLoop",
    "PathErrors",
    "Plant",
    "PlantPerturbation",
    "Reference",
    "RunResult",
    "SimulationOptions",
    "SrmLoopStats",
    "SrmTorqueLoop",
    "TorqueLoop",
    "TrackingController",
    "Weights",
    "closed_loop",
    "compute_gains",
    "gains",
    "kinematic_inconsistency",
    "open_loop",
    "path_errors",
    "saturate",
    "track",
]

"""Optimal-control transcription and solving (CasADi + IPOPT); no web code here."""

from planners.problem import Limits, Objective, PlanProblem, Waypoint
from planners.result import PlanResult, PlanStatus
from planners.solve import plan, warm_up

__all__ = [
    "Limits",
    "Objective",
    "PlanProblem",
    "PlanResult",
    "PlanStatus",
    "Waypoint",
    "plan",
    "warm_up",
]

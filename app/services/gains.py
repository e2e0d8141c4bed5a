"""Feedback gains along a plan (``POST /v1/plan`` with ``gains``) and the controller options
of a request. The gains are :func:`tracking.gains` (the same the closed loop of
``POST /v1/track`` uses); computed in the worker."""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.core.errors import ProblemError, internal_error, too_large
from app.schemas.common import ProblemCode
from app.schemas.gains import MAX_GAIN_ROWS, MAX_GAIN_VALUES, ControllerIn
from app.services.columns import DECIMALS, col, scalar
from model.params import RobotParams
from planners import Limits, PlanResult
from tracking import STATE_UNITS, ControllerOptions, Gains, Weights, gains

log = logging.getLogger("app.gains")

#: the field a too-large answer names: a lower rate gives fewer periods
RATE_FIELD = "gains.controller.rate"


def controller_options(c: ControllerIn) -> ControllerOptions:
    """The tracking package's options of a request's ``controller``."""
    weights = Weights(**(c.weights.model_dump(exclude_none=True) if c.weights else {}))
    # every field but the weights is the option of the same name
    return ControllerOptions(**c.model_dump(exclude={"weights"}), weights=weights)


def periods(duration: float, rate: float) -> int:
    """Number N of controller periods (gain rows) of a plan of ``duration`` [s] at ``rate``
    [Hz] (the grid of :func:`tracking.lqr.controller_grid`)."""
    return max(1, math.ceil(duration * rate - 1e-9))


def check_gains_size(duration: float, rate: float, max_rows: int = MAX_GAIN_ROWS) -> None:
    """A 413 ``too_large`` naming ``gains.controller.rate`` when the gains of a plan of
    ``duration`` at ``rate`` would have more than ``max_rows`` rows (and so more than
    :data:`MAX_GAIN_VALUES` numbers at the API's bound)."""
    n = periods(duration, rate)
    if n > max_rows:
        raise too_large(
            f"the gains of a {duration:.4g} s plan at {rate:.4g} Hz have {n} rows, more than "
            f"{max_rows} (at most {MAX_GAIN_VALUES} gain values); ask for a lower "
            "controller rate",
            max_rows,
            RATE_FIELD,
        )


def _matrix(values: NDArray[Any]) -> NDArray[np.float64]:
    """A finite C-contiguous float64 array of any shape, rounded like the columns."""
    arr = np.ascontiguousarray(np.asarray(values, dtype=np.float64))
    if not np.all(np.isfinite(arr)):
        raise internal_error("a computed gain is not finite")
    return np.round(arr, DECIMALS)


def gains_body(g: Gains, options: ControllerOptions) -> dict[str, Any]:
    """The ``gains`` object of a plan response (``app.schemas.gains.PlanGains``)."""
    return {
        "period": scalar(g.period),
        "t": col(g.t),
        "K": _matrix(g.gains),
        "holding": _matrix(g.holding),
        "state_names": list(g.state_names),
        "state_units": list(STATE_UNITS),
        "torque_limit": scalar(g.torque_limit),
        "controller": options.model_dump(mode="json"),
    }


def plan_gains(
    result: PlanResult,
    robot: RobotParams,
    limits: Limits,
    controller: ControllerIn,
    max_samples: int,
) -> dict[str, Any]:
    """The gains of a successful plan (in a worker): ``tracking.gains`` with the request's
    controller options, T_max = ``limits.motor_torque``; a problem when too large or not
    computable."""
    assert result.duration is not None
    options = controller_options(controller)
    check_gains_size(result.duration, options.rate, min(MAX_GAIN_ROWS, max_samples))
    try:
        with np.errstate(all="ignore"):
            g = gains(result, robot, limits, options)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        log.warning("gains raised", exc_info=True)
        raise _not_computable(type(exc).__name__) from None
    if not (np.all(np.isfinite(g.gains)) and np.all(np.isfinite(g.holding))):
        raise _not_computable("not finite")
    return gains_body(g, options)


def _not_computable(why: str) -> ProblemError:
    detail = (
        f"the plan was found but its feedback gains could not be computed ({why}); check that "
        "the robot and the controller weights are physically plausible, or ask without gains"
    )
    return ProblemError(
        ProblemCode.validation_error,
        422,
        detail,
        errors=[
            {"field": "gains", "loc": ["body", "gains"], "message": detail, "type": "value_error"}
        ],
    )


__all__ = ["check_gains_size", "controller_options", "gains_body", "periods", "plan_gains"]

"""Adapter between the service and the SRM drive simulation of :mod:`model.srm`.

All the service knows of the drive model is here: the default motor's name and
:func:`simulate_currents`, which runs ``simulate_drives`` along motor torque references and
motor speeds and shapes its :class:`DriveResult` into the ``currents`` object of the API
(:class:`app.schemas.plan.CurrentsOut`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from app.schemas.plan import CurrentsOptions
from app.services.columns import col, cols, scalar
from app.services.robot import model_data
from model.params import RobotParams
from model.srm import DriveResult, MotorParams, default_motor, simulate_drives

#: the number type of the current and torque columns: float32 keeps 7 significant digits
#: (far below the hysteresis band) and halves the size of the JSON
CURRENT_DTYPE = np.float32


def default_motor_name() -> str:
    """Name of the default motor (``model/data/default_motor.json``)."""
    return str(model_data("default_motor.json").get("name", "default"))


def effective_period(duration: float, options: CurrentsOptions, server_cap: int) -> float:
    """The output bucket [s]: the requested one, lengthened to respect the bucket caps."""
    cap = max(1, min(options.max_buckets, server_cap))
    return max(options.output_period, duration / cap)


def _pairs(values: NDArray[Any]) -> dict[str, float]:
    return {"left": scalar(values[0]), "right": scalar(values[1])}


def _phase_values(values: NDArray[Any]) -> dict[str, list[float]]:
    return {
        "left": [scalar(v) for v in values[0]],
        "right": [scalar(v) for v in values[1]],
    }


def _phase_cols(values: NDArray[Any]) -> dict[str, list[NDArray[Any]]]:
    return {"left": cols(values[0], CURRENT_DTYPE), "right": cols(values[1], CURRENT_DTYPE)}


def _pair_cols(values: NDArray[Any]) -> dict[str, NDArray[Any]]:
    return {"left": col(values[0], CURRENT_DTYPE), "right": col(values[1], CURRENT_DTYPE)}


def simulate_currents(
    robot: RobotParams,
    motor: MotorParams | None,
    t: NDArray[Any],
    torque_left: NDArray[Any],
    torque_right: NDArray[Any],
    motor_speed_left: NDArray[Any],
    motor_speed_right: NDArray[Any],
    options: CurrentsOptions,
    *,
    max_duration: float,
    max_buckets: int,
    parallel: bool = False,
    motor_name: str | None = None,
) -> tuple[dict[str, Any] | None, list[str]]:
    """Phase currents of both drives along the references, shaped for the API.

    Args:
        robot: the robot (gear ratio).
        motor: the motor (:class:`model.srm.MotorParams`); None for the default profile.
        t: (K,) sample times [s]; torque_*: (K,) motor torque references [N m];
            motor_speed_*: (K,) motor speeds [rad/s].
        options: output period, bucket cap and the request's ``envelope`` flag (also the
            per-bucket min/max phase currents and torques: :func:`phase_extremes`).
        max_duration: longest run simulated [s]; longer ones are skipped with a warning.
        max_buckets: the server's cap on buckets per phase.
        parallel: simulate the two motors in two threads.
        motor_name: the name reported in ``motor`` (default: the default motor's name).

    Returns:
        (the ``currents`` object or None, warnings).
    """
    duration = float(t[-1] - t[0])
    if duration > max_duration:
        return None, [
            f"currents skipped: the trajectory lasts {duration:.4g} s, longer than the "
            f"simulation cap of {max_duration:.4g} s"
        ]
    period = effective_period(duration, options, max_buckets)
    warnings: list[str] = []
    if period > options.output_period * (1 + 1e-9):
        warnings.append(
            f"currents output_period lengthened from {options.output_period:.4g} s to "
            f"{period:.4g} s by the bucket cap"
        )
    if motor is None:
        motor = default_motor()
    res = simulate_drives(
        robot,
        motor,
        t,
        torque_left,
        torque_right,
        motor_speed_left,
        motor_speed_right,
        output_period=period,
        parallel=parallel,
    )
    ripple = np.asarray(res.torque_ripple, dtype=float)
    out: dict[str, Any] = {
        "motor": motor_name or default_motor_name(),
        "phases": int(np.asarray(res.phase_current_mean).shape[1]),
        "output_period": scalar(res.output_period),
        "step": scalar(res.step),
        "t": col(res.t),
        "left": cols(res.phase_current_mean[0], CURRENT_DTYPE),
        "right": cols(res.phase_current_mean[1], CURRENT_DTYPE),
        "peak": _phase_values(np.asarray(res.peak_current)),
        "rms": _phase_values(np.asarray(res.rms_current)),
        "torque_ripple": _pair_cols(ripple),
        "torque_ripple_max": _pairs(ripple.max(axis=1) if ripple.size else np.zeros(2)),
        "torque_error_rms": _pairs(np.asarray(res.torque_error_rms)),
        "energy": {
            "copper": _pairs(np.asarray(res.copper_energy)),
            "bus": _pairs(np.asarray(res.bus_energy)),
            "mechanical": _pairs(np.asarray(res.mechanical_work)),
        },
        "untracked": {
            side: [
                {"start": scalar(a), "end": scalar(b)}
                for a, b in res.untracked_intervals[k]
                if math.isfinite(a) and math.isfinite(b)
            ]
            for k, side in enumerate(("left", "right"))
        },
    }
    with_extremes = options.envelope  # the API's name for the min/max option
    if with_extremes:
        out.update(phase_extremes(res))
    return out, warnings


def phase_extremes(res: DriveResult) -> dict[str, Any]:
    """The per-bucket min and max phase currents and the mean, min and max EM torques of a
    drive simulation (the fields ``currents.envelope`` adds; not the torque-speed envelope
    of ``limits.motor_envelope``)."""
    return {
        "current_min": _phase_cols(np.asarray(res.phase_current_min)),
        "current_max": _phase_cols(np.asarray(res.phase_current_max)),
        "torque_mean": _pair_cols(np.asarray(res.torque_mean)),
        "torque_min": _pair_cols(np.asarray(res.torque_min)),
        "torque_max": _pair_cols(np.asarray(res.torque_max)),
    }

"""A smooth 10 s example trajectory of a robot, for validation tests and the benchmark.

Motor torques (motor side, N m) are sums of smooth sin^2 bumps b(t; t0, t1) =
sin^2(pi (t - t0) / (t1 - t0)) on [t0, t1] (0 outside), so the references and their first
derivative are continuous:

    common     +A b(t; 0, 2)  - A b(t; 7, 9)           (A = 0.36 N m: 0 -> ~1.5 m/s -> 0)
    turning    -+D b(t; 2.5, 3.5)  +-D b(t; 4.5, 5.5)   (D = 0.1 N m: left -, right +; then back)
    surge      +C b(t; 5.8, 6.4)  - C b(t; 6.4, 7.0)    (C = 0.15 N m)

The states come from the direct problem (:func:`model.direct.simulate`, corrected eq. 9) from
rest, and the motor speeds from them: n (V -+ l omega) / r. With the default robot the motor
torques stay within +-0.6 N m and the motor speeds within about 0..160 rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from model.direct import simulate
from model.params import RobotParams
from model.srm.drives import motor_speeds_from_states

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ExampleTrajectory:
    """Samples of the example: t (K,) [s]; torque_left/right (K,) [N m]; motor_speed_left/right
    (K,) [rad/s]; states (K, 5) (x, y, psi, V, omega)."""

    t: FloatArray
    torque_left: FloatArray
    torque_right: FloatArray
    motor_speed_left: FloatArray
    motor_speed_right: FloatArray
    states: FloatArray


def _bump(t: FloatArray, t0: float, t1: float) -> FloatArray:
    x = (t - t0) / (t1 - t0)
    return np.asarray(np.where((x > 0.0) & (x < 1.0), np.sin(np.pi * x) ** 2, 0.0))


def example_torques(
    t: FloatArray, scale: float = 1.0, duration: float = 10.0
) -> tuple[FloatArray, FloatArray]:
    """(T_L, T_R) of the example at times t [s] (time axis scaled to ``duration``)."""
    s = np.asarray(t, dtype=np.float64) * (10.0 / duration)
    common = 0.36 * _bump(s, 0.0, 2.0) - 0.36 * _bump(s, 7.0, 9.0)
    common = common + 0.15 * _bump(s, 5.8, 6.4) - 0.15 * _bump(s, 6.4, 7.0)
    turn = 0.1 * _bump(s, 2.5, 3.5) - 0.1 * _bump(s, 4.5, 5.5)
    return scale * (common - turn), scale * (common + turn)


def example_trajectory(
    robot: RobotParams, duration: float = 10.0, sample_period: float = 0.01
) -> ExampleTrajectory:
    """The example trajectory of ``robot`` sampled every ``sample_period`` seconds."""
    t = np.arange(0.0, duration + 0.5 * sample_period, sample_period)
    tl, tr = example_torques(t, duration=duration)
    res = simulate(robot, np.zeros(5), t, np.column_stack([tl, tr]))
    wl, wr = motor_speeds_from_states(robot, res.states)
    return ExampleTrajectory(
        t=t,
        torque_left=tl,
        torque_right=tr,
        motor_speed_left=wl,
        motor_speed_right=wr,
        states=res.states,
    )

"""Path constraints of the planner, stated once and evaluated both in the NLP and in NumPy.

Every point of the trajectory carries the collocation state
``z = (x, y, psi, V, omega, T_L, T_R)`` (T motor-side torques, N m). The limit functions
below are CasADi expressions of z and the robot parameter vector p; the NLP imposes them at
every collocation point and the verifier evaluates the *same* functions on a dense grid.

Per-point limit values (:func:`limit_function`), all bounded symmetrically by the limit:

======================  ===========================================  =========================
name                    value                                        bound
======================  ===========================================  =========================
motor_torque            T_L, T_R                                     |.| <= T_max (exact: T is
                                                                     linear on each interval)
speed                   V                                            [0 or -v_max, v_max]
angular_speed           omega                                        |.| <= omega_max
motor_speed             n (V - l omega)/r, n (V + l omega)/r         |.| <= W
motor_power             T_L omega_m,L, T_R omega_m,R                 |.| <= P
lateral_acceleration    V omega                                      |.| <= a_lat
======================  ===========================================  =========================

The torque rate dT/dt = u is piecewise constant (one value per mesh interval), so
|u| <= R holds at every instant exactly.

The corridor of half-width w around segment k (from waypoint W_k to W_k+1, unit direction e,
length L) is the rectangle  |e x (P - W_k)| <= w,  -w <= e . (P - W_k) <= L + w,  imposed on
the points of segment k (see :func:`corridor_offsets`).
"""

from __future__ import annotations

from functools import cache, lru_cache

import casadi as ca

from model.dynamics import NP, wheel_speeds
from model.params import PARAM_ORDER
from model.vectorised import ColumnFunction, bind

NZ = 7  #: collocation state size (x, y, psi, V, omega, T_L, T_R)

#: Names of the rows of :func:`limit_function`, in order, with the limit field bounding each.
LIMIT_ROWS: tuple[tuple[str, str], ...] = (
    ("torque_left", "motor_torque"),
    ("torque_right", "motor_torque"),
    ("speed", "speed"),
    ("angular_speed", "angular_speed"),
    ("motor_speed_left", "motor_speed"),
    ("motor_speed_right", "motor_speed"),
    ("power_left", "motor_power"),
    ("power_right", "motor_power"),
    ("lateral_acceleration", "lateral_acceleration"),
)
#: Rows imposed as general constraints g (the others are simple bounds on z).
G_ROWS = (4, 5, 6, 7, 8)


@cache
def limit_function() -> ca.Function:
    """``limits(z[7], p[NP]) -> values[9]`` in the order of :data:`LIMIT_ROWS`."""
    z = ca.SX.sym("z", NZ)
    p = ca.SX.sym("p", NP)
    n = p[PARAM_ORDER.index("gear_ratio")]
    td_l, td_r = wheel_speeds(z[:5], p)
    wm_l, wm_r = n * td_l, n * td_r
    V, omega, T_L, T_R = z[3], z[4], z[5], z[6]
    values = ca.vertcat(T_L, T_R, V, omega, wm_l, wm_r, T_L * wm_l, T_R * wm_r, V * omega)
    return ca.Function("limits", [z, p], [values], ["z", "p"], ["values"])


@lru_cache(maxsize=32)
def limit_columns(p: tuple[float, ...]) -> ColumnFunction:
    """:func:`limit_function` for the robot of parameter vector ``p`` (folded in), evaluated
    on many columns at once (:mod:`model.vectorised`): ``(z [7, K]) -> values [9, K]``."""
    return ColumnFunction(bind(limit_function(), 1, p))


def corridor_offsets(z: ca.SX, w0: ca.SX, w1: ca.SX) -> ca.SX:
    """(lateral, longitudinal) offset [m] of z's position from the segment w0 -> w1."""
    d = w1 - w0
    length = ca.sqrt(ca.sumsqr(d))
    e = d / length
    rel = z[0:2] - w0
    return ca.vertcat(e[0] * rel[1] - e[1] * rel[0], e[0] * rel[0] + e[1] * rel[1])

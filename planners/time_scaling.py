"""A plan slowed down uniformly in time: the same path, every speed divided by k.

For k >= 1 and a plan z(t) of duration T, the plan

    x_k(t) = x(t / k),  y_k(t) = y(t / k),  psi_k(t) = psi(t / k),
    V_k(t) = V(t / k) / k,  omega_k(t) = omega(t / k) / k

drives the same path in k T. Its kinematics (x' = V cos psi, y' = V sin psi, psi' = omega)
hold as the plan's did (both sides scale by 1/k); accelerations scale by 1/k^2, their rates
by 1/k^3. So the ratios of the speed limits (speed, angular speed, motor speed) fall by 1/k,
the lateral acceleration's (V omega) by 1/k^2, and the torque of eq. (15), whose inertial and
gyroscopic terms scale by 1/k^2 and whose viscous term by 1/k, falls by about 1/k^2 where
those terms dominate (the rolling resistance does not scale). Stops stay stops and the path,
hence the corridor, is the plan's. What does not scale: a fixed duration, a moving start
state, a forward-only bound the plan breaks (V < 0 stays negative).

In the collocation representation (:class:`planners.sampling.Solution`) this is exact: every
mesh interval is stretched by k (h -> k h); the polynomials of x, y, psi keep their values at
the points, those of V and omega are divided by k (so their time derivatives by k^2), and the
motor torques at the points, which the open-loop re-simulation follows linearly, are eq. (15)
of the scaled motion (:func:`model.dynamics.wheel_torques_for`).
"""

from __future__ import annotations

import numpy as np

from model.dynamics import wheel_torques_for
from planners.collocation import radau_points
from planners.problem import PlanProblem
from planners.sampling import Solution


def slowed_down(problem: PlanProblem, sol: Solution, k: float) -> Solution:
    """``sol`` driven k >= 1 times slower (module docstring); a ValueError for k < 1 or a
    non-finite k."""
    if not np.isfinite(k) or k < 1.0:
        raise ValueError(f"a slow-down factor must be finite and at least 1, not {k!r}")
    c = radau_points()  # (0, c1, c2, 1)
    t_end = np.append(sol.t_start[1:], sol.duration)
    # every collocation point's time; the interval's end exactly where the next one starts
    # (a mesh point belongs to the interval it ends, whose polynomial is collocated there)
    inner = sol.t_start[:, None] + c[None, 1:-1] * sol.h[:, None]
    t = np.concatenate([[0.0], np.column_stack([inner, t_end]).ravel()])
    _, zdot = sol.evaluate(t)
    Z = sol.Z.copy()
    Z[:, 3:5] /= k
    robot = problem.robot
    wheel = wheel_torques_for(robot, Z[:, :5], zdot[:, 3:5] / k**2)
    Z[:, 5:7] = wheel / (robot.gear_efficiency * robot.gear_ratio)
    return Solution.from_parts(sol.layout, Z, sol.h * k)

"""Lumped inertia and the coefficients of eq. (6), (8) and corrected (10).

Written once for any number type that supports + - * / (Python floats, NumPy arrays and
CasADi SX symbols alike), so the numeric properties of :class:`model.params.RobotParams`
and the symbolic dynamics of :mod:`model.dynamics` share one definition.
"""

from __future__ import annotations

from typing import Any, NamedTuple

Num = Any  # float | numpy.ndarray | casadi.SX: anything with field arithmetic


class Coefficients(NamedTuple):
    """Coefficients of the corrected eq. (9)-(10).

    m   [kg]        lumped translational mass            (8)
    J   [kg m^2]    lumped yaw inertia about Q           (8)
    a45 [m]         m1 a / m                             (10)
    m4  [1/(kg m)]  1 / (m r)                            (10)
    a54 [1/m]       -m1 a / J  (times kg m^2/kg -> 1/m)  (10)
    m5  [1/(kg m^2)] l / (J r)                           (10, corrected)
    """

    m: Num
    J: Num
    a45: Num
    m4: Num
    a54: Num
    m5: Num


def reduced_spin_inertia(J_ky: Num, n: Num, J_ry: Num) -> Num:
    """J_y = J_ky + n^2 J_ry [kg m^2]: one wheel with its motor rotor seen at the wheel (6)."""
    return J_ky + n**2 * J_ry


def lumped_mass(m1: Num, m_k: Num, r: Num, J_y: Num) -> Num:
    """m = m1 + 2 m_k + 2 J_y / r^2 [kg] (8)."""
    return m1 + 2 * m_k + 2 * J_y / r**2


def lumped_inertia(J1: Num, J_kz: Num, m: Num, m1: Num, l: Num, a: Num) -> Num:
    """J = J1 + 2 J_kz + (m - m1) l^2 + m1 a^2 [kg m^2] (8)."""
    return J1 + 2 * J_kz + (m - m1) * l**2 + m1 * a**2


def coefficients(
    m1: Num,
    m_k: Num,
    r: Num,
    l: Num,
    a: Num,
    J1: Num,
    J_kz: Num,
    J_ky: Num,
    n: Num,
    J_ry: Num,
) -> Coefficients:
    """All coefficients of eq. (8) and (10) from the physical parameters."""
    J_y = reduced_spin_inertia(J_ky, n, J_ry)
    m = lumped_mass(m1, m_k, r, J_y)
    J = lumped_inertia(J1, J_kz, m, m1, l, a)
    return Coefficients(
        m=m,
        J=J,
        a45=m1 * a / m,
        m4=1 / (m * r),
        a54=-m1 * a / J,
        m5=l / (J * r),
    )

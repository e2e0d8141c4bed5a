"""The SRM torque-speed envelope as planner limits (option ``limits.motor_envelope``).

:func:`model.srm.envelope` gives the largest mean torque the drive delivers at motor speed
w on its bus, motoring and braking (flat at low speed, then falling as the back-EMF eats the
bus voltage; in this drive the braking curve falls first). The planner's NLP has smooth,
sign-symmetric limits |T| <= T_max, |T w| <= P and |w| <= W, so this module takes
E(w) = min(motoring(w), braking(w)) and chooses the largest such limits *inside* it:

    w_b   = the speed where E falls to ``BASE_FRACTION`` of E(0),
    W     = the speed where E falls to ``SPEED_CAP_FRACTION`` of E(0),
    T_env = min E(w) for w in [0, w_b],
    P_env = min E(w) w for w in [w_b, W],

so min(T_env, P_env / |w|) <= E(w) for every |w| <= W (checked on the envelope's samples).
They tighten the request's own motor_torque, motor_power and motor_speed (the smaller wins).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.srm import MotorParams, envelope

SPEED_CAP_FRACTION = 0.25
BASE_FRACTION = 0.95


@dataclass(frozen=True)
class EnvelopeLimits:
    """Inner approximation of a motor's envelope: torque [N m], power [W], speed [rad/s]."""

    motor_torque: float
    motor_power: float
    motor_speed: float


def envelope_limits(motor: MotorParams) -> EnvelopeLimits:
    """The limits of the module docstring for ``motor``."""
    env = envelope(motor)
    w, e = env.speeds, np.minimum(env.motoring, env.braking)

    def first_below(fraction: float) -> float:
        idx = np.flatnonzero(e < fraction * e[0])
        return float(w[idx[0]]) if idx.size else float(w[-1])

    w_base, w_cap = first_below(BASE_FRACTION), first_below(SPEED_CAP_FRACTION)
    t_env = float(np.min(e[w <= w_base]))
    fall = (w >= w_base) & (w <= w_cap)
    p_env = float(np.min(e[fall] * w[fall])) if fall.any() else t_env * w_cap
    return EnvelopeLimits(motor_torque=t_env, motor_power=p_env, motor_speed=w_cap)

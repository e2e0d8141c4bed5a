"""Torque-speed envelope of a motor at its bus voltage, from the switching-level simulation.

Definition. At rotor speed omega >= 0 the envelope value is the largest torque reference
T* >= 0 whose **mean** electromagnetic torque the drive delivers to within
``DEFICIT_TOLERANCE`` (2 %) below and ``EXCESS_TOLERANCE`` (5 %) above (an excess marks a
current the drive no longer controls, e.g. self-excitation when generating at high speed):

    T_env(omega) = max { T* : (1 - 0.02) T* <= mean T(omega, T*) <= (1 + 0.05) T* },

with the mean taken over two electrical periods (2 tau_r / omega, i.e. 2 m strokes) after one
period of settling, at constant speed, with the drive's own TSF, hysteresis control, current
limit and bus voltage (:func:`model.srm.harness.constant_speed_run`). It is found by bisection
(``BISECTION_STEPS`` halvings) in [0, T_sat / 0.98], T_sat being the mean torque with a
saturated reference. At omega = 0 the same definition is applied to the ideal current-fed
drive (:meth:`TorqueSharing.ideal_torque` averaged over a stroke, with the references clamped
at I_max - b, the largest mean current the hysteresis loop holds under the limit): below a few
percent of the base speed the simulated drive tracks its references exactly.

Two curves are computed: ``motoring`` (T* > 0 at omega > 0: quadrants I and, by the mirror
symmetry of the machine, III) and ``braking`` (|T*| for T* < 0 at omega > 0: quadrants II, IV).
:meth:`TorqueSpeedEnvelope.limit` picks the curve from the signs of speed and torque.

Speed grid: the top speed omega_top is found by doubling from 50 rad/s until the motoring
envelope falls below ``TOP_FRACTION`` (5 %) of its standstill value; the grid is then
``N_SPEEDS`` points evenly spaced on [0, omega_top], refined by inserting midpoints wherever
either curve drops by more than ``REFINE_DROP`` (5 %) of the standstill value between two
neighbours (down to ``MIN_SPACING`` = 4 rad/s). Each curve is then made non-increasing
in speed by a running minimum (a conservative limit; it removes the bisection's scatter of
about 1 % and isolated points where an uncontrolled, self-excited current happens to land in
the tolerance). Between points the envelope is linear, beyond omega_top it is held at its
last value.

The base speed is the speed where the motoring envelope has fallen to ``BASE_FRACTION``
(95 %) of its standstill value (linear interpolation on the grid).

Caching: :func:`envelope` is memoised per parameter set; the default motor's envelope is also
stored in ``model/data/default_motor.json`` (key ``"envelope"``) with the SHA-256 of the motor
parameters, of these settings and of the simulation code, and is used only when all match
(otherwise it is recomputed on first use, about 2 s). Regenerate it with
``python -m model.srm envelope --write``.

Any other motor's envelope (a request's own ``motor`` with ``limits.motor_envelope``, a
profile's motor) costs 2-7 s of simulation the first time; each one computed is kept on disk
under its :func:`motor_key` and read by later processes (:mod:`model.srm.envelope_cache`,
a module of its own so that editing it does not change the key).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from model.srm import envelope_cache
from model.srm.harness import constant_speed_run
from model.srm.motor import DEFAULT_CONTROL_PERIOD, DEFAULT_STEP
from model.srm.params import MotorParams, _profile_data, default_motor
from model.srm.tables import drive_tables, torque_sharing_of

FloatArray = NDArray[np.float64]

ENVELOPE_VERSION = 1
DEFICIT_TOLERANCE = 0.02
EXCESS_TOLERANCE = 0.05
BISECTION_STEPS = 9
N_SPEEDS = 25
TOP_FRACTION = 0.05
BASE_FRACTION = 0.95
REFINE_DROP = 0.05
MIN_SPACING = 4.0
MAX_REFINEMENTS = 40
FIRST_SPEED = 50.0
MAX_DOUBLINGS = 10
SETTLE_PERIODS = 1.0
MEASURE_PERIODS = 2.0


@dataclass(frozen=True)
class TorqueSpeedEnvelope:
    """Envelope of one motor (see the module docstring). SI units.

    speeds: (S,) [rad/s], speeds[0] = 0; motoring, braking: (S,) torque magnitudes [N m];
    base_speed [rad/s]; standstill_torque = motoring[0] [N m].
    """

    speeds: FloatArray
    motoring: FloatArray
    braking: FloatArray
    base_speed: float

    @property
    def standstill_torque(self) -> float:
        """Motoring envelope at zero speed [N m]."""
        return float(self.motoring[0])

    def limit(self, speed: ArrayLike, torque_sign: ArrayLike = 1.0) -> FloatArray:
        """Largest |torque| [N m] at motor speed ``speed`` [rad/s] for torques of sign
        ``torque_sign``: the motoring curve where speed * sign >= 0, the braking one otherwise.
        """
        w = np.asarray(speed, dtype=np.float64)
        sg = np.asarray(torque_sign, dtype=np.float64)
        aw = np.abs(w)
        mot = np.interp(aw, self.speeds, self.motoring)
        brk = np.interp(aw, self.speeds, self.braking)
        return np.asarray(np.where(w * sg >= 0.0, mot, brk), dtype=np.float64)


def _settings() -> dict[str, Any]:
    return {
        "version": ENVELOPE_VERSION,
        "step": DEFAULT_STEP,
        "control_period": DEFAULT_CONTROL_PERIOD,
        "deficit_tolerance": DEFICIT_TOLERANCE,
        "excess_tolerance": EXCESS_TOLERANCE,
        "bisection_steps": BISECTION_STEPS,
        "n_speeds": N_SPEEDS,
        "refine_drop": REFINE_DROP,
        "min_spacing": MIN_SPACING,
        "top_fraction": TOP_FRACTION,
        "base_fraction": BASE_FRACTION,
        "settle_periods": SETTLE_PERIODS,
        "measure_periods": MEASURE_PERIODS,
    }


#: modules whose source the envelope depends on (their text is part of the cache key)
_CODE_MODULES = (
    "drive.py",
    "tables.py",
    "tsf.py",
    "magnetics.py",
    "motor.py",
    "harness.py",
    "envelope.py",
)


@cache
def _code_digest() -> str:
    h = hashlib.sha256()
    pkg = resources.files("model.srm")
    for name in _CODE_MODULES:
        h.update(pkg.joinpath(name).read_bytes())
    return h.hexdigest()


def motor_key(motor: MotorParams) -> str:
    """SHA-256 of the motor parameters, the envelope settings and the simulation code."""
    blob = json.dumps(
        {"motor": motor.model_dump(mode="json"), "settings": _settings(), "code": _code_digest()},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def mean_torque(motor: MotorParams, speed: float, torque: float) -> float:
    """Mean EM torque [N m] at constant speed and reference (after settling; see module)."""
    tab = drive_tables(motor)
    period = tab.pitch / speed
    run = constant_speed_run(
        motor,
        speed,
        torque,
        (SETTLE_PERIODS + MEASURE_PERIODS) * period,
        output_period=SETTLE_PERIODS * period,
    )
    keep = run.t >= run.t[0] + 0.5 * SETTLE_PERIODS * period
    w = run.duration[keep]
    return float(np.sum(run.torque_mean[keep] * w) / np.sum(w))


def _standstill_mean(motor: MotorParams, torque: float) -> float:
    tsf = torque_sharing_of(motor)
    theta = np.linspace(0.0, tsf.stroke, 2001)[:-1]
    # the drive keeps i <= I_max with the band's top, so its largest mean current is I_max - b
    limit = motor.current_limit - motor.hysteresis_band
    return float(np.mean(tsf.ideal_torque(theta, torque, limit)))


def _tracked(produced: float, reference: float) -> bool:
    return (1.0 - DEFICIT_TOLERANCE) * reference <= produced <= (1.0 + EXCESS_TOLERANCE) * reference


def _largest_tracked(mean_of: Any, t_sat_ref: float) -> float:
    """Bisection for the largest tracked T (see module) in [0, T_sat / (1 - tol)].

    ``mean_of(T)`` returns the produced mean torque for the reference magnitude T, with the
    sign of the quadrant removed (positive when it has the reference's sign).
    """
    t_sat = max(float(mean_of(t_sat_ref)), 0.0)
    hi = t_sat / (1.0 - DEFICIT_TOLERANCE)
    if hi <= 0.0:
        return 0.0
    if _tracked(float(mean_of(hi)), hi):
        return hi
    lo = 0.0
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if _tracked(float(mean_of(mid)), mid):
            lo = mid
        else:
            hi = mid
    return lo


def _envelope_at(motor: MotorParams, speed: float, sign: float) -> float:
    t_sat = drive_tables(motor).torque_scale
    if speed <= 0.0:
        return _largest_tracked(lambda T: sign * _standstill_mean(motor, sign * T), t_sat)
    return _largest_tracked(lambda T: sign * mean_torque(motor, speed, sign * T), t_sat)


def compute_envelope(motor: MotorParams) -> TorqueSpeedEnvelope:
    """Compute the envelope by simulation (about a second for the default motor)."""
    t0 = _envelope_at(motor, 0.0, 1.0)
    top = FIRST_SPEED
    for _ in range(MAX_DOUBLINGS):
        if _envelope_at(motor, top, 1.0) < TOP_FRACTION * t0:
            break
        top *= 2.0
    speeds = list(np.linspace(0.0, top, N_SPEEDS))
    mot = [t0] + [_envelope_at(motor, float(w), 1.0) for w in speeds[1:]]
    brk = [_envelope_at(motor, float(w), -1.0) for w in speeds]
    # refine where a curve drops steeply, so linear interpolation stays close to the truth
    for _ in range(MAX_REFINEMENTS):
        j = next(
            (
                j
                for j in range(len(speeds) - 1)
                if speeds[j + 1] - speeds[j] > MIN_SPACING
                and max(abs(mot[j] - mot[j + 1]), abs(brk[j] - brk[j + 1])) > REFINE_DROP * t0
            ),
            None,
        )
        if j is None:
            break
        w = 0.5 * (speeds[j] + speeds[j + 1])
        speeds.insert(j + 1, w)
        mot.insert(j + 1, _envelope_at(motor, w, 1.0))
        brk.insert(j + 1, _envelope_at(motor, w, -1.0))
    speeds_a = np.asarray(speeds, dtype=np.float64)
    # a limit for the planner: never rising with speed (running minimum, conservative)
    mot_a = np.minimum.accumulate(np.asarray(mot, dtype=np.float64))
    brk_a = np.minimum.accumulate(np.asarray(brk, dtype=np.float64))
    return TorqueSpeedEnvelope(
        speeds=speeds_a, motoring=mot_a, braking=brk_a, base_speed=_base_speed(speeds_a, mot_a)
    )


def _base_speed(speeds: FloatArray, mot: FloatArray) -> float:
    target = BASE_FRACTION * mot[0]
    below = np.nonzero(mot < target)[0]
    if below.size == 0:
        return float(speeds[-1])
    k = int(below[0])
    if k == 0:
        return 0.0
    w0, w1, y0, y1 = speeds[k - 1], speeds[k], mot[k - 1], mot[k]
    return float(w0 + (target - y0) * (w1 - w0) / (y1 - y0))


def _stored(motor: MotorParams) -> TorqueSpeedEnvelope | None:
    """The envelope stored in default_motor.json, if it was made for this motor."""
    try:
        entry = _profile_data("default_motor.json").get("envelope")
    except (FileNotFoundError, json.JSONDecodeError):  # pragma: no cover - broken install
        return None
    return _from_curves(envelope_cache.curves_of(entry, motor_key(motor)))


def _from_curves(curves: envelope_cache.Curves | None) -> TorqueSpeedEnvelope | None:
    """The envelope of ``curves`` (:func:`model.srm.envelope_cache.curves_of`), if any."""
    if curves is None:
        return None
    speeds, motoring, braking, base = curves
    return TorqueSpeedEnvelope(speeds=speeds, motoring=motoring, braking=braking, base_speed=base)


@cache
def envelope(motor: MotorParams) -> TorqueSpeedEnvelope:
    """The motor's envelope: stored (default motor), cached on disk by an earlier process
    (:mod:`model.srm.envelope_cache`) or computed, once per process."""
    stored = _stored(motor)
    if stored is not None:
        return stored
    key = motor_key(motor)
    found = _from_curves(envelope_cache.read(key))
    if found is not None:
        return found
    env = compute_envelope(motor)
    envelope_cache.write(key, env.speeds, env.motoring, env.braking, env.base_speed)
    return env


def torque_speed_envelope(motor: MotorParams) -> tuple[FloatArray, FloatArray]:
    """(speeds [rad/s], motoring torque limit [N m]) of the motor, for the planner.

    Speeds start at 0; evaluate between points with linear interpolation (or use
    :func:`envelope_torque`). Braking limits: ``envelope(motor).braking``.
    """
    env = envelope(motor)
    return env.speeds.copy(), env.motoring.copy()


def envelope_torque(
    motor: MotorParams, speed: ArrayLike, torque_sign: ArrayLike = 1.0
) -> FloatArray:
    """Largest |motor torque| [N m] the drive delivers at ``speed`` [rad/s] for torques of sign
    ``torque_sign`` (motoring curve when speed * sign >= 0, braking curve otherwise)."""
    return envelope(motor).limit(speed, torque_sign)


def base_speed(motor: MotorParams) -> float:
    """Speed [rad/s] where the motoring envelope falls to 95 % of its standstill value."""
    return envelope(motor).base_speed


def write_default_envelope() -> Path:  # pragma: no cover - maintenance command
    """Compute the default motor's envelope and store it in ``model/data/default_motor.json``."""
    motor = default_motor()
    env = compute_envelope(motor)
    path = Path(str(resources.files("model").joinpath("data/default_motor.json")))
    data = json.loads(path.read_text("utf-8"))
    data["envelope"] = {
        "motor_key": motor_key(motor),
        "settings": _settings(),
        "note": "computed by `python -m model.srm envelope --write`; see model/srm/envelope.py",
        "speeds": [round(float(x), 6) for x in env.speeds],
        "motoring": [round(float(x), 6) for x in env.motoring],
        "braking": [round(float(x), 6) for x in env.braking],
        "base_speed": round(env.base_speed, 6),
    }
    path.write_text(json.dumps(data, indent=2) + "\n", "utf-8")
    return path

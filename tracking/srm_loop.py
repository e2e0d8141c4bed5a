"""The switching-level SRM drives in the tracking loop: :class:`SrmTorqueLoop`.

A :class:`tracking.plant.TorqueLoop` whose motors are the two wheel drives of
:mod:`model.srm` (asymmetric half-bridges, hysteresis current control, torque sharing, 2 us
step), advanced controller period by controller period by
:class:`model.srm.stepper.DriveStepper` with their phase flux linkages, currents, hysteresis
modes and rotor angles carried from one period to the next.

Coupling over one controller period [t0, t0 + h) with n RK4 substeps of h_p = h / n, the
plant's torque nodes at tau_q = t0 + q h_p / 2, q = 0 .. 2n (substep ends and midpoints):

- Torque reference: the controller's saturated command T_cmd (2, 2n + 1) at the nodes,
  linearly interpolated in between, is each drive's motor torque reference (motor side of
  the gear: the torque T of the robot model, eq. 6 and 9, which already contains the rotor
  inertia n^2 J_ry). The drive itself asks its current loop for T* = T_cmd + B_m omega_m
  (B_m the motor's viscous friction, not in the robot model; 0 for the default motor) and
  passes T_em - B_m omega_m to the gear, as in :func:`model.srm.simulate_drives`.
- Speed: the motor speeds omega_m = n (thetadot_L, thetadot_R) of the plant state s(t0),
  with the wheel speeds of :func:`model.dynamics.wheel_speeds` ((V -+ l omega) / r) and the
  plant's own gear ratio n, wheel radius and half track, are held over the period
  (zero-order hold): the drive does not see the speed change within the period (at most
  |Vdot| h / r n ~ 0.04 rad/s of the ~150 rad/s at the default robot's 1.5 m/s^2, 10 ms).
- Delivered torque: the drive's mean motor torque B_i over the half-substeps
  [t0 + i h_p / 2, t0 + (i + 1) h_p / 2), i = 0 .. 2n - 1 (the mean of its samples at the
  10 us control ticks; in whole drive steps: when h_p / 2 is not a whole number of steps the
  last bucket takes the remainder), assigned to the nodes as the mean over a window of one
  substep h_p centred on the node, truncated to the period at its two ends:

      T_0 = B_0,   T_q = (B_q-1 + B_q) / 2  (0 < q < 2n),   T_2n = B_2n-1.

  RK4 weighs the nodes of a substep by (1, 4, 1) / 6 (Simpson); with these values every
  half-substep mean gets the weight h_p / 2, so the torque impulse the plant receives over
  each period, sum over substeps of h_p (T_2j + 4 T_2j+1 + T_2j+2) / 6, is exactly the
  drive's integral of T_em - B_m omega_m over the period (up to the sampling of T_em at the
  ticks); within a period it is redistributed between neighbouring substeps by at most
  h_p (B_2j-1 - B_2j - B_2j+1 + B_2j+2) / 12. Every node value is a convex combination of
  bucket means, so it never exceeds the largest of them.

The drive's torque ripple (hundreds of Hz to kHz at the robot's speeds) is therefore
averaged over half a substep (0.5 ms at the default 1 kHz plant) and its mean tracking error
(a few per cent, ``docs/srm.md``) reaches the plant. :attr:`SrmTorqueLoop.stats` keeps what
the drives did over the whole run: the largest bucket-mean torque, the largest deviation
of a period's mean torque from its command, the peak phase current, the tracked and flagged
buckets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from model.dynamics import FloatArray, wheel_speeds
from model.params import RobotParams
from model.srm import DEFAULT_CONTROL_PERIOD, DEFAULT_STEP, DriveStep, DriveStepper, MotorParams


@dataclass
class SrmLoopStats:
    """What the drives did over the periods delivered so far (SI units; left, right).

    periods: controller periods delivered; buckets: half-substep buckets per motor.
    max_bucket_torque: (2,) largest |mean motor torque| of a bucket [N m].
    max_period_torque: (2,) largest |mean motor torque| over a controller period [N m].
    max_period_error: (2,) largest |period mean torque - period mean command| [N m].
    sum_abs_error, sum_abs_command: (2,) sums over the periods of |mean torque - mean command|
    and |mean command| [N m] (their ratio is the mean relative tracking error).
    peak_current: (2,) largest phase current [A]; flagged_buckets: (2,) buckets where the
    drive could not deliver its reference (:func:`model.srm.motor.tracking_flags`).
    """

    periods: int = 0
    buckets: int = 0
    max_bucket_torque: FloatArray = field(default_factory=lambda: np.zeros(2))
    max_period_torque: FloatArray = field(default_factory=lambda: np.zeros(2))
    max_period_error: FloatArray = field(default_factory=lambda: np.zeros(2))
    sum_abs_error: FloatArray = field(default_factory=lambda: np.zeros(2))
    sum_abs_command: FloatArray = field(default_factory=lambda: np.zeros(2))
    peak_current: FloatArray = field(default_factory=lambda: np.zeros(2))
    flagged_buckets: FloatArray = field(default_factory=lambda: np.zeros(2))

    @property
    def mean_relative_error(self) -> FloatArray:
        """(2,) sum |mean T - mean T_cmd| / sum |mean T_cmd| over the periods [-]."""
        return np.asarray(
            self.sum_abs_error / np.maximum(self.sum_abs_command, 1e-300), dtype=np.float64
        )


class SrmTorqueLoop:
    """:class:`tracking.plant.TorqueLoop` with the switching-level drives of :mod:`model.srm`.

    Args:
        plant: the simulated robot's parameters (gear ratio, wheel radius, half track for the
            motor speeds).
        motor: both wheels' motor and drive; the default profile
            (``model/data/default_motor.json``) when None.
        step: the drives' simulation step [s] (default 2 us).
        control_period: the drives' digital reference update period [s] (10 us).

    The drives start de-energised at t = 0 with the rotors at ``initial_rotor_angle`` [rad]
    (one value or (left, right); 0, the default, is phase A's unaligned position), so one
    instance serves one run: :meth:`deliver` must be called for consecutive periods
    [t0, t0 + h) starting at t0 = 0 (checked).
    """

    name = "srm"

    def __init__(
        self,
        plant: RobotParams,
        motor: MotorParams | None = None,
        *,
        step: float = DEFAULT_STEP,
        control_period: float = DEFAULT_CONTROL_PERIOD,
        initial_rotor_angle: float | tuple[float, float] = 0.0,
    ) -> None:
        self.plant = plant
        self._pvec = plant.vector()
        self.drive = DriveStepper(
            motor,
            step=step,
            control_period=control_period,
            initial_rotor_angle=initial_rotor_angle,
        )
        self.motor = self.drive.motor
        self.stats = SrmLoopStats()
        #: the drives' output over the last period delivered (buckets of half a substep)
        self.last: DriveStep | None = None

    def motor_speeds(self, state: FloatArray) -> FloatArray:
        """(2,) motor speeds n (thetadot_L, thetadot_R) [rad/s] of a plant state (5,)."""
        wl, wr = wheel_speeds(np.asarray(state, dtype=float), self._pvec)
        return np.array([float(wl), float(wr)]) * self.plant.gear_ratio

    def deliver(
        self, t0: float, times: FloatArray, command: FloatArray, state: FloatArray
    ) -> FloatArray:
        """Advance both drives over [t0, times[-1]] and return the delivered motor torques.

        Args:
            t0: period start [s]; must be the time the drives have reached.
            times: (2n + 1,) equally spaced node times, times[0] = t0 [s].
            command: (2, 2n + 1) saturated motor torque commands at ``times`` [N m].
            state: (5,) plant state (x, y, psi, V, omega) at t0.

        Returns:
            (2, 2n + 1) delivered motor torques at the nodes [N m] (module docstring).
        """
        ts = np.asarray(times, dtype=float)
        cmd = np.asarray(command, dtype=float)
        q = ts.size
        if q < 3 or q % 2 == 0 or cmd.shape != (2, q):
            raise ValueError("times must be the 2n + 1 RK4 nodes of a period, command (2, 2n+1)")
        half = (ts[-1] - ts[0]) / (q - 1)
        if float(np.max(np.abs(np.diff(ts) - half))) > 1e-9 * half:
            raise ValueError("times must be equally spaced")
        if abs(self.drive.time - t0) > 0.5 * self.drive.step or abs(ts[0] - t0) > 1e-12:
            raise ValueError(f"the drives are at t = {self.drive.time} s, not at t0 = {t0} s")
        # the period in whole drive steps, to the drive step nearest the period's end (the
        # drive's clock cannot drift from the plant's); 2n buckets of n_half steps, the
        # remainder (when the node spacing is not a whole number of steps) added to the last
        step = self.drive.step
        n_total = round((ts[-1] - self.drive.t0) / step) - self.drive.steps
        n_half = n_total // (q - 1)
        if n_half < 1:
            raise ValueError(f"a node spacing of {half} s is shorter than a drive step ({step} s)")
        speeds = self.motor_speeds(state)
        out = self.drive.advance(n_total * step, ts, cmd, speeds, output_period=n_half * step)
        b = out.motor_torque_mean
        durations = out.duration
        if b.shape[1] == q:  # merge the remainder into the last bucket
            d = durations[-2:]
            b = np.concatenate([b[:, :-2], (b[:, -2:] @ d / np.sum(d))[:, None]], axis=1)
            durations = np.concatenate([durations[:-2], [np.sum(d)]])
        delivered = np.empty((2, q))
        delivered[:, 0] = b[:, 0]
        delivered[:, 1:-1] = 0.5 * (b[:, :-1] + b[:, 1:])
        delivered[:, -1] = b[:, -1]
        self._record(durations, b, cmd, out.peak_current, out.tracking_flag)
        self.last = out
        return delivered

    def _record(
        self,
        durations: FloatArray,
        buckets: FloatArray,
        command: FloatArray,
        peak: FloatArray,
        flags: np.ndarray,
    ) -> None:
        s = self.stats
        # period means: the drive's over its buckets; the command's by the trapezoidal rule
        # over the nodes (the command is linear between them)
        w = durations / np.sum(durations)
        mean_t = buckets @ w
        mean_c = 0.5 * (command[:, :-1] + command[:, 1:]) @ w
        s.periods += 1
        s.buckets += buckets.shape[1]
        s.max_bucket_torque = np.maximum(s.max_bucket_torque, np.max(np.abs(buckets), axis=1))
        s.max_period_torque = np.maximum(s.max_period_torque, np.abs(mean_t))
        s.max_period_error = np.maximum(s.max_period_error, np.abs(mean_t - mean_c))
        s.sum_abs_error = s.sum_abs_error + np.abs(mean_t - mean_c)
        s.sum_abs_command = s.sum_abs_command + np.abs(mean_c)
        s.peak_current = np.maximum(s.peak_current, np.max(peak, axis=1))
        s.flagged_buckets = s.flagged_buckets + np.sum(flags, axis=1)

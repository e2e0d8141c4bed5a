"""Evaluate a collocation solution between its points: states, derivatives, limits.

On interval j (start t_j, length h_j) the state is z(t) = sum_r l_r(tau) Z[3 j + r] with
tau = (t - t_j) / h_j and l_r the Lagrange basis of :mod:`planners.collocation`; its time
derivative is sum_r l_r'(tau) Z[3 j + r] / h_j.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from model.dynamics import FloatArray
from planners.collocation import DEGREE, lagrange_basis, radau_points
from planners.transcription import Layout


@dataclass(frozen=True)
class Solution:
    """A solved decision vector unpacked: Z (P, 7), U (N, 2), segment durations tau (S,),
    and the interval start times t_start (N,) and lengths h (N,) [s]."""

    layout: Layout
    Z: FloatArray
    U: FloatArray
    tau: FloatArray
    t_start: FloatArray
    h: FloatArray

    @classmethod
    def from_w(cls, layout: Layout, w: FloatArray) -> Solution:
        Z, U, h = layout.unpack(w)
        tau = layout.tau(w)
        t_start = np.concatenate([[0.0], np.cumsum(h)[:-1]])
        return cls(layout, Z, U, tau, t_start, h)

    @classmethod
    def from_parts(cls, layout: Layout, Z: FloatArray, h: FloatArray) -> Solution:
        """From the collocation states Z (P, 7) (torques linear on each interval) and h (N,)."""
        Z = np.asarray(Z, dtype=float)
        h = np.asarray(h, dtype=float)
        TM = Z[::DEGREE, 5:7]
        U = (TM[1:] - TM[:-1]) / h[:, None]
        seg = layout.segment_of_interval()
        tau = np.bincount(seg, weights=h, minlength=layout.n_segments).astype(float)
        t_start = np.concatenate([[0.0], np.cumsum(h)[:-1]])
        return cls(layout, Z, U, tau, t_start, h)

    def segments(self, first: int, last: int) -> Solution:
        """The part over segments ``first`` .. ``last - 1``, its clock starting at 0."""
        starts = np.concatenate([[0], np.cumsum(self.layout.intervals)])
        j0, j1 = int(starts[first]), int(starts[last])
        layout = Layout(self.layout.intervals[first:last], self.layout.families)
        return Solution.from_parts(layout, self.Z[DEGREE * j0 : DEGREE * j1 + 1], self.h[j0:j1])

    @staticmethod
    def concatenate(parts: list[Solution]) -> Solution:
        """Consecutive parts joined into one (each part starts where the previous ends)."""
        layout = Layout(
            tuple(n for p in parts for n in p.layout.intervals), parts[0].layout.families
        )
        Z = np.vstack([parts[0].Z[:1]] + [p.Z[1:] for p in parts])
        return Solution.from_parts(layout, Z, np.concatenate([p.h for p in parts]))

    def boundary_state(self, k: int) -> FloatArray:
        """The full collocation state (7,) at waypoint ``k`` (a segment boundary)."""
        return np.asarray(self.Z[int(self.layout.boundary_points()[k])], dtype=float).copy()

    @property
    def duration(self) -> float:
        return float(np.sum(self.tau))

    @property
    def waypoint_times(self) -> FloatArray:
        return np.concatenate([[0.0], np.cumsum(self.tau)])

    def point_times(self) -> FloatArray:
        """Time of every collocation point, shape (P,)."""
        c = radau_points()[1:]
        inner = (self.t_start[:, None] + self.h[:, None] * c[None, :]).ravel()
        return np.concatenate([[0.0], inner])

    @cached_property
    def _power_coefficients(self) -> FloatArray:
        """The state polynomial of every interval in powers of tau, C (4, N, 7): on interval
        j, z = ((C[0, j] tau + C[1, j]) tau + C[2, j]) tau + C[3, j]."""
        points = DEGREE * np.arange(self.h.size)[:, None] + np.arange(DEGREE + 1)[None, :]
        # C[p, j, c] = sum_r basis[r, p] (Z[3 j + r, c] - Z[3 j, c]) (basis: highest power
        # first), then C[3, j] = Z[3 j] (l_r(0) = delta_r0); taken relative to the interval's
        # start, the coefficients do not cancel the positions' magnitude
        start = self.Z[points[:, 0]]
        C: FloatArray = np.einsum("rp,jrc->pjc", lagrange_basis(), self.Z[points] - start[:, None])
        C[DEGREE] = start
        return np.ascontiguousarray(C)

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(z, zdot) at times ``t`` (shape (K,)), each shape (K, 7).

        Horner's rule on :attr:`_power_coefficients` gathered with ``np.take`` (several
        times faster than fancy indexing): z as above, zdot = ((3 C0 tau + 2 C1) tau + C2) / h_j."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        # a time on a mesh point belongs to the interval it ends (tau = 1 is collocated)
        j = np.clip(np.searchsorted(self.t_start, t, side="left") - 1, 0, self.h.size - 1)
        h = np.take(self.h, j)
        tau = np.clip((t - np.take(self.t_start, j)) / h, 0.0, 1.0)[:, None]
        c0, c1, c2, c3 = (np.take(c, j, axis=0) for c in self._power_coefficients)
        zdot = 3.0 * c0
        zdot *= tau
        zdot += 2.0 * c1
        zdot *= tau
        zdot += c2
        zdot /= h[:, None]
        z = c0
        z *= tau
        z += c1
        z *= tau
        z += c2
        z *= tau
        z += c3
        return z, zdot

    def evaluate_consistent(
        self, t: FloatArray, f_motor: Callable[[FloatArray], FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`evaluate`, but at t = 0 (the one point LGR does not collocate) the state
        derivative is taken from the dynamics ``f_motor(z) -> sdot`` (shape (K, 5))."""
        z, zdot = self.evaluate(t)
        at0 = np.asarray(t) <= 0.0
        if at0.any():
            zdot[at0, :5] = f_motor(z[at0])
        return z, zdot

    def dense_times(self, per_interval: int = 10) -> FloatArray:
        """``per_interval`` evenly spaced times in every interval plus the end, shape (N k + 1,)."""
        frac = np.concatenate([[0.02], np.arange(1, per_interval + 1) / per_interval])
        t = (self.t_start[:, None] + self.h[:, None] * frac[None, :]).ravel()
        return np.concatenate([[0.0], t])

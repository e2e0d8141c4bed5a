"""Direct collocation transcription of the planning problem, assembled from one interval.

Phases: one per waypoint segment k = 0..S-1 with its own duration tau_k, split into N_k mesh
intervals, N = sum N_k in all. The interval lengths h_j are decision variables (a moving
mesh), so the solver can put mesh points where the torques switch; each h_j is kept within
[H_MIN_FRACTION, H_MAX_FRACTION] x phi_j tau_k, phi_j a nominal share graded towards the
segment ends (:meth:`Layout.nominal_fractions`). Each interval carries the LGR degree-3
collocation of :mod:`planners.collocation` for

    sdot = f(s, T, p),   s = (x, y, psi, V, omega),

with f the corrected eq. (9) of :mod:`model.dynamics` (motor-side torques T = (T_L, T_R)).
The torques are linear on each interval, T(t_j + tau h_j) = (1 - tau) T_j + tau T_j+1, so
they are decision variables at the mesh points only; the torque rate
u_j = (T_j+1 - T_j) / h_j is constant per interval and |u_j| <= R is imposed as one ranged
row per torque (:class:`planners.constraints.TorqueRate`)

    -1 <= (T_j+1 - T_j) / (R h_j) <= 1,

so |T| <= T_max at the mesh points and |dT/dt| <= R hold at every instant.

**One interval, mapped.** Every interval has the same variables and rows; what tells
intervals and segments apart (which segment an interval belongs to, its nominal share, its
segment's corridor ends) are per-interval parameters, and waypoints, headings, stops and
limit values are bounds. So the NLP's structure depends only on N and the active limit
families, and it is assembled from one SX function of one interval (its rows, objective,
gradient, sparse Jacobian and the upper triangle of its Lagrangian Hessian), mapped over the N
intervals; the global Jacobian and Hessian are those blocks scattered by constant index
arrays. Building costs milliseconds and is nearly independent of N; the same built solver
serves every request with the same N and families (:class:`TranscriptionCache`).

Decision vector ``w = (head [8], block_0 [20], ..., block_N-1 [20], tail [1])`` (one more
in the head and in each block with the fixed-duration clock e; 16 per block without a
corridor, next paragraph):

- head: s_0 (5) and T_0 (2) at the start, c_-1 = 0 (and e_-1 = 0) (fixed);
- block j: the states at the three Radau points of interval j (3 x 5, the last is the
  interval's end, shared with the next interval: continuity is structural), T_j+1 (2),
  h_j, and three linear bookkeeping variables
  c_j = a_j c_j-1 + h_j (the time since its segment began; a_j = 0 at a segment's first
  interval, 1 otherwise), d_j = b_j d_j+1 + (1 - b_j) c_j (its segment's duration tau_k,
  passed back from the segment's last interval; b_j = 0 there, 1 otherwise) and
  e_j = e_j-1 + h_j (the time at its end; e_N-1 is the duration);
- tail: d_N = 0 (fixed).

**Interior positions eliminated.** The positions' derivatives V (cos psi, sin psi) read no
position, so their collocation equations at the two interior Radau points can be solved
for the interior positions,

    p_i = p_0 + h sum_k A[i, k] V_k (cos psi_k, sin psi_k),   i = 1, 2,   A = D[1:, 1:]^-1

(:func:`planners.collocation.integration_matrix`), and the end's equation becomes
p_3 = p_0 + h sum_k B_k V_k (cos psi_k, sin psi_k), B the quadrature weights. Where no row
and no bound reads an interior position (every layout without a corridor,
:attr:`Shape.positions` False), the block holds (psi, V, omega) at the two interior points
and all five states at the end only, and the interval has 3 x 3 + 2 collocation rows
instead of 15. It is the same NLP, with the same solutions: the eliminated positions enter
only their own rows, linearly. IPOPT's iterates differ only where a partial step leaves
those rows a residual (which the eliminated form never has), and its KKT system has 8 of
its 43 dimensions per interval fewer: about 20 % less time per iteration on new warehouse
routes (bench/README.md). :meth:`Layout.unpack` computes the interior positions with the
same formula.

Parameter vector ``q = (robot p [NP], T_scale, w_time, w_energy, w_reg, u_scale, R,
w_mesh / N, then per interval (phi_j, tau_ref,k, a_j, b_j, W_k [2], W_k+1 [2], w_rest,j))``.

Rows of interval j, in order (:data:`ROW_KINDS`): collocation defects (5 x 3, or 3 x 3 + 2
without the interior positions; = 0); at its three Radau points and at its midpoint
(tau = 1/2, where a product such as T omega_m of a linear T and a cubic omega_m is least
watched by the points) the rows of the active families
of :data:`planners.constraints.PATH_FAMILIES` (the limits imposed as rows of g whose limit
is given and, with a corridor, the two corridor offsets of its segment; a family whose
``rows_at_points`` is False, the corridor along the axes, has them at the midpoint only and
holds the Radau points by simple bounds), in the registry's order; for each active family
bounded by its hull (``PointFamily.hull``: the yaw rate and the motor speeds), the
Bernstein coefficients beta_1 .. beta_3 of each of its rows' cubics
(:func:`bernstein_matrix`, linear rows; without beta_3 where a simple bound holds it, as
for omega); the mesh-ratio row H_MIN <= h_j / (phi_j d_j) <= H_MAX; the two torque-rate
rows; the bookkeeping rows (= 0). Each limit that
bounds a quantity from both sides is one ranged row, not two one-sided ones: IPOPT's KKT
system carries a row and a slack for each inequality row, so the two ranged kinds are 6 of
its 49 dimensions per interval fewer than the four linear rate rows and two linear mesh rows
before them (9 % less time per iteration on new warehouse routes, bench/README.md).
The start point is not an interval's Radau point; its state is fixed by bounds.

Objective:  w_time sum h_j + w_energy int (T_L^2 + T_R^2) / T_scale^2 dt
            + w_reg int (u_L^2 + u_R^2) / u_scale^2 dt   (exact: Radau quadrature, and
                                                          h u^2 = (T_j+1 - T_j)^2 / h)
            + w_mesh mean_j ((h_j - phi_j tau_k) / (phi_j tau_ref,k))^2
            + sum_j w_rest,j ((T_L,j+1 + T_R,j+1) / T_scale)^2.

The mesh term is a convex quadratic in (h, d) (tau_ref,k, a reference duration of segment
k, is a parameter, see :func:`planners.bounds.nlp_parameters`). It makes the mesh unique
where the solution does not care where its points are and, being convex, it gives IPOPT
positive curvature along the mesh directions that the bilinear terms h_j f(z) of the defects
lack. Its price is a bias: the mesh moves less than it would for free, worth 0.05-0.25 % of
the duration; the refinement's gain estimate (:func:`planners.mesh.mesh_limited_segments`)
counts its pull.

**The rest term.** At a stop of a forward-only plan (V >= 0) the speed has a minimum, 0,
so its derivative vanishes there; eq. (9) at rest (V = omega = 0, where the friction terms
vanish) reads Vdot = m4 eta n (T_L + T_R), so the torques at a rest must sum to zero. The
collocation does not see it: V >= 0 holds at the Radau points only, and on new warehouse
routes at 0.5 m/s the NLP ended the braking at the last interval's second Radau point with
T_L + T_R = 0.12-0.26 N m at the stop (20-40 % of T_max), the cubic of V between that point
and the stop dipping to -0.5..-5.8 mm/s; refining the mesh halved the dip each time, and
every such segment took one to three more solves (and a plan could end `optimal` with V at
-1.4 mm/s). The term w_rest,j ((T_L + T_R) / T_scale)^2 at the end of each interval that
ends at an interior stop (w_rest,j = :data:`planners.bounds.REST_WEIGHT`, else 0: a
per-interval parameter, so no structure changes; :func:`planners.bounds.rest_weights`)
holds the sum there to about 1 % of T_max: a penalty, not a row, because a row in every
interval would cost every interval's KKT system two dimensions for the few that end at a
stop.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cache, cached_property
from pathlib import Path
from threading import Lock
from typing import Any

import casadi as ca
import numpy as np

from model.dynamics import NP, functions
from model.kinematics import planar_velocity
from model.native import compiled, library, native
from planners.collocation import (
    DEGREE,
    derivative_matrix,
    integrated_values,
    interpolation_matrix,
    quadrature_weights,
    radau_points,
)
from planners.constraints import (
    BOX_CORRIDOR,
    CORRIDOR,
    NZ,
    PATH_FAMILIES,
    TORQUE_RATE,
    Family,
    PointFamily,
    limit_function,
)

NU = 2  #: torques per point (T_L, T_R)
NS = NZ - NU  #: vehicle states per point (x, y, psi, V, omega)
#: global parameters after the robot's: T_scale, w_time, w_energy, w_reg, u_scale, rate,
#: w_mesh / N
N_QEXTRA = 7
NQG = NP + N_QEXTRA
#: per-interval parameters: phi_j, tau_ref,k, a_j, b_j, W_k (2), W_k+1 (2), w_rest,j
NQL = 9
TAIL = 1  #: d_N
#: the position columns (x, y) of a state
POSITION = slice(0, 2)
#: the states of an interval's interior Radau points that are variables without positions
INNER_STATES = tuple(range(POSITION.stop, NS))


@dataclass(frozen=True)
class Shape:
    """Sizes of the decision vector's parts. ``timed``: the plan has a fixed duration, so
    each block also carries e_j, the time at its interval's end (a minimum-time plan needs no
    clock: its objective sums the h_j, and one variable less per interval in the coupling
    between intervals keeps MUMPS's fronts smaller). ``positions``: the interval's two
    interior Radau points carry their positions (x, y) as variables, which a corridor needs
    (its rows and simple bounds are on them); without a corridor no row or bound reads them,
    and they are the eliminated form of their collocation equations (module docstring)."""

    timed: bool
    positions: bool = True

    def point_columns(self, r: int) -> tuple[int, ...]:
        """The state columns of Radau point r = 0, 1, 2 of a block that are variables."""
        return tuple(range(NS)) if self.positions or r == DEGREE - 1 else INNER_STATES

    def point_offset(self, r: int) -> int:
        """Offset in a block of Radau point r's first state variable."""
        return sum(len(self.point_columns(k)) for k in range(r))

    @property
    def block_states(self) -> int:
        return self.point_offset(DEGREE)

    @property
    def t_offset(self) -> int:
        """Offset in a block of T_j+1; h_j, c_j, d_j (and e_j) follow it."""
        return self.block_states

    @property
    def h_offset(self) -> int:
        return self.t_offset + NU

    @property
    def c_offset(self) -> int:
        return self.h_offset + 1

    @property
    def d_offset(self) -> int:
        return self.h_offset + 2

    @property
    def e_offset(self) -> int:
        return self.h_offset + 3

    @property
    def head(self) -> int:
        """s_0, T_0, c_-1 (and e_-1)."""
        return NS + NU + 1 + int(self.timed)

    @property
    def block(self) -> int:
        """Three Radau points' states, T_j+1, h_j, c_j, d_j (and e_j)."""
        return self.block_states + NU + 3 + int(self.timed)

    @property
    def local(self) -> int:
        """One interval's local vector: s_j, T_j, c_j-1 (, e_j-1), block j, d_j+1."""
        return self.head + self.block + 1

    @property
    def links(self) -> int:
        return 2 + int(self.timed)

    @property
    def defects(self) -> int:
        """Collocation rows of one interval: 5 x 3, or 3 x 3 + 2 where the interior
        positions are eliminated (the end position's integral form only)."""
        n_pos = POSITION.stop - POSITION.start
        return NS * DEGREE if self.positions else len(INNER_STATES) * DEGREE + n_pos


def shape_of(families: tuple[str, ...]) -> Shape:
    corridor = CORRIDOR.name in families or BOX_CORRIDOR.name in families
    return Shape(timed="duration" in families, positions=corridor)


CACHE_SIZE = 160
HINTS_SIZE = 256
H_MIN_FRACTION = 0.5
H_MAX_FRACTION = 2.0
#: depth of the nominal mesh grading towards both ends of a segment (see
#: :meth:`Layout.nominal_fractions`), where torques ramp at starts, stops and corners
GRADING = 0.6
#: largest weight w_mesh [s] of the convex mesh term of the objective (see the module
#: docstring; the weight of one request comes from :func:`planners.bounds.mesh_weight`)
MESH_WEIGHT = 1.0
#: smallest weight, for torques that may jump (no effective rate limit)
MESH_WEIGHT_MIN = 0.1
#: the wall-clock deadline is checked every this many IPOPT iterations (a Python callback
#: on every iteration cost 5 % of a cached docking solve; 5 iterations are 10-100 ms)
DEADLINE_CHECK_EVERY = 5
#: optional constraint families that add rows to g when present (the registry's)
FAMILIES: tuple[str, ...] = tuple(PATH_FAMILIES)
N_MESH_ROWS = 1
N_RATE_ROWS = NU


def layout_family_sets() -> list[tuple[str, ...]]:
    """The families of every layout an NLP can have: each of :func:`family_sets`, with and
    without the fixed-duration clock (``"duration"``)."""
    return [(*subset, *timed) for subset in family_sets() for timed in ((), ("duration",))]


def family_sets() -> list[tuple[str, ...]]:
    """Every set of path families a problem can have: each subset of
    :data:`FAMILIES` with at most one of the two corridor forms
    (:class:`~planners.constraints.Corridor` and its axis-aligned
    :class:`~planners.constraints.BoxCorridor` exclude each other)."""
    both = {CORRIDOR.name, BOX_CORRIDOR.name}
    return [
        subset
        for k in range(len(FAMILIES) + 1)
        for subset in itertools.combinations(FAMILIES, k)
        if not both <= set(subset)
    ]


def rows_per_point(families: tuple[str, ...]) -> int:
    """Path rows at the interval's midpoint for the active ``families`` (every family with
    path rows has them there)."""
    return sum(f.path_rows_per_point() for f in point_row_families(families))


def rows_per_radau_point(families: tuple[str, ...]) -> int:
    """Path rows at each of the interval's Radau points for the active ``families``."""
    return sum(f.path_rows_per_point() for f in point_row_families(families) if f.rows_at_points)


def path_row_count(families: tuple[str, ...]) -> int:
    """Path rows of one interval, imposed at its three Radau points and its midpoint:
    ``rows_per_radau_point`` at each Radau point, then ``rows_per_point`` at the midpoint
    (a family whose ``rows_at_points`` is False has rows at the midpoint only)."""
    return DEGREE * rows_per_radau_point(families) + rows_per_point(families)


def point_row_families(families: tuple[str, ...]) -> list[Family]:
    """The active ``families`` with rows of g at each path point, in order."""
    out = [PATH_FAMILIES[f] for f in families if f in PATH_FAMILIES]
    return [f for f in out if f.path_rows_per_point()]


def hull_families(families: tuple[str, ...]) -> list[PointFamily]:
    """The active ``families`` that bound their columns' cubics by their hulls, in order."""
    out = [PATH_FAMILIES[f] for f in families if f in PATH_FAMILIES]
    return [f for f in out if isinstance(f, PointFamily) and f.hull_rows()]


def interval_row_counts(families: tuple[str, ...]) -> dict[str, int]:
    """Rows of one interval by kind, in their order."""
    return {
        "defects": shape_of(families).defects,
        "path": path_row_count(families),
        "hull": sum(f.hull_rows() for f in hull_families(families)),
        "mesh": N_MESH_ROWS,
        "rate": N_RATE_ROWS,
        "link": shape_of(families).links,
    }


ROW_KINDS: tuple[str, ...] = ("defects", "path", "hull", "mesh", "rate", "link")


@dataclass(frozen=True)
class Layout:
    """Index bookkeeping of one mesh: ``intervals`` per segment and the active families.

    The NLP's structure is :attr:`key` (the interval count and the families); the split of
    the intervals into segments only changes parameters and bounds.
    """

    intervals: tuple[int, ...]
    families: tuple[str, ...] = ()

    @property
    def key(self) -> tuple[int, tuple[str, ...]]:
        return self.n_intervals, self.families

    @property
    def rows_per_point(self) -> int:
        return rows_per_point(self.families)

    @property
    def n_segments(self) -> int:
        return len(self.intervals)

    @property
    def n_intervals(self) -> int:
        return sum(self.intervals)

    @property
    def n_points(self) -> int:
        return 1 + DEGREE * self.n_intervals

    @property
    def shape(self) -> Shape:
        return shape_of(self.families)

    @property
    def n_w(self) -> int:
        sh = self.shape
        return sh.head + sh.block * self.n_intervals + TAIL

    @property
    def n_q(self) -> int:
        return NQG + NQL * self.n_intervals

    @property
    def n_rows_interval(self) -> int:
        return sum(interval_row_counts(self.families).values())

    @property
    def n_g(self) -> int:
        return self.n_rows_interval * self.n_intervals

    def rows(self, kind: str) -> np.ndarray:
        """Global row indices of the rows of ``kind`` (see :data:`ROW_KINDS`), (N, k)."""
        counts = interval_row_counts(self.families)
        start = 0
        for name in ROW_KINDS:
            if name == kind:
                break
            start += counts[name]
        j = np.arange(self.n_intervals)[:, None] * self.n_rows_interval
        return j + start + np.arange(counts[kind])[None, :]

    def mesh_parameters(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """(w_mesh [s], tau_ref [S] [s]) of the mesh term from a parameter vector."""
        q = np.asarray(q, dtype=float).reshape(-1)
        w_mesh = float(q[NQG - 1]) * self.n_intervals
        QL = q[NQG:].reshape(self.n_intervals, NQL)
        first = np.concatenate([[0], np.cumsum(self.intervals)[:-1]])
        return w_mesh, QL[first, 1].copy()

    def nominal_fractions(self) -> np.ndarray:
        """phi_j, the nominal share of its segment's duration of each interval, shape (N,).

        phi_j proportional to 1 - GRADING cos(2 pi (j + 1/2) / N_k) within each segment
        (summing to one there): intervals near a segment's ends are (1 - GRADING) / (1 +
        GRADING) times those in its middle. The solver moves each h_j within
        [H_MIN_FRACTION, H_MAX_FRACTION] x phi_j tau_k.
        """
        parts = []
        for nk in self.intervals:
            j = np.arange(nk)
            raw = 1.0 - GRADING * np.cos(2 * np.pi * (j + 0.5) / nk) if nk > 2 else np.ones(nk)
            parts.append(raw / raw.sum())
        return np.concatenate(parts)

    def segment_of_interval(self) -> np.ndarray:
        """Segment index of each interval, shape (N,)."""
        return np.repeat(np.arange(self.n_segments), self.intervals)

    def segment_of_point(self) -> np.ndarray:
        """Segment index of each point, shape (P,) (a boundary point counts to the earlier)."""
        seg = self.segment_of_interval()
        return np.concatenate([[0], np.repeat(seg, DEGREE)])

    def boundary_points(self) -> np.ndarray:
        """Point index of each waypoint, shape (S + 1,)."""
        return np.concatenate([[0], DEGREE * np.cumsum(self.intervals)])

    def first_of_segment(self) -> np.ndarray:
        """True at the first interval of each segment, shape (N,)."""
        seg = self.segment_of_interval()
        return np.concatenate([[True], seg[1:] != seg[:-1]])

    def last_of_segment(self) -> np.ndarray:
        """True at the last interval of each segment, shape (N,)."""
        seg = self.segment_of_interval()
        return np.concatenate([seg[1:] != seg[:-1], [True]])

    # ---- indices into w ----------------------------------------------------------------

    def _block(self, offset: int) -> np.ndarray:
        sh = self.shape
        return sh.head + sh.block * np.arange(self.n_intervals) + offset

    @cached_property
    def state_index(self) -> np.ndarray:
        """Index in w of the states (x, y, psi, V, omega) of every point, shape (P, 5); -1
        where a state is not a variable (the interior positions of a shape without
        ``positions``, see :meth:`unpack`)."""
        sh = self.shape
        out = np.full((self.n_points, NS), -1, dtype=np.int64)
        out[0] = np.arange(NS)
        for r in range(DEGREE):
            cols = list(sh.point_columns(r))
            start = self._block(sh.point_offset(r))
            out[1 + r :: DEGREE, cols] = start[:, None] + np.arange(len(cols))[None, :]
        return out

    @cached_property
    def torque_index(self) -> np.ndarray:
        """Index in w of the torques (T_L, T_R) at every mesh point, shape (N + 1, 2)."""
        out = np.empty((self.n_intervals + 1, NU), dtype=np.int64)
        out[0] = [NS, NS + 1]
        out[1:] = self._block(self.shape.t_offset)[:, None] + np.arange(NU)[None, :]
        return out

    def z_index(self, column: int) -> np.ndarray:
        """Index in w of column ``column`` of z = (x, y, psi, V, omega, T_L, T_R) wherever
        it is a variable: a state at every point (P,), a torque at every mesh point (N + 1,)."""
        if column < NS:
            out = self.state_index[:, column]
            if np.any(out < 0):
                raise ValueError(f"state column {column} is not a variable at every point")
            return out
        return self.torque_index[:, column - NS]

    @cached_property
    def h_index(self) -> np.ndarray:
        """Index in w of the interval lengths h_j, shape (N,)."""
        return self._block(self.shape.h_offset)

    @cached_property
    def c_index(self) -> np.ndarray:
        """Index in w of c_j, the time since the interval's segment began, shape (N,)."""
        return self._block(self.shape.c_offset)

    @cached_property
    def d_index(self) -> np.ndarray:
        """Index in w of d_j, the duration of the interval's segment, shape (N,)."""
        return self._block(self.shape.d_offset)

    @cached_property
    def e_index(self) -> np.ndarray:
        """Index in w of e_j, the time at the interval's end (a timed shape only), (N,)."""
        if not self.shape.timed:
            raise ValueError("a minimum-time layout has no clock e_j")
        return self._block(self.shape.e_offset)

    @property
    def fixed_index(self) -> np.ndarray:
        """The bookkeeping entries fixed at zero: c_-1 (, e_-1) and d_N."""
        head = [NS + NU, NS + NU + 1] if self.shape.timed else [NS + NU]
        return np.array([*head, self.n_w - 1])

    @cached_property
    def local_index(self) -> np.ndarray:
        """Index in w of every entry of every interval's local vector, (Shape.local, N).

        Interval j sees s_j (the previous interval's last state), T_j, c_j-1, e_j-1, its own
        block and d_j+1 (the head and tail stand in at the ends)."""
        N = self.n_intervals
        sh = self.shape
        head, block, nl = sh.head, sh.block, sh.local
        blk = head + block * np.arange(N)
        prev = np.concatenate([[head - block], blk[:-1]])  # a virtual block before the first
        out = np.empty((nl, N), dtype=np.int64)
        last_state = sh.point_offset(DEGREE - 1)
        for k in range(NS):
            out[k] = np.where(np.arange(N) == 0, k, prev + last_state + k)
        for k in range(NU):
            out[NS + k] = np.where(np.arange(N) == 0, NS + k, prev + sh.t_offset + k)
        out[NS + NU] = np.where(np.arange(N) == 0, NS + NU, prev + sh.c_offset)
        if sh.timed:
            out[NS + NU + 1] = np.where(np.arange(N) == 0, NS + NU + 1, prev + sh.e_offset)
        out[head : head + block] = blk[None, :] + np.arange(block)[:, None]
        out[nl - 1] = np.concatenate([blk[1:] + sh.d_offset, [self.n_w - 1]])
        return out

    # ---- packing -----------------------------------------------------------------------

    def tau(self, w: np.ndarray) -> np.ndarray:
        """Segment durations [s] of a decision vector: the sums of their h_j, shape (S,)."""
        h = np.asarray(w, dtype=float).reshape(-1)[self.h_index]
        return np.bincount(self.segment_of_interval(), weights=h, minlength=self.n_segments)

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Z [P, 7], U [N, 2], h [N]) from a decision vector: the full collocation state at
        every point (torques linear on each interval) and the torque rate of each interval."""
        w = np.asarray(w, dtype=float).reshape(-1)
        N = self.n_intervals
        si = self.state_index
        states = np.where(si >= 0, w[np.maximum(si, 0)], 0.0)
        TM = w[self.torque_index]
        h = w[self.h_index].copy()
        if not self.shape.positions:
            states[1:].reshape(N, DEGREE, NS)[:, :-1, POSITION] = inner_positions(states, h)
        c = radau_points()
        inner = TM[:-1, None, :] * (1.0 - c[None, 1:, None]) + TM[1:, None, :] * c[None, 1:, None]
        T = np.concatenate([TM[:1], inner.reshape(DEGREE * N, NU)])
        U = (TM[1:] - TM[:-1]) / h[:, None]
        return np.column_stack([states, T]), U, h

    def pack(self, Z: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Decision vector from Z [P, 7] (its torques are taken at the mesh points) and h [N],
        with the bookkeeping variables c, d, e consistent with h."""
        Z = np.asarray(Z, dtype=float)
        h = np.asarray(h, dtype=float).reshape(-1)
        w = np.zeros(self.n_w)
        si = self.state_index
        w[si[si >= 0]] = Z[:, :NS][si >= 0]
        w[self.torque_index] = Z[::DEGREE, NS:NZ]
        w[self.h_index] = h
        seg = self.segment_of_interval()
        e = np.cumsum(h)
        seg_start = np.concatenate([[0.0], np.cumsum(np.bincount(seg, weights=h))])[seg]
        w[self.c_index] = e - seg_start
        w[self.d_index] = np.bincount(seg, weights=h, minlength=self.n_segments)[seg]
        if self.shape.timed:
            w[self.e_index] = e
        return w

    def interval_parameters(
        self, tau_ref: np.ndarray, waypoints: np.ndarray, rest_weight: np.ndarray | None = None
    ) -> np.ndarray:
        """The per-interval part of q, shape (N * NQL,): for each interval phi_j,
        tau_ref,k, a_j, b_j, its segment's end points W_k, W_k+1 (``waypoints`` (S+1, 2))
        and the weight w_rest,j [s] of the rest term at its end (``rest_weight`` (N,),
        default none: module docstring)."""
        seg = self.segment_of_interval()
        rest = np.zeros(self.n_intervals) if rest_weight is None else rest_weight
        QL = np.column_stack(
            [
                self.nominal_fractions(),
                np.asarray(tau_ref, dtype=float)[seg],
                (~self.first_of_segment()).astype(float),
                (~self.last_of_segment()).astype(float),
                waypoints[seg],
                waypoints[seg + 1],
                np.asarray(rest, dtype=float),
            ]
        )
        return QL.reshape(-1)


def inner_positions(states: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The positions (x, y) at each interval's two interior Radau points, (N, 2, 2), from
    the states at every point ``states`` (P, 5) (their interior positions are not read) and
    the interval lengths ``h`` (N,): the collocation equations of x and y solved for them,

        p_i = p_0 + h sum_k A[i, k] V_k (cos psi_k, sin psi_k),   i = 1, 2,

    with A the Radau integration matrix (:func:`planners.collocation.integration_matrix`,
    applied by :func:`planners.collocation.integrated_values`) and k over the interval's
    three Radau points (the NLP's rows hold i = 3, the end)."""
    N = h.size
    at = states[1:].reshape(N, DEGREE, NS)
    vel = np.stack(planar_velocity(at[:, :, 3], at[:, :, 2], np), axis=-1)  # (N, 3, 2)
    xy = integrated_values(states[0:-1:DEGREE, POSITION], h[:, None], list(vel.swapaxes(0, 1)))
    out: np.ndarray = np.stack(xy[: DEGREE - 1], axis=1)
    return out


@dataclass
class Transcription:
    """A built NLP solver for one structure (:attr:`Layout.key`), plus its build time."""

    key: tuple[int, tuple[str, ...]]
    solver: ca.Function
    build_seconds: float
    solves: int = 0
    #: what the iteration callback reads: [wall-clock deadline (perf_counter s), iteration
    #: cap of this solve, iterations counted so far] (:class:`_DeadlineCallback`)
    deadline: list[float] = field(default_factory=lambda: [float("inf"), float("inf"), 0.0])


class _DeadlineCallback(ca.Callback):
    """IPOPT iteration callback that asks IPOPT to stop once a wall-clock deadline passes or
    a solve's own iteration cap is reached. ``deadline`` is the transcription's
    [deadline, cap, counted]: called every DEADLINE_CHECK_EVERY iterations, the callback
    adds that many to ``counted`` (which the caller zeroes before each solve)."""

    def __init__(self, name: str, n_w: int, n_g: int, n_q: int, deadline: list[float]) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": n_w, "f": 1, "g": n_g, "lam_x": n_w, "lam_g": n_g, "lam_p": n_q}
        self._deadline = deadline
        self.construct(name, {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = ca.nlpsol_out(i)
        return (
            ca.Sparsity.dense(self._sizes.get(n, 0), 1) if n in self._sizes else ca.Sparsity(0, 0)
        )

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        d = self._deadline
        d[2] += DEADLINE_CHECK_EVERY
        return [ca.DM(1 if time.perf_counter() > d[0] or d[2] >= d[1] else 0)]


@dataclass(frozen=True)
class IntervalFunctions:
    """One interval's SX functions of (v [NL], ql [NQL], qg [NQG]) and the sparsity of its
    Jacobian and Hessian over v."""

    rows: ca.Function  #: -> g_j (n_r,)
    objective: ca.Function  #: -> f_j
    gradient: ca.Function  #: -> (f_j, df_j/dv (NL,))
    jacobian: ca.Function  #: -> (g_j, nonzeros of dg_j/dv)
    hessian: ca.Function  #: (v, ql, qg, lam_f, lam_g) -> nonzeros of triu of the Hessian
    jac_sparsity: ca.Sparsity
    hess_sparsity: ca.Sparsity

    def functions(self) -> list[ca.Function]:
        """The five functions, in the order of the fields."""
        return [self.rows, self.objective, self.gradient, self.jacobian, self.hessian]


#: file name prefix of the compiled interval functions (:mod:`model.native`)
NATIVE_NAME = "interval"


#: the interval functions loaded so far, by family set (:func:`interval_functions`)
_INTERVAL_FUNCTIONS: dict[tuple[str, ...], IntervalFunctions] = {}
_INTERVAL_FUNCTIONS_LOCK = Lock()


def _register(
    families: tuple[str, ...],
    load: Callable[[str, Sequence[ca.Function]], list[ca.Function] | None],
) -> IntervalFunctions | None:
    """``families``' interval functions made with ``load`` (:func:`model.native.native` or
    :func:`model.native.compiled`) and kept for the process; None where ``load`` gives none."""
    sx = interval_sx_functions(families)
    functions = load(NATIVE_NAME, sx.functions())
    if functions is None:
        return None
    rows, objective, gradient, jacobian, hessian = functions
    made = replace(
        sx, rows=rows, objective=objective, gradient=gradient, jacobian=jacobian, hessian=hessian
    )
    with _INTERVAL_FUNCTIONS_LOCK:
        return _INTERVAL_FUNCTIONS.setdefault(families, made)


def interval_functions(families: tuple[str, ...]) -> IntervalFunctions:
    """The rows and objective of one interval (module docstring) and their derivatives,
    compiled to C where possible (:func:`model.native.native`: the same operations); made
    once per family set and process."""
    got = _INTERVAL_FUNCTIONS.get(families) or _register(families, native)
    assert got is not None  # native() always gives functions
    return got


def load_interval_functions(sets: Sequence[tuple[str, ...]]) -> int:
    """Load the compiled interval functions of each family set in ``sets`` whose library is
    compiled already (never compiling one); the number loaded now. A service worker does it
    in its warm-up: the first request with a rarer set of limits then builds its NLP (about
    10 ms) without first making that set's functions (18 ms: the SX graph and the C source
    that names the library)."""
    missing = [f for f in sets if f not in _INTERVAL_FUNCTIONS]
    return sum(_register(f, compiled) is not None for f in missing)


def interval_library(families: tuple[str, ...]) -> Path | None:
    """The compiled library of ``families``' interval functions, compiled now if it is not
    there yet (for :func:`planners.native_build.build_all`); None where there is none."""
    return library(NATIVE_NAME, interval_sx_functions(families).functions())


@cache
def bernstein_matrix(degree: int) -> np.ndarray:
    """M (m + 1, m + 1), m = ``degree``, with beta = M v: the Bernstein coefficients
    beta_k of the polynomial of degree m in tau whose values at tau_i = i / m are v_i.

    The polynomial is sum_k beta_k b_k(tau), b_k = C(m, k) tau^k (1 - tau)^(m - k) >= 0
    with sum_k b_k = 1 on [0, 1], so it lies between min_k beta_k and max_k beta_k there
    (the convex hull property); beta_0 = v_0 and beta_m = v_m are its end values. M is the
    inverse of A[i, k] = b_k(tau_i)."""
    tau = np.linspace(0.0, 1.0, degree + 1)
    A = np.array(
        [
            [math.comb(degree, k) * t**k * (1 - t) ** (degree - k) for k in range(degree + 1)]
            for t in tau
        ]
    )
    out: np.ndarray = np.linalg.inv(A)
    return out


def interval_sx_functions(families: tuple[str, ...]) -> IntervalFunctions:
    """:func:`interval_functions` as CasADi SX functions (interpreted)."""
    sh = shape_of(families)
    v = ca.SX.sym("v", sh.local)
    ql = ca.SX.sym("ql", NQL)
    qg = ca.SX.sym("qg", NQG)
    p = qg[:NP]
    T_scale, w_time, w_energy, w_reg, u_scale, rate, w_mesh_n = (qg[NP + i] for i in range(7))
    phi, tau_ref, a, b = ql[0], ql[1], ql[2], ql[3]
    w0, w1, w_rest = ql[4:6], ql[6:8], ql[8]
    o = sh.head
    T_prev, c_prev = v[NS : NS + NU], v[NS + NU]
    T_next = v[o + sh.t_offset : o + sh.t_offset + NU]
    h, c_j, d_j = v[o + sh.h_offset], v[o + sh.c_offset], v[o + sh.d_offset]
    d_next = v[sh.local - 1]

    f_motor = functions()["f_motor"]
    D = derivative_matrix()
    B = quadrature_weights()
    cpt = radau_points()
    T_at = [(1.0 - cpt[r]) * T_prev + cpt[r] * T_next for r in range(DEGREE + 1)]
    # the variables of each Radau point, zeros where a position is not one
    S = [v[0:NS]]
    for r in range(DEGREE):
        first = o + sh.point_offset(r)
        cols = sh.point_columns(r)
        parts = [ca.SX(1, 1)] * (NS - len(cols)) + [v[first + k] for k in range(len(cols))]
        S.append(ca.vertcat(*parts))
    # f at the Radau points 1..3 (f reads no position)
    F = [f_motor(S[i], T_at[i], p) for i in range(1, DEGREE + 1)]
    defects = []
    energy: ca.SX = ca.SX(0)
    if sh.positions:
        for i in range(1, DEGREE + 1):
            poly_d = sum(D[i, r] * S[r] for r in range(DEGREE + 1))
            defects.append(poly_d - h * F[i - 1])
    else:
        # interior positions eliminated: p_i = p_0 + h sum_k A[i, k] f_k (i = 1, 2), and
        # the end's equation p_3 = p_0 + h sum_k A[3, k] f_k is the interval's position row
        xy = integrated_values(S[0][POSITION], h, [f[POSITION] for f in F])
        for i in range(1, DEGREE):
            S[i] = ca.vertcat(xy[i - 1], S[i][POSITION.stop :])
        for i in range(1, DEGREE + 1):
            poly_d = sum(D[i, r] * S[r][POSITION.stop :] for r in range(DEGREE + 1))
            defects.append(poly_d - h * F[i - 1][POSITION.stop :])
        defects.append(S[DEGREE][POSITION] - xy[DEGREE - 1])
    for i in range(1, DEGREE + 1):
        energy += B[i - 1] * h * ca.sumsqr(T_at[i])
    limits = limit_function()
    active = point_row_families(families)
    Z = [ca.vertcat(S[r], T_at[r]) for r in range(DEGREE + 1)]
    mid = interpolation_matrix(np.array([0.5]))[0]
    zm = sum(mid[r] * Z[r] for r in range(DEGREE + 1))
    path = []
    for z in (*Z[1:], zm):
        lv = limits(z, p)
        here = active if z is zm else [fam for fam in active if fam.rows_at_points]
        path += [fam.path_rows(z, lv, w0, w1) for fam in here]
    hull = []
    for fam in hull_families(families):
        # the rows at tau_i = i / m (z on the interval's polynomial, as at the midpoint),
        # mapped to their Bernstein coefficients beta_1 .. (bernstein_matrix): beta_0 is the
        # previous interval's last, and a family of simple bounds holds beta_m already
        m = fam.degree
        M = bernstein_matrix(m)
        at = interpolation_matrix(np.linspace(0.0, 1.0, m + 1))
        rows_at = [
            limits(sum(float(at[i, r]) * Z[r] for r in range(DEGREE + 1)), p)[fam.columns]
            for i in range(m + 1)
        ]
        last = m if fam.z_columns else m + 1
        hull += [
            sum(float(M[k, i]) * rows_at[i][r] for i in range(m + 1))
            for r in range(fam.columns.stop - fam.columns.start)
            for k in range(1, last)
        ]
    mesh = h / (phi * d_j)  # in [H_MIN, H_MAX] (module docstring)
    rate_rows = TORQUE_RATE.interval_rows(T_prev, T_next, h, rate)
    links = [c_j - a * c_prev - h, d_j - b * d_next - (1 - b) * c_j]
    if sh.timed:
        links.append(v[o + sh.e_offset] - v[NS + NU + 1] - h)  # e_j = e_j-1 + h_j
    link = ca.vertcat(*links)
    g = ca.vertcat(*defects, *path, *hull, mesh, rate_rows, link)
    f = (
        w_time * h
        + w_energy * energy / T_scale**2
        + w_reg * ca.sumsqr(T_next - T_prev) / h / u_scale**2
        + w_mesh_n * ((h - phi * d_j) / (phi * tau_ref)) ** 2
        + w_rest * ((T_next[0] + T_next[1]) / T_scale) ** 2
    )
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", g.numel())
    J = ca.jacobian(g, v)
    H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), v)[0])
    args = [v, ql, qg]
    return IntervalFunctions(
        rows=ca.Function("interval_rows", args, [g]),
        objective=ca.Function("interval_f", args, [f]),
        gradient=ca.Function("interval_grad", args, [f, ca.gradient(f, v)]),
        jacobian=ca.Function("interval_jac", args, [g, _nonzeros(J)]),
        hessian=ca.Function("interval_hess", [*args, lam_f, lam_g], [_nonzeros(H)]),
        jac_sparsity=J.sparsity(),
        hess_sparsity=H.sparsity(),
    )


def _nonzeros(M: ca.SX) -> ca.SX:
    """The structural nonzeros of a sparse SX matrix as a dense column (CCS order)."""
    return ca.vertcat(*[M.nz[k] for k in range(M.nnz())]) if M.nnz() else ca.SX(0, 1)


def _ccs(
    nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray
) -> tuple[ca.Sparsity, np.ndarray]:
    """The CCS sparsity of triplets (duplicates merged) and each triplet's nonzero index."""
    key = cols.astype(np.int64) * nrow + rows.astype(np.int64)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    new = np.concatenate([[True], sk[1:] != sk[:-1]])
    nz_of_sorted = np.cumsum(new) - 1
    where = np.empty_like(nz_of_sorted)
    where[order] = nz_of_sorted
    uniq = sk[new]
    colind = np.searchsorted(uniq // nrow, np.arange(ncol + 1))
    sp = ca.Sparsity(nrow, ncol, colind.tolist(), (uniq % nrow).tolist())
    return sp, where


def _expressions(layout: Layout, interpreted: bool = False) -> dict[str, Any]:
    """The MX graph of the NLP of ``layout``'s structure: w, q, f, g and the derivative
    functions IPOPT needs (grad_f, jac_g, hess_lag); ``interpreted``: from the SX interval
    functions even where compiled ones exist (a graph CasADi can differentiate)."""
    fams = layout.families
    fn = interval_sx_functions(fams) if interpreted else interval_functions(fams)
    N, n_r, n_w = layout.n_intervals, layout.n_rows_interval, layout.n_w
    w = ca.MX.sym("w", n_w)
    q = ca.MX.sym("q", layout.n_q)
    qg = q[:NQG]
    QL = ca.reshape(q[NQG:], NQL, N)
    sh = layout.shape
    blocks = ca.reshape(w[sh.head : sh.head + sh.block * N], sh.block, N)
    last = sh.point_offset(DEGREE - 1)
    carried = [*range(last, last + NS), sh.t_offset, sh.t_offset + 1, sh.c_offset]
    carried += [sh.e_offset] if sh.timed else []
    prev = ca.horzcat(w[0 : sh.head], blocks[carried, 0 : N - 1])
    d_next = ca.horzcat(blocks[sh.d_offset, 1:N], w[n_w - 1])
    V = ca.vertcat(prev, blocks, d_next)

    g = ca.vec(fn.rows.map(N)(V, QL, qg))
    f = ca.sum2(fn.objective.map(N)(V, QL, qg))
    loc = layout.local_index

    # Jacobian: each row belongs to one interval, so its nonzeros are a permutation of the
    # intervals' own nonzeros
    jr, jc = (np.asarray(a, dtype=np.int64) for a in fn.jac_sparsity.get_triplet())
    rows = (np.arange(N)[:, None] * n_r + jr[None, :]).reshape(-1)
    cols = loc[jc, :].T.reshape(-1)
    sp_j, where_j = _ccs(n_r * N, n_w, rows, cols)
    perm = np.empty_like(where_j)
    perm[where_j] = np.arange(where_j.size)
    g_j, jac_nz = fn.jacobian.map(N)(V, QL, qg)
    jac = ca.MX(sp_j, ca.vec(jac_nz)[perm.tolist()])

    # gradient: the intervals' gradients summed onto w
    scatter = ca.DM(
        ca.Sparsity.triplet(
            n_w, sh.local * N, loc.T.reshape(-1).tolist(), list(range(sh.local * N))
        ),
        1.0,
    )
    f_g, grads = fn.gradient.map(N)(V, QL, qg)
    grad = ca.densify(ca.mtimes(scatter, ca.vec(grads)))

    # Hessian (upper triangle): the intervals' blocks summed where they overlap
    hr, hc = (np.asarray(a, dtype=np.int64) for a in fn.hess_sparsity.get_triplet())
    gr, gc = loc[hr, :].T.reshape(-1), loc[hc, :].T.reshape(-1)
    sp_h, where_h = _ccs(n_w, n_w, np.minimum(gr, gc), np.maximum(gr, gc))
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_r * N)
    hess_nz = fn.hessian.map(N)(V, QL, qg, lam_f, ca.reshape(lam_g, n_r, N))
    add = ca.DM(
        ca.Sparsity.triplet(sp_h.nnz(), where_h.size, where_h.tolist(), list(range(where_h.size))),
        1.0,
    )
    hess = ca.MX(sp_h, ca.mtimes(add, ca.vec(hess_nz)))
    return {
        "w": w,
        "q": q,
        "f": f,
        "g": g,
        "grad_f": ca.Function("grad_f", [w, q], [ca.sum2(f_g), grad]),
        "jac_g": ca.Function("jac_g", [w, q], [ca.vec(g_j), jac]),
        "hess_lag": ca.Function("hess_lag", [w, q, lam_f, lam_g], [hess]),
    }


IPOPT_OPTIONS: dict[str, Any] = {
    # the optimality tolerance: durations within about 1e-5 of IPOPT's optimum at 1e-6
    # (+0.001 %), 11 % fewer iterations on new warehouse routes (the last iterations of a
    # solve only tighten the barrier below what the plan's checks can see; bench/README.md)
    "tol": 1e-5,
    "acceptable_tol": 1e-4,
    "acceptable_iter": 5,
    "max_iter": 3000,
    "linear_solver": "mumps",
    # monotone barrier from mu = 1e-3 (the initial guess is a feasible-looking time scaling,
    # not an arbitrary point): the adaptive rule's quality-function search cost more per
    # iteration than it saved, and mu_init 0.1 / 0.01 took 7 / 3 % more iterations on the
    # scenario suite
    "mu_strategy": "monotone",
    "mu_init": 1e-3,
    # initial bound multipliers z0 (IPOPT's default 1): a variable the guess puts at its
    # bound (a torque at its limit, the speed at its cap) starts bound_push (0.01 x max(1,
    # |bound|)) off it, so its complementarity z0 s0 is 0.01 z0: with z0 = 1 that is ten
    # times mu_init, an initial point far from the central path the first barrier problem
    # then has to walk back to; z0 = 0.05 makes it about mu_init / 2. Measured on five sets
    # of 40 new 10-waypoint warehouse routes: 12-15 % fewer IPOPT iterations than z0 = 1
    # (3-7 % fewer than 0.1, the value that makes it exactly mu_init), durations within
    # 2e-5; on random general routes 2 % fewer in sum, durations within 1e-4, though a few
    # power- and motor-speed-limited routes take more (one 94 -> 163; bench/README.md)
    "bound_mult_init_val": 0.05,
    # keep fixed variables (waypoint positions, start state) in the problem with their
    # bounds relaxed by bound_relax_factor (1e-8) instead of removing them: 8-37 % fewer
    # iterations on square-4m and long-route-30 (bench/README.md)
    "fixed_variable_treatment": "relax_bounds",
    # MUMPS's QAMD ordering: 10-40 % less time per factorisation than its automatic choice
    # on these KKT systems (bench/README.md)
    "mumps_pivot_order": 6,
    # no iterative refinement of a linear solve that is accurate already (IPOPT still
    # refines when the residual asks for it): 10 % less time per iteration, the same
    # iterations on random warehouse routes (bench/README.md)
    "min_refinement_steps": 0,
    # MUMPS's work space: 100 % over its estimate instead of IPOPT's 1000 %. The work space is
    # allocated anew for each factorisation, and beyond glibc's mmap threshold (32 MiB at
    # most, planners.heap) it comes from its own mapping whose every touched page faults in
    # again: a 168-interval span of a power-limited route asked 37.7 MiB per factorisation
    # and faulted 146 000 pages in 75 iterations (1.70 s; 1.29 s with 50 % and with 200 %,
    # the same iterations; 4 faults with 100 %). MUMPS never needed more on the fleet's and
    # the general bench's routes, not even with 5 %; when it does, IPOPT doubles the
    # percentage and factorises again (bench/README.md)
    "mumps_mem_percent": 100,
    "print_level": 0,
    "sb": "yes",
    "max_wall_time": 600.0,
}


#: IPOPT starting from a converged primal-dual point of the same NLP (a repeat of a request):
#: the barrier starts small and the point is kept off its bounds by tiny pushes only, so
#: IPOPT confirms the optimum in 1-2 iterations (square-4m 25 -> 1, long-route-30 19 -> 2)
WARM_START_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-7,
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
}
#: largest NLP whose primal-dual solution a cache keeps for warm starts (variables)
WARM_START_MAX_VARIABLES = 30_000
WARM_STARTS_SIZE = 32


@dataclass(frozen=True)
class WarmStart:
    """A converged primal-dual point of one NLP: w, the bound and the row multipliers."""

    key: tuple[int, tuple[str, ...]]
    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray


def build(layout: Layout, warm: bool = False) -> Transcription:
    """Build the IPOPT solver for ``layout``'s structure (exact Hessian, MUMPS); ``warm``:
    with :data:`WARM_START_OPTIONS`, for starting from a :class:`WarmStart`."""
    t0 = time.perf_counter()
    ex = _expressions(layout)
    deadline = [float("inf"), float("inf"), 0.0]
    cb = _DeadlineCallback(
        f"deadline_{layout.n_intervals}_{id(deadline)}",
        layout.n_w,
        layout.n_g,
        layout.n_q,
        deadline,
    )
    opts: dict[str, Any] = {
        "ipopt": {**IPOPT_OPTIONS, **(WARM_START_OPTIONS if warm else {})},
        "print_time": False,
        "error_on_fail": False,
        "calc_lam_p": False,
        # the NLP is given its derivatives (grad_f, jac_g, hess_lag below); without this
        # CasADi would also differentiate f and g itself, which compiled interval functions
        # (model.native) cannot be
        "no_nlp_grad": True,
        "grad_f": ex["grad_f"],
        "jac_g": ex["jac_g"],
        "hess_lag": ex["hess_lag"],
        "iteration_callback": cb,
        "iteration_callback_step": DEADLINE_CHECK_EVERY,
        "iteration_callback_ignore_errors": False,
    }
    nlp = {"x": ex["w"], "p": ex["q"], "f": ex["f"], "g": ex["g"]}
    solver = ca.nlpsol("planner", "ipopt", nlp, opts)
    tr = Transcription(layout.key, solver, time.perf_counter() - t0, deadline=deadline)
    tr._callback = cb  # type: ignore[attr-defined]  # keep the callback alive
    return tr


@dataclass(frozen=True)
class MeshHint:
    """Where a request's refinement ended: the intervals per segment and the factors (S,)
    on the bounds of the families with path rows that it tightened, by family name
    (:func:`planners.solve._tighten`)."""

    intervals: tuple[int, ...]
    tighten: dict[str, tuple[float, ...]] = field(default_factory=dict)


class TranscriptionCache:
    """LRU cache of built solvers keyed by :attr:`Layout.key` (thread-safe), with what a
    repeat of a request can reuse: its final mesh and a converged primal-dual point."""

    def __init__(self, size: int = CACHE_SIZE) -> None:
        self._size = size
        self._items: OrderedDict[tuple[Any, ...], Transcription] = OrderedDict()
        self._lock = Lock()
        self.builds = 0
        #: refined mesh of a request (keyed by the problem's JSON): the same request again
        #: starts there and does not pay the refinement solves a second time
        self._hints: OrderedDict[str, MeshHint] = OrderedDict()
        #: a request's converged NLP on that mesh, to start a repeat from
        self._warm: OrderedDict[str, WarmStart] = OrderedDict()

    def get(self, layout: Layout, warm: bool = False) -> tuple[Transcription, bool]:
        """(transcription, was_cached) for ``layout``'s structure (``warm``: the solver with
        warm-start options)."""
        key = (*layout.key, warm)
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key], True
        tr = build(layout, warm=warm)
        with self._lock:
            self.builds += 1
            self._items[key] = tr
            while len(self._items) > self._size:
                self._items.popitem(last=False)
        return tr, False

    def mesh_hint(self, key: str) -> MeshHint | None:
        """The refined mesh remembered for ``key``, if any."""
        with self._lock:
            return self._hints.get(key)

    def remember_mesh(self, key: str, hint: MeshHint) -> None:
        """Remember the refined mesh of a request (bounded LRU of HINTS_SIZE entries)."""
        with self._lock:
            self._hints[key] = hint
            self._hints.move_to_end(key)
            while len(self._hints) > HINTS_SIZE:
                self._hints.popitem(last=False)

    def warm_start(self, key: str) -> WarmStart | None:
        """The converged point remembered for request ``key``, if any."""
        with self._lock:
            return self._warm.get(key)

    def remember_warm_start(self, key: str, warm: WarmStart) -> None:
        """Remember a request's converged point (NLPs up to WARM_START_MAX_VARIABLES, LRU of
        WARM_STARTS_SIZE entries)."""
        if warm.w.size > WARM_START_MAX_VARIABLES:
            return
        with self._lock:
            self._warm[key] = warm
            self._warm.move_to_end(key)
            while len(self._warm) > WARM_STARTS_SIZE:
                self._warm.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
        self.forget_requests()

    def forget_requests(self) -> None:
        """Forget what repeats of a request reuse (refined meshes, converged points) and keep
        the built solvers: the next request is new to this cache, as a new route is to a
        service that has planned other routes before (``bench/deadline_bench.py``)."""
        with self._lock:
            self._hints.clear()
            self._warm.clear()


DEFAULT_CACHE = TranscriptionCache()

#: the families most requests use (no optional limit; a corridor, along the axes or not),
#: prebuilt by :func:`prebuild`
COMMON_FAMILIES: tuple[tuple[str, ...], ...] = ((), ("corridor",), ("corridor_box",))


def prebuild(
    cache: TranscriptionCache,
    sizes: tuple[int, ...],
    families: tuple[tuple[str, ...], ...] = COMMON_FAMILIES,
) -> int:
    """Build the NLPs of every interval count in ``sizes`` for each of ``families`` (a
    service's warm-up, so that requests only solve); the number built."""
    before = cache.builds
    for fam in families:
        for n in sizes:
            cache.get(Layout((n,), fam))
    return cache.builds - before

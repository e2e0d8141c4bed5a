"""The paper's direct problem: integrate eq. (9) from an initial state and torque samples.

Torques are given as samples ``(t_k, T_L,k, T_R,k)`` on the motor side of the gear and are
interpolated **linearly** between samples (held constant neither before nor after: the time
grid must lie inside ``[t_0, t_end]``). The integration runs over the union of the sample
times and the requested output times, so the torque is exactly linear on every integration
interval and the interpolation adds no error of its own. Each interval is integrated with
CasADi's CVODES (BDF, Newton) at explicit relative and absolute tolerances; the intervals are
chained with ``mapaccum`` so the whole profile is one native call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from model.dynamics import NP, NU, NX, FloatArray, functions
from model.native import native
from model.params import RobotParams
from model.vectorised import ColumnFunction

DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12
MAX_INTERVALS = 2_000_000


@dataclass(frozen=True)
class DirectResult:
    """States of the direct problem on the requested time grid.

    t: shape (N,) [s]; states: shape (N, 5), columns (x, y, psi, V, omega);
    torques: shape (N, 2) motor-side torques (left, right) interpolated at ``t`` [N m].
    """

    t: FloatArray
    states: FloatArray
    torques: FloatArray


@cache
def _interval_integrator(rtol: float, atol: float) -> ca.Function:
    """One interval of length h with torque T0 + sigma (T1 - T0), sigma in [0, 1]."""
    s = ca.SX.sym("s", NX)
    sigma = ca.SX.sym("sigma")
    T0 = ca.SX.sym("T0", NU)
    T1 = ca.SX.sym("T1", NU)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", NP)
    T = T0 + sigma * (T1 - T0)
    ode = ca.vertcat(h * functions()["f_motor"](s, T, p), 1)
    dae = {"x": ca.vertcat(s, sigma), "p": ca.vertcat(T0, T1, h, p), "ode": ode}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 100_000}
    integ = ca.integrator("interval", "cvodes", dae, 0.0, 1.0, opts)
    x_start = ca.MX.sym("x0", NX)
    q = ca.MX.sym("q", 2 * NU + 1 + NP)
    xf = integ(x0=ca.vertcat(x_start, 0), p=q)["xf"][:NX]
    return ca.Function("step", [x_start, q], [xf], ["x0", "p"], ["xf"])


@dataclass(frozen=True)
class _Grid:
    """The integration grid of a direct simulation: the torque sample times ``ts`` (K,)
    merged with the output times ``to`` (M,) into ``grid`` (G,), the torques (K, 2) and
    their linear interpolation ``Tg`` (G, 2) on it, and the initial state ``x0`` (5,)."""

    ts: FloatArray
    T: FloatArray
    x0: FloatArray
    to: FloatArray
    grid: FloatArray
    Tg: FloatArray
    h: FloatArray  #: the grid's interval lengths (G - 1,) [s]
    tol: float

    @classmethod
    def of(
        cls,
        initial_state: ArrayLike,
        t_samples: ArrayLike,
        torques: ArrayLike,
        t_out: ArrayLike | None,
    ) -> _Grid:
        """Checked inputs on their merged grid (ValueError naming the bad argument)."""
        ts = np.asarray(t_samples, dtype=float)
        T = np.asarray(torques, dtype=float)
        x0 = np.asarray(initial_state, dtype=float).reshape(-1)
        if ts.ndim != 1 or ts.size < 2:
            raise ValueError("t_samples must be a 1-D array of at least 2 times")
        if not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0):
            raise ValueError("t_samples must be finite and strictly increasing")
        if T.shape != (ts.size, NU) or not np.all(np.isfinite(T)):
            raise ValueError(f"torques must be finite with shape ({ts.size}, 2), got {T.shape}")
        if x0.shape != (NX,) or not np.all(np.isfinite(x0)):
            raise ValueError("initial_state must be 5 finite numbers (x, y, psi, V, omega)")
        to = ts.copy() if t_out is None else np.asarray(t_out, dtype=float).reshape(-1)
        span = ts[-1] - ts[0]
        tol = 1e-12 * max(1.0, abs(ts[-1]))
        if to.size == 0 or not np.all(np.isfinite(to)):
            raise ValueError("t_out must be a non-empty array of finite times")
        if to.min() < ts[0] - tol or to.max() > ts[-1] + tol:
            raise ValueError(f"t_out must lie inside [{ts[0]}, {ts[-1]}] (span {span} s)")
        to = np.clip(to, ts[0], ts[-1])
        grid = np.union1d(ts, to)
        grid = grid[np.concatenate(([True], np.diff(grid) > tol))]
        if grid.size - 1 > MAX_INTERVALS:
            raise ValueError(f"too many integration intervals ({grid.size - 1} > {MAX_INTERVALS})")
        Tg = np.column_stack([np.interp(grid, ts, T[:, j]) for j in range(NU)])
        return cls(ts, T, x0, to, grid, Tg, np.diff(grid), tol)

    def result(self, states_grid: FloatArray) -> DirectResult:
        """The :class:`DirectResult` on the output times from the states on the grid
        (G, 5): the output times picked out of the merged grid (exact matches up to tol)."""
        idx = np.clip(np.searchsorted(self.grid, self.to - self.tol), 0, self.grid.size - 1)
        T = self.T
        torques_out = np.column_stack([np.interp(self.to, self.ts, T[:, j]) for j in range(NU)])
        return DirectResult(t=self.to, states=states_grid[idx], torques=torques_out)


def simulate(
    params: RobotParams,
    initial_state: ArrayLike,
    t_samples: ArrayLike,
    torques: ArrayLike,
    t_out: ArrayLike | None = None,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> DirectResult:
    """Integrate eq. (9) from ``initial_state`` at ``t_samples[0]``.

    Args:
        params: robot parameters.
        initial_state: shape (5,), (x, y, psi, V, omega) at ``t_samples[0]``.
        t_samples: shape (K,), strictly increasing sample times [s], K >= 2.
        torques: shape (K, 2), motor-side torques (left, right) at the sample times [N m].
        t_out: output times [s] inside [t_samples[0], t_samples[-1]]; default ``t_samples``.
        rtol, atol: CVODES tolerances.

    Returns:
        :class:`DirectResult` on ``t_out``.
    """
    g = _Grid.of(initial_state, t_samples, torques, t_out)
    h, n = g.h, g.h.size
    pvec = params.vector()
    pcols = np.vstack([g.Tg[:-1].T, g.Tg[1:].T, h[None, :], np.repeat(pvec[:, None], n, axis=1)])
    F = _interval_integrator(rtol, atol).mapaccum("chain", n, ["x0"], ["xf"])
    xf = np.asarray(F(x0=g.x0, p=pcols)["xf"], dtype=float)
    return g.result(np.vstack([g.x0, xf.T]))


def interval_end_states(
    params: RobotParams,
    starts: ArrayLike,
    torque_start: ArrayLike,
    torque_end: ArrayLike,
    durations: ArrayLike,
    *,
    max_step: float = 0.04,
    min_steps: int = 8,
) -> FloatArray:
    """Integrate eq. (9) over many independent intervals at once (RK4, vectorised).

    Interval j starts at state ``starts[j]`` (shape (n, 5)), lasts ``durations[j]`` [s]
    (shape (n,)) and has the motor torque linear from ``torque_start[j]`` to
    ``torque_end[j]`` [N m] (shapes (n, 2)). Each interval takes the same number of classical
    RK4 steps, ``max(min_steps, ceil(max h / max_step))`` (at most ``MAX_STEPS``; longer
    intervals get longer steps), all intervals evaluated together
    with NumPy (:mod:`model.vectorised`). Returns the end states, shape (n, 5). Used to
    measure the local error of a discretised trajectory: with 8 steps over the scenario
    suite's intervals (up to 0.56 s) the error of that measure is within 5 % of itself,
    against CVODES at rtol 1e-12.
    """
    x0 = np.asarray(starts, dtype=float)
    T0 = np.asarray(torque_start, dtype=float)
    T1 = np.asarray(torque_end, dtype=float)
    h = np.asarray(durations, dtype=float).reshape(-1)
    n = h.size
    if x0.shape != (n, NX) or T0.shape != (n, NU) or T1.shape != (n, NU):
        raise ValueError("starts (n, 5), torque_start/torque_end (n, 2), durations (n,)")
    if n == 0:
        return np.zeros((0, NX))
    steps = _steps(min(max(min_steps, int(np.ceil(float(h.max()) / max_step))), MAX_STEPS))
    q = np.vstack([T0.T, T1.T, h[None, :]])
    (xf,) = _rk4_columns(steps, _key(params))(x0.T, q)
    return np.asarray(xf.T, dtype=float)


def _key(params: RobotParams) -> tuple[float, ...]:
    return tuple(float(v) for v in params.vector())


def _steps(n: int) -> int:
    """``n`` rounded up to 1, 2, 3, 4, 6, 8, 12, 16, ... (few distinct cached functions)."""
    if n <= 4:
        return n
    p = 1 << (n - 1).bit_length()  # next power of two
    return 3 * p // 4 if 3 * p // 4 >= n else p


@lru_cache(maxsize=32)
def _rk4_bound(substeps: int, p: tuple[float, ...]) -> ca.Function:
    """:func:`_rk4_interval` for the robot of parameter vector ``p`` (folded in):
    (x0 [5], (T0 [2], T1 [2], h)) -> x(h)."""
    f = _rk4_interval(substeps)
    x = ca.SX.sym("x0", NX)
    q = ca.SX.sym("q", 2 * NU + 1)
    xf = f(x, ca.vertcat(q, ca.DM(np.asarray(p, dtype=float))))
    return ca.Function("rk4_robot", [x, q], [xf], ["x0", "p"], ["xf"])


@lru_cache(maxsize=32)
def _rk4_chain(substeps: int, p: tuple[float, ...]) -> ca.Function:
    """RK4_CHUNK intervals of :func:`_rk4_bound` chained: (x0 [5], q [5, RK4_CHUNK]) ->
    the states after each interval [5, RK4_CHUNK]."""
    return _rk4_bound(substeps, p).mapaccum("chain", RK4_CHUNK, ["x0"], ["xf"])


#: most RK4 steps per interval of a compiled chain (the C of more takes seconds to compile;
#: 1 serves the re-simulation of every plan sampled at up to RK4_MAX_STEP)
COMPILED_SUBSTEPS = 4


@cache
def _rk4_chain_compiled(substeps: int) -> ca.Function | None:
    """:func:`_rk4_interval` chained over RK4_CHUNK intervals with the robot's parameters an
    input of every interval: (x0 [5], (T0, T1, h, p) [5 + NP, RK4_CHUNK]) -> the states
    after each interval, compiled (:mod:`model.native`: one library for every robot); None
    where no compiled library can be had or ``substeps`` > COMPILED_SUBSTEPS (then
    :func:`_rk4_chain` is interpreted)."""
    if substeps > COMPILED_SUBSTEPS:
        return None
    chain = _rk4_interval(substeps).mapaccum(f"rk4_chain_{substeps}", RK4_CHUNK, ["x0"], ["xf"])
    fn = native("rk4", [chain])[0]
    return fn if fn.is_a("External") else None


@lru_cache(maxsize=32)
def _rk4_columns(substeps: int, p: tuple[float, ...]) -> ColumnFunction:
    return ColumnFunction(_rk4_bound(substeps, p))


#: largest step [s] of the fixed-step integrators below
RK4_MAX_STEP = 0.01
#: intervals per native call of the chained integrator
RK4_CHUNK = 512
#: most RK4 steps per interval of :func:`interval_end_states` (its function is unrolled)
MAX_STEPS = 64


@cache
def _rk4_interval(substeps: int) -> ca.Function:
    """``(x0 [5], q = (T0 [2], T1 [2], h, p [NP])) -> x(h)``: ``substeps`` classical RK4 steps
    over an interval of length h with the torque linear from T0 to T1."""
    x = ca.SX.sym("x", NX)
    T0 = ca.SX.sym("T0", NU)
    T1 = ca.SX.sym("T1", NU)
    h = ca.SX.sym("h")
    p = ca.SX.sym("p", NP)
    f = functions()["f_motor"]
    dt = h / substeps
    xk = x
    for k in range(substeps):
        s0 = k / substeps
        ds = 1.0 / substeps

        def T(s: float) -> ca.SX:
            return T0 + s * (T1 - T0)

        k1 = f(xk, T(s0), p)
        k2 = f(xk + dt / 2 * k1, T(s0 + ds / 2), p)
        k3 = f(xk + dt / 2 * k2, T(s0 + ds / 2), p)
        k4 = f(xk + dt * k3, T(s0 + ds), p)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    q = ca.vertcat(T0, T1, h, p)
    return ca.Function("rk4_interval", [x, q], [xk], ["x0", "p"], ["xf"])


def _bind(setter: Callable[..., None], i: int, a: FloatArray) -> None:
    """Bind the C-contiguous float64 array ``a`` as argument or result ``i`` of a CasADi
    function buffer (``FunctionBuffer.set_arg`` / ``set_res``; CasADi checks that it holds
    the input's or output's nonzeros, the size is the buffer's own)."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise ValueError("a function buffer needs a C-contiguous float64 array")
    setter(i, memoryview(a))  # type: ignore[arg-type]


def compiled_chains() -> int:
    """Load (or compile) the RK4 chains of up to COMPILED_SUBSTEPS steps per interval: a
    worker's warm-up, and the image build; the number available compiled."""
    return sum(_rk4_chain_compiled(k) is not None for k in range(1, COMPILED_SUBSTEPS + 1))


def simulate_fixed_step(
    params: RobotParams,
    initial_state: ArrayLike,
    t_samples: ArrayLike,
    torques: ArrayLike,
    t_out: ArrayLike | None = None,
    *,
    max_step: float = RK4_MAX_STEP,
) -> DirectResult:
    """:func:`simulate` with classical RK4 instead of CVODES, for checks on long plans.

    Each interval of the merged sample/output grid gets the same number of RK4 steps, at
    most ``max_step`` [s] long, over its exactly linear torque; the intervals are chained
    natively (``mapaccum``). The local error is O(step^5) on a smooth right-hand side:
    against CVODES at rtol 1e-10 it differs by micrometres over the scenario suite's plans
    (``tests/model/test_direct_fixed_step.py``).
    """
    g = _Grid.of(initial_state, t_samples, torques, t_out)
    h, n = g.h, g.h.size
    substeps = _steps(max(1, int(np.ceil(float(h.max()) / max_step - 1e-9))))
    pcols = np.vstack([g.Tg[:-1].T, g.Tg[1:].T, h[None, :]])
    # chained in chunks of one cached length (a mapaccum of n steps costs a build per n);
    # the last chunk is padded with intervals of zero length, which leave the state alone
    chunks = -(-n // RK4_CHUNK)
    pad = chunks * RK4_CHUNK - n
    if pad:
        fill = np.repeat(pcols[:, -1:], pad, axis=1)
        fill[2 * NU] = 0.0
        pcols = np.hstack([pcols, fill])
    # evaluated through a function buffer, reading and writing these arrays in place (a
    # CasADi call converts its arguments and results: twice the time of the integration);
    # CasADi's column-major (5, RK4_CHUNK) blocks are C-contiguous (RK4_CHUNK, 5) rows here
    q_rows = np.ascontiguousarray(pcols.T)
    compiled = _rk4_chain_compiled(substeps)
    # the compiled chain takes the robot's parameters in every column, the interpreted one
    # has them folded in
    q_chunk = np.empty((RK4_CHUNK, 2 * NU + 1 + (NP if compiled is not None else 0)))
    if compiled is not None:
        q_chunk[:, 2 * NU + 1 :] = params.vector()
    states = np.empty((chunks * RK4_CHUNK + 1, NX))
    states[0] = g.x0
    x = np.empty(NX)
    buf, trigger = (compiled or _rk4_chain(substeps, _key(params))).buffer()
    _bind(buf.set_arg, 0, x)
    _bind(buf.set_arg, 1, q_chunk)
    for c in range(chunks):
        x[:] = states[c * RK4_CHUNK]
        q_chunk[:, : 2 * NU + 1] = q_rows[c * RK4_CHUNK : (c + 1) * RK4_CHUNK]
        _bind(buf.set_res, 0, states[1 + c * RK4_CHUNK : 1 + (c + 1) * RK4_CHUNK])
        trigger()
    return g.result(states[: n + 1])

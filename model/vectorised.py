"""Evaluate a CasADi SX function on many columns at once with NumPy.

A CasADi ``Function`` called with K columns runs its virtual machine K times (about a
microsecond per column for eq. 9); the planner's checks evaluate the model at 10^4-10^6
points per plan. :class:`ColumnFunction` reads the SX function's instruction list once and
replays it with NumPy arrays of K elements per work slot, so the cost is one NumPy operation
per instruction whatever K is. The expression stays the one definition (:mod:`model.dynamics`);
this only evaluates it. Tests compare it with the CasADi call to rounding error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: below this many columns the CasADi call itself is faster
MIN_COLUMNS = 48

_UNARY: dict[int, Callable[[Any], Any]] = {
    ca.OP_ASSIGN: lambda x: x,
    ca.OP_NEG: np.negative,
    ca.OP_SQ: np.square,
    ca.OP_TWICE: lambda x: 2.0 * x,
    ca.OP_INV: np.reciprocal,
    ca.OP_SQRT: np.sqrt,
    ca.OP_EXP: np.exp,
    ca.OP_LOG: np.log,
    ca.OP_SIN: np.sin,
    ca.OP_COS: np.cos,
    ca.OP_TAN: np.tan,
    ca.OP_ASIN: np.arcsin,
    ca.OP_ACOS: np.arccos,
    ca.OP_ATAN: np.arctan,
    ca.OP_SINH: np.sinh,
    ca.OP_COSH: np.cosh,
    ca.OP_TANH: np.tanh,
    ca.OP_FABS: np.abs,
    ca.OP_SIGN: np.sign,
    ca.OP_FLOOR: np.floor,
    ca.OP_CEIL: np.ceil,
    ca.OP_NOT: np.logical_not,
}
_BINARY: dict[int, Callable[[Any, Any], Any]] = {
    ca.OP_ADD: np.add,
    ca.OP_SUB: np.subtract,
    ca.OP_MUL: np.multiply,
    ca.OP_DIV: np.divide,
    ca.OP_POW: np.power,
    ca.OP_CONSTPOW: np.power,
    ca.OP_FMIN: np.minimum,
    ca.OP_FMAX: np.maximum,
    ca.OP_ATAN2: np.arctan2,
    ca.OP_HYPOT: np.hypot,
    ca.OP_COPYSIGN: np.copysign,
    ca.OP_FMOD: np.fmod,
    ca.OP_LT: lambda a, b: np.less(a, b).astype(float),
    ca.OP_LE: lambda a, b: np.less_equal(a, b).astype(float),
    ca.OP_EQ: lambda a, b: np.equal(a, b).astype(float),
    ca.OP_NE: lambda a, b: np.not_equal(a, b).astype(float),
    ca.OP_AND: lambda a, b: np.logical_and(a, b).astype(float),
    ca.OP_OR: lambda a, b: np.logical_or(a, b).astype(float),
    ca.OP_IF_ELSE_ZERO: lambda c, x: np.where(c != 0, x, 0.0),
}


def bind(f: ca.Function, index: int, value: Any) -> ca.Function:
    """``f`` with its input ``index`` replaced by the constant ``value``: an SX function of
    the remaining inputs in which CasADi has folded every subexpression of the constant (for
    eq. 9, the lumped coefficients of a robot: 365 -> 155 instructions for one RK4 step)."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    fixed = ca.DM(np.asarray(value, dtype=float).reshape(f.sparsity_in(index).shape))
    call: list[Any] = [fixed if i == index else a for i, a in enumerate(args)]
    got = f(*call)
    outs: list[Any] = list(got) if isinstance(got, (list, tuple)) else [got]
    keep = [a for i, a in enumerate(args) if i != index]
    names = [f.name_in(i) for i in range(f.n_in()) if i != index]
    bound: ca.Function = ca.Function(
        f"{f.name()}_bound", keep, outs, names, [f.name_out(o) for o in range(f.n_out())]
    )
    return bound


class ColumnFunction:
    """``f`` (an SX function with dense inputs and outputs) evaluated column-wise.

    ``__call__(*args)``: each argument of shape (n_i, K) or (n_i,) (the same column for every
    K); returns one array (m_o, K) per output. Fewer than MIN_COLUMNS columns go through the
    CasADi call.
    """

    def __init__(self, f: ca.Function) -> None:
        if not f.is_a("SXFunction"):
            raise TypeError(f"{f.name()} is not an SX function")
        self._f = f
        self._n_work = int(f.sz_w())
        self._in_sizes = [int(f.nnz_in(i)) for i in range(f.n_in())]
        self._out_sizes = [int(f.nnz_out(i)) for i in range(f.n_out())]
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"input {i} of {f.name()} must be dense")
        for o in range(f.n_out()):
            if not f.sparsity_out(o).is_dense():
                raise ValueError(f"output {o} of {f.name()} must be dense")
        program: list[tuple[Any, ...]] = []
        for k in range(f.n_instructions()):
            op = int(f.instruction_id(k))
            ins = [int(v) for v in f.instruction_input(k)]
            outs = [int(v) for v in f.instruction_output(k)]
            if op == ca.OP_INPUT:
                program.append(("in", outs[0], ins[0], ins[1]))
            elif op == ca.OP_OUTPUT:
                program.append(("out", ins[0], outs[0], outs[1]))
            elif op == ca.OP_CONST:
                program.append(("const", outs[0], float(f.instruction_constant(k))))
            elif op in _UNARY:
                program.append(("unary", outs[0], _UNARY[op], ins[0]))
            elif op in _BINARY:
                program.append(("binary", outs[0], _BINARY[op], ins[0], ins[1]))
            else:
                raise NotImplementedError(f"{f.name()}: CasADi operation {op} is not supported")
        self._program = program

    def __call__(self, *args: Any) -> list[FloatArray]:
        if len(args) != len(self._in_sizes):
            raise ValueError(f"{self._f.name()} takes {len(self._in_sizes)} arguments")
        cols: list[FloatArray] = []
        K = 1
        for a, n in zip(args, self._in_sizes, strict=True):
            arr = np.asarray(a, dtype=float)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.shape[0] != n:
                raise ValueError(f"{self._f.name()}: an argument needs {n} rows, got {arr.shape}")
            cols.append(arr)
            K = max(K, arr.shape[1])
        if any(c.shape[1] not in (1, K) for c in cols):
            raise ValueError(f"{self._f.name()}: arguments disagree in their column counts")
        if K < MIN_COLUMNS:
            got = self._f(*[np.broadcast_to(c, (c.shape[0], K)) for c in cols])
            res = list(got) if isinstance(got, (list, tuple)) else [got]
            return [
                np.asarray(r, dtype=float).reshape(m, K)
                for r, m in zip(res, self._out_sizes, strict=True)
            ]
        work: list[Any] = [0.0] * self._n_work
        out = [np.zeros((m, K)) for m in self._out_sizes]
        for ins in self._program:
            kind = ins[0]
            if kind == "binary":
                work[ins[1]] = ins[2](work[ins[3]], work[ins[4]])
            elif kind == "unary":
                work[ins[1]] = ins[2](work[ins[3]])
            elif kind == "in":
                work[ins[1]] = cols[ins[2]][ins[3]]
            elif kind == "const":
                work[ins[1]] = ins[2]
            else:
                out[ins[2]][ins[3]] = work[ins[1]]
        return out

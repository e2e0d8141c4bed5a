"""CasADi SX functions as compiled C, loaded from shared libraries cached on disk.

CasADi's SX virtual machine interprets a function instruction by instruction. The same
functions written out as C by CasADi's code generator and compiled compute the same
operations in the same order (no floating-point liberties: ``-O2`` without
``-ffast-math``), so they return the same numbers, bit for bit, several times faster. Two
users: the planner's NLP interval functions (rows, objective, gradient, Jacobian and
Lagrangian Hessian, :func:`planners.transcription.interval_functions`: a fifth of a solve)
and the fixed-step RK4 chain of the plans' open-loop re-simulation
(:func:`model.direct.simulate_fixed_step`).

A library is named after the SHA-256 of its C source and the compiler flags, so it is
never used for other functions, whatever CasADi version or code wrote it. Where it comes
from:

1. the directory :func:`library_dir` (``PLANNER_NATIVE_DIR``; by default
   ``$XDG_CACHE_HOME/srm-planner/native`` or ``~/.cache/srm-planner/native``), filled by
   an earlier process or at image build time (``python -m planners.native_build DIR``);
2. else, if a C compiler is found (``CC``, else ``cc``) and ``PLANNER_NATIVE`` is not
   ``load``: compiled there (written to a temporary name and renamed into place, so
   workers compiling at once never load a partial file);
3. else, or when anything above fails: the SX functions themselves (interpreted; the same
   numbers, slower). ``PLANNER_NATIVE=off`` always takes this path.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from model.cache_dirs import cache_dir

log = logging.getLogger(__name__)

#: compiler flags: optimised, position independent, IEEE arithmetic kept exactly
CFLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared")
#: seconds a compilation may take before the interpreted functions are used instead
COMPILE_TIMEOUT = 120.0


def mode() -> str:
    """``PLANNER_NATIVE``: ``auto`` (load, else compile, else interpret; the default),
    ``load`` (load a library if there is one, never compile) or ``off`` (interpret)."""
    value = os.environ.get("PLANNER_NATIVE", "auto").strip().lower()
    return value if value in ("auto", "load", "off") else "auto"


def library_dir() -> Path:
    """Where the compiled libraries are kept (module docstring)."""
    return cache_dir("PLANNER_NATIVE_DIR", "native")


def compiler() -> str | None:
    """Path of the C compiler (``CC``, else ``cc``), or None."""
    return shutil.which(os.environ.get("CC", "cc"))


def source(name: str, functions: Sequence[ca.Function]) -> str:
    """The C source of ``functions`` in one translation unit (CasADi's code generator)."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        cg.add(fn)
    return str(cg.dump())


def library_path(name: str, code: str, directory: Path | None = None) -> Path:
    """The file the library of ``code`` has (or would have) in ``directory``."""
    digest = hashlib.sha256("\0".join([code, *CFLAGS]).encode()).hexdigest()[:24]
    return (directory or library_dir()) / f"{name}-{digest}.so"


def _compile(code: str, target: Path, cc: str) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as tmp:
        c_file = Path(tmp) / "functions.c"
        c_file.write_text(code, encoding="utf-8")
        so_tmp = Path(tmp) / target.name
        subprocess.run(
            [cc, *CFLAGS, "-o", str(so_tmp), str(c_file), "-lm"],
            check=True,
            capture_output=True,
            timeout=COMPILE_TIMEOUT,
        )
        os.replace(so_tmp, target)


def library(name: str, functions: Sequence[ca.Function], compile: bool = True) -> Path | None:
    """The compiled library of ``functions``, compiled now where it is missing and
    ``PLANNER_NATIVE`` and ``compile`` allow (module docstring); None where there is none to
    be had. Never raises for a missing or failing compiler."""
    how = mode()
    if how == "off":
        return None
    try:
        code = source(name, functions)
        target = library_path(name, code)
        if not target.exists():
            cc = None if how == "load" or not compile else compiler()
            if cc is None:
                return None
            _compile(code, target, cc)
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        log.warning("functions %s interpreted (no compiled library): %s", name, exc)
        return None
    return target


def _external(
    name: str, target: Path, functions: Sequence[ca.Function]
) -> list[ca.Function] | None:
    """``functions`` loaded from the library ``target``; None (with a warning) where it
    does not load."""
    try:
        return [ca.external(fn.name(), str(target)) for fn in functions]
    except RuntimeError as exc:
        log.warning("functions %s interpreted (%s does not load): %s", name, target, exc)
        return None


def native(name: str, functions: Sequence[ca.Function]) -> list[ca.Function]:
    """``functions`` (SX functions of distinct names) loaded from their compiled
    :func:`library` where there is one, else themselves."""
    target = library(name, functions)
    loaded = None if target is None else _external(name, target, functions)
    return list(functions) if loaded is None else loaded


def compiled(name: str, functions: Sequence[ca.Function]) -> list[ca.Function] | None:
    """``functions`` loaded from their compiled :func:`library` if it is there already
    (never compiling it), else None."""
    target = library(name, functions, compile=False)
    return None if target is None else _external(name, target, functions)

"""Compiled interval functions (model.native): the same numbers as the interpreted ones,
and every way of not having a library ends in the interpreted functions, never an error."""

from __future__ import annotations

import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from model import native
from model.direct import COMPILED_SUBSTEPS
from planners import native_build, transcription
from planners.native_build import build_all
from planners.native_build import main as native_build_main
from planners.transcription import FAMILIES, NATIVE_NAME, family_sets, interval_sx_functions

needs_cc = pytest.mark.skipif(native.compiler() is None, reason="no C compiler")


def _random_inputs(fn: ca.Function, rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.uniform(0.1, 2.0, fn.nnz_in(i)) for i in range(fn.n_in())]


@needs_cc
def test_compiled_interval_functions_equal_the_interpreted_ones_bit_for_bit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Rows, objective, gradient, Jacobian and Hessian of the interval with every path family
    and the clock: the C the code generator writes does the SX operations in their order,
    compiled without floating-point liberties, so the outputs are identical, not close."""
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    sx = interval_sx_functions((*FAMILIES, "duration")).functions()
    compiled = native.native(NATIVE_NAME, sx)
    assert all(c.is_a("External") for c in compiled)
    rng = np.random.default_rng(7)
    for ref, fast in zip(sx, compiled, strict=True):
        for _ in range(5):
            args = _random_inputs(ref, rng)
            for a, b in zip(ref(*args) if ref.n_out() > 1 else [ref(*args)],
                            fast(*args) if fast.n_out() > 1 else [fast(*args)],
                            strict=True):  # fmt: skip
                assert np.array_equal(np.asarray(a), np.asarray(b)), ref.name()


@needs_cc
def test_a_library_is_named_after_its_source_and_reused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    a = interval_sx_functions(()).functions()
    b = interval_sx_functions(("corridor",)).functions()
    pa = native.library_path(NATIVE_NAME, native.source(NATIVE_NAME, a))
    pb = native.library_path(NATIVE_NAME, native.source(NATIVE_NAME, b))
    assert pa != pb and pa.parent == tmp_path
    native.native(NATIVE_NAME, a)
    assert pa.exists() and not pb.exists()
    stamp = pa.stat().st_mtime_ns
    monkeypatch.setattr(native, "compiler", lambda: None)  # loaded, not compiled again
    assert all(f.is_a("External") for f in native.native(NATIVE_NAME, a))
    assert pa.stat().st_mtime_ns == stamp


def test_without_a_compiler_or_a_library_the_functions_are_interpreted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path / "empty"))
    monkeypatch.setattr(native, "compiler", lambda: None)
    sx = interval_sx_functions(()).functions()
    assert native.native(NATIVE_NAME, sx) == sx
    assert not (tmp_path / "empty").exists()


def test_load_mode_never_compiles_and_off_mode_never_loads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    sx = interval_sx_functions(()).functions()
    monkeypatch.setenv("PLANNER_NATIVE", "load")
    assert native.native(NATIVE_NAME, sx) == sx
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setenv("PLANNER_NATIVE", "off")
    assert native.native(NATIVE_NAME, sx) == sx


def test_a_failing_compiler_or_a_broken_library_falls_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    sx = interval_sx_functions(()).functions()
    monkeypatch.setattr(native, "compiler", lambda: "/bin/false")
    assert native.native(NATIVE_NAME, sx) == sx
    target = native.library_path(NATIVE_NAME, native.source(NATIVE_NAME, sx))
    assert not target.exists()  # nothing half-written left where a library is looked for
    target.write_bytes(b"not a shared library")
    assert native.native(NATIVE_NAME, sx) == sx


def test_an_unwritable_directory_falls_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(blocker / "native"))
    monkeypatch.setattr(native, "compiler", lambda: "/usr/bin/cc")
    sx = interval_sx_functions(()).functions()
    assert native.native(NATIVE_NAME, sx) == sx


@needs_cc
def test_build_all_compiles_every_family_set(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What the image build runs: the subsets of the 6 path families without both corridor
    forms (2^6 - 2^4 = 48) x (free, fixed duration)."""
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))  # restored after build_all's
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    # two compiler processes, as `make native` runs it
    paths = build_all(tmp_path / "lib", jobs=2)
    assert len(family_sets()) == 2 ** len(FAMILIES) - 2 ** (len(FAMILIES) - 2) == 48
    assert len(set(paths)) == 2 * 48
    assert all(p.exists() and p.parent == tmp_path / "lib" for p in paths)
    # a second run finds them all and compiles none (the files are not rewritten)
    stamps = {p: p.stat().st_mtime_ns for p in paths}
    assert build_all(tmp_path / "lib", jobs=1) == paths
    assert all(p.stat().st_mtime_ns == stamps[p] for p in paths)


def test_native_build_without_a_compiler_is_optional_only_when_asked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """`make native` (--optional) on a machine without a C compiler, or with one that fails:
    a message and exit 0; without --optional it stops, as an image build must."""
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    # both restored after build_all's
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    assert native_build_main([str(tmp_path / "lib"), "--optional"]) == 0
    assert "no C compiler" in capsys.readouterr().out
    assert not (tmp_path / "lib").exists()
    with pytest.raises(SystemExit, match="no C compiler"):
        native_build_main([str(tmp_path / "lib")])
    # a compiler that fails (false(1) exits 1): the same two answers. The RK4 chains are
    # taken as built: their loader is cached per process, and must not remember a failure
    false = shutil.which("false")
    assert false is not None
    monkeypatch.setenv("CC", false)
    monkeypatch.setattr(native_build, "compiled_chains", lambda: COMPILED_SUBSTEPS)
    assert native_build_main([str(tmp_path / "lib"), "--optional"]) == 0
    assert "not built" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="not built"):
        native_build_main([str(tmp_path / "lib")])


@needs_cc
def test_the_compiled_re_simulation_equals_the_interpreted_one_bit_for_bit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """simulate_fixed_step over a 3000-sample plan (six chunks, the last one padded) with
    the compiled RK4 chain (the robot's parameters an input) and with the interpreted one
    (the parameters folded in): identical states; and with 5 substeps (more than
    COMPILED_SUBSTEPS) it is interpreted."""
    from model import direct
    from model.params import default_robot

    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    direct._rk4_chain_compiled.cache_clear()
    robot = default_robot()
    rng = np.random.default_rng(11)
    t = np.arange(3000) * 0.005
    torques = np.column_stack([np.sin(t / 3.0), np.cos(t / 5.0)]) * 0.5 + rng.normal(
        0, 0.01, (3000, 2)
    )
    x0 = np.array([0.0, 0.0, 0.3, 0.2, 0.1])
    assert direct._rk4_chain_compiled(1) is not None
    fast = direct.simulate_fixed_step(robot, x0, t, torques, t_out=t[::100])
    with monkeypatch.context() as m:
        m.setattr(direct, "_rk4_chain_compiled", lambda substeps: None)
        slow = direct.simulate_fixed_step(robot, x0, t, torques, t_out=t[::100])
    assert np.array_equal(fast.states, slow.states)
    assert float(np.abs(fast.states[-1, :2]).max()) > 1.0  # it went somewhere
    assert direct._rk4_chain_compiled(direct.COMPILED_SUBSTEPS + 1) is None
    direct._rk4_chain_compiled.cache_clear()


@needs_cc
def test_loading_every_family_set_loads_the_compiled_ones_and_never_compiles(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker's warm-up (:func:`planners.transcription.load_interval_functions`): the sets
    whose library is compiled come back as the compiled functions, the others are left for
    :func:`~planners.transcription.interval_functions` to make when a request needs them
    (nothing compiled, nothing interpreted kept)."""
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path))
    monkeypatch.setenv("PLANNER_NATIVE", "auto")
    monkeypatch.setattr(transcription, "_INTERVAL_FUNCTIONS", {})
    there = ("corridor",)
    native.native(NATIVE_NAME, interval_sx_functions(there).functions())
    files = sorted(tmp_path.iterdir())
    assert transcription.load_interval_functions([there, ()]) == 1
    assert sorted(tmp_path.iterdir()) == files  # () was not compiled
    assert set(transcription._INTERVAL_FUNCTIONS) == {there}
    loaded = transcription.interval_functions(there)
    assert all(f.is_a("External") for f in loaded.functions())
    assert transcription.load_interval_functions([there]) == 0  # already there

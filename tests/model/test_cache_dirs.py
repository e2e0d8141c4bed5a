"""Where the model keeps what later processes reuse (model.cache_dirs)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from model import cache_dirs
from model.native import library_dir


def test_the_variable_names_the_directory(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PLANNER_NATIVE_DIR", str(tmp_path / "libs"))
    assert library_dir() == tmp_path / "libs"


def test_the_user_cache_root(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("PLANNER_NATIVE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert library_dir() == tmp_path / "srm-planner" / "native"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dirs.cache_dir("UNSET_VARIABLE_FOR_TEST", "envelopes") == (
        tmp_path / "home" / ".cache" / "srm-planner" / "envelopes"
    )


def test_without_a_home_directory_the_temporary_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """A service user without a home directory still gets a cache (not an exception)."""
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home() -> Path:
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert cache_dirs.cache_root() == Path(tempfile.gettempdir()) / "srm-planner"

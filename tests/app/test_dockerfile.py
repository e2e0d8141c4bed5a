"""The Dockerfile ships every package the project builds (a cheap guard; the image itself is
checked by ``make image-test``, which CI runs after the test suite)."""

from __future__ import annotations

import re
import tomllib

from tests.app.conftest import ROOT


def test_dockerfile_copies_every_package_and_the_scenarios() -> None:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = pyproject["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = sorted({p.rstrip("*").split(".")[0] for p in include})
    dockerfile = (ROOT / "Dockerfile").read_text()
    ignore = (ROOT / ".dockerignore").read_text().split()
    for name in [*packages, "examples"]:
        assert re.search(rf"^COPY {name} \./{name}$", dockerfile, re.M), name
        assert f"!{name}/" in ignore, name
    assert re.search(r"^USER \d+", dockerfile, re.M)
    assert re.search(r'^CMD \["python3", "-m", "app"\]$', dockerfile, re.M)
    assert "HEALTHCHECK" in dockerfile and "/healthz" in dockerfile
    assert "ARG BASE_IMAGE=debian:bookworm-slim" in dockerfile
    assert "requirements.lock" in dockerfile


def test_the_image_serves_the_example_profiles() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    found = re.search(r"SRM_PROFILES_DIR=(\S+)", dockerfile)
    assert found and found.group(1) == "/srv/examples/profiles"  # WORKDIR /srv, examples copied
    assert sorted(p.name for p in (ROOT / "examples" / "profiles").glob("*.json")) == [
        "compact-amr.json",
        "heavy-cart.json",
    ]

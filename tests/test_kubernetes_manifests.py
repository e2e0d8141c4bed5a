"""The Kubernetes manifests of ``deploy/kubernetes/`` against the Kubernetes API schemas
(``kubernetes-validate``, strict: no unknown fields), linted (``yamllint``), and checked for
what a rollout that loses nothing needs (docs/deploy.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import kubernetes_validate
import pytest
import yaml
from yamllint import linter
from yamllint.config import YamlLintConfig

from app.core.config import Settings
from app.services.dispatch import hard_timeout

DIR = Path(__file__).resolve().parents[1] / "deploy" / "kubernetes"
#: the Kubernetes versions the manifests must be valid for
VERSIONS = ("1.29.0", "1.33.0")
LINT = YamlLintConfig(
    "extends: default\nrules:\n  line-length: {max: 100}\n  document-start: disable\n"
    "  comments: {min-spaces-from-content: 1}\n"
)


def _documents(path: Path) -> list[dict[str, Any]]:
    return [d for d in yaml.safe_load_all(path.read_text()) if d]


def _kustomization() -> dict[str, Any]:
    return _documents(DIR / "kustomization.yaml")[0]


def _base() -> dict[str, dict[str, Any]]:
    """The base's resources by kind (the files the kustomization lists)."""
    out: dict[str, dict[str, Any]] = {}
    for name in _kustomization()["resources"]:
        for doc in _documents(DIR / name):
            out[doc["kind"]] = doc
    return out


@pytest.mark.parametrize("path", sorted(DIR.glob("*.yaml")), ids=lambda p: p.name)
def test_manifests_lint_clean(path: Path) -> None:
    problems = list(linter.run(path.read_text(), LINT, str(path)))
    assert not problems, [f"{p.line}:{p.column} {p.message}" for p in problems]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize(
    "path", sorted(p for p in DIR.glob("*.yaml") if p.name != "kustomization.yaml"), ids=str
)
def test_manifests_are_valid_kubernetes(path: Path, version: str) -> None:
    for doc in _documents(path):
        kubernetes_validate.validate(doc, version, strict=True)


def test_kustomization_lists_existing_files() -> None:
    kz = _kustomization()
    assert kz["kind"] == "Kustomization"
    for name in kz["resources"]:
        assert (DIR / name).is_file(), name
    assert set(_base()) == {"Deployment", "Service", "HorizontalPodAutoscaler",
                            "PodDisruptionBudget"}  # fmt: skip


def test_deployment_is_built_for_rollouts_that_lose_nothing() -> None:
    base = _base()
    dep = base["Deployment"]
    pod = dep["spec"]["template"]["spec"]
    (c,) = pod["containers"]
    env = {e["name"]: e["value"] for e in c["env"]}
    workers = int(env["SRM_WORKERS"])
    # one core per worker
    assert float(c["resources"]["requests"]["cpu"]) == workers
    # probes on the service's own endpoints; the startup probe covers the warm-up
    assert c["readinessProbe"]["httpGet"]["path"] == "/readyz"
    assert c["livenessProbe"]["httpGet"]["path"] == "/healthz"
    start = c["startupProbe"]
    assert start["httpGet"]["path"] == "/readyz"
    assert start["periodSeconds"] * start["failureThreshold"] >= 120
    # the grace period outlasts the preStop pause plus the drain of a plan at the cap
    settings = Settings(
        solver_time_limit_max=float(env["SRM_SOLVER_TIME_LIMIT_MAX"]),
        solver_time_limit=min(30.0, float(env["SRM_SOLVER_TIME_LIMIT_MAX"])),
    )
    drain = hard_timeout(settings, settings.solver_time_limit_max) + 5.0 + settings.drain_linger
    pre = c["lifecycle"]["preStop"]["exec"]["command"]
    assert pre[0] == "sleep"
    assert pod["terminationGracePeriodSeconds"] >= int(pre[1]) + drain
    assert pod["terminationGracePeriodSeconds"] > settings.solver_time_limit_max
    # hardening
    sec = c["securityContext"]
    assert sec["readOnlyRootFilesystem"] is True
    assert sec["allowPrivilegeEscalation"] is False
    assert sec["capabilities"]["drop"] == ["ALL"]
    assert pod["securityContext"]["runAsNonRoot"] is True
    assert any(m["mountPath"] == "/tmp" for m in c["volumeMounts"])  # numba's cache
    # a rolling update never goes below the replicas; the budget keeps one up
    assert dep["spec"]["strategy"]["rollingUpdate"]["maxUnavailable"] == 0
    assert base["PodDisruptionBudget"]["spec"]["minAvailable"] >= 1
    # the Service and the autoscaler point at the Deployment
    assert base["Service"]["spec"]["selector"] == dep["spec"]["selector"]["matchLabels"]
    target = base["HorizontalPodAutoscaler"]["spec"]["scaleTargetRef"]
    assert (target["kind"], target["name"]) == ("Deployment", dep["metadata"]["name"])


def test_queue_depth_autoscaler_uses_an_exported_metric() -> None:
    (hpa,) = _documents(DIR / "hpa-queue-depth.yaml")
    names = [m["pods"]["metric"]["name"] for m in hpa["spec"]["metrics"] if m["type"] == "Pods"]
    from app.core.metrics import Metrics

    exported = Metrics().render().decode()
    for name in names:
        assert f"# TYPE {name} gauge" in exported, name

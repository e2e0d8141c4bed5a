"""SRM_RESIDENT_HEAP: the setting, the workers' copy of it and the planner's constants agree
(the settings module stays free of the planner's imports, so the numbers are written twice),
and the setting reaches the workers' configuration."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from app.core.config import Settings
from app.main import SERVICE_RESIDENT_HEAP, worker_config
from app.workers.protocol import WorkerConfig
from planners import heap


def test_the_defaults_are_the_planners() -> None:
    field = Settings.model_fields["resident_heap"]
    assert field.default == WorkerConfig().resident_heap == heap.RESIDENT_BYTES
    le = [m.le for m in field.metadata if getattr(m, "le", None) is not None]
    assert le == [heap.MAX_RESIDENT_BYTES]
    assert SERVICE_RESIDENT_HEAP <= heap.MAX_RESIDENT_BYTES


def test_the_setting_reaches_the_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SRM_RESIDENT_HEAP", str(16 << 20))
    assert worker_config(Settings()).resident_heap == 16 << 20
    monkeypatch.setenv("SRM_RESIDENT_HEAP", str(heap.MAX_RESIDENT_BYTES + 1))
    with pytest.raises(ValidationError, match="resident_heap"):
        Settings()

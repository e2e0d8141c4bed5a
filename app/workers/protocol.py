"""Messages between the service process and its worker processes (all picklable).

service -> worker: a :class:`Task`, or ``None`` to stop.
worker -> service: ``("ready", info)`` once after start-up, then one :class:`Outcome` per task.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from model.srm import MotorParams


@dataclass(frozen=True)
class WorkerConfig:
    """What a worker needs to know from the settings."""

    log_level: str = "info"
    warmup: bool = True
    enable_test_tasks: bool = False
    max_samples: int = 200_000
    currents_max_duration: float = 300.0
    currents_max_buckets: int = 20_000
    currents_parallel: bool = True
    #: resident memory a worker may use while it runs a task [bytes] (0: no limit)
    worker_memory: int = 0
    #: C heap touched while warming up and kept between tasks [bytes] (planners.heap)
    resident_heap: int = 64 << 20
    #: the motors of the service's profiles other than the default one, whose torque-speed
    #: envelopes (``limits.motor_envelope``, 2-7 s each) a worker computes while warming up
    profile_motors: tuple[MotorParams, ...] = ()


@dataclass(frozen=True)
class Task:
    """One unit of work: ``kind`` names the task function, ``payload`` its argument."""

    kind: str
    payload: Any
    time_limit: float = 60.0
    request_id: str = ""


@dataclass
class Outcome:
    """Result of a task: JSON ``body`` bytes, or a ``problem`` (status, code, detail, ...).

    ``stats``: worker-side timings [s] (``worker_seconds``, ``encode_seconds`` and the task's
    own, e.g. ``solve_seconds``) and labels such as ``solver_status``.
    """

    body: bytes | None = None
    problem: dict[str, Any] | None = None
    headers: dict[str, str] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.problem is None

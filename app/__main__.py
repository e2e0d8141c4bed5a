"""``python -m app``: one uvicorn process (with the worker pool inside) on HOST:PORT.

The process drains on SIGTERM (:mod:`app.core.server`): it finishes the requests it has
admitted, answers new ones 503 and exits 0. A bad robot and motor profile file
(``SRM_PROFILES_DIR``) stops the start: one line on stderr naming the file and the field,
exit status 3.
"""

from __future__ import annotations

import sys

import uvicorn

from app.core.config import get_settings
from app.core.logging import uvicorn_log_config
from app.core.server import DrainingServer
from app.main import create_app
from app.services.dispatch import hard_timeout
from app.services.profiles import ProfileError

STARTUP_FAILURE = 3


def main() -> None:
    """Serve the app with the settings of the environment."""
    settings = get_settings()
    try:
        app = create_app(settings)
    except ProfileError as exc:
        print(f"srm-trajectory: not started: {exc}", file=sys.stderr)
        sys.exit(STARTUP_FAILURE)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_config=uvicorn_log_config(settings.log_level),
        access_log=False,
        proxy_headers=True,
        timeout_graceful_shutdown=10,
    )
    # the longest an admitted request may still run: its hard timeout at the time-limit cap
    drain = hard_timeout(settings, settings.solver_time_limit_max) + 5.0
    server = DrainingServer(config, app, drain_timeout=drain, linger=settings.drain_linger)
    server.run()
    if not server.started:
        sys.exit(STARTUP_FAILURE)


if __name__ == "__main__":
    main()

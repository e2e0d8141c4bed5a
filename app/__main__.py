"""``python -m app``: one uvicorn process (with the worker pool inside) on HOST:PORT."""

from __future__ import annotations

import uvicorn

from app.core.config import get_settings
from app.core.logging import uvicorn_log_config


def main() -> None:
    """Serve the app with the settings of the environment."""
    settings = get_settings()
    uvicorn.run(
        "app.main:create_app",
        factory=True,
        host=settings.host,
        port=settings.port,
        log_config=uvicorn_log_config(settings.log_level),
        access_log=False,
        proxy_headers=True,
        timeout_graceful_shutdown=10,
    )


if __name__ == "__main__":
    main()

"""The HTTP service (FastAPI): planner, direct and inverse problems and SRM drive simulation.

Entry points: :func:`app.main.create_app` (the ASGI application factory) and ``python -m app``
(one uvicorn process with the worker pool inside; settings from the environment, see
:mod:`app.core.config`).
"""

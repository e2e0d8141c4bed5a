"""The service logic behind the routes; the ``run_*`` functions run in worker processes."""

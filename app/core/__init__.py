"""Settings, logging, errors, metrics and middleware of the service."""

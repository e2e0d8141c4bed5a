"""The HTTP layer: thin routers, dependencies, problem responses and the OpenAPI document."""

"""Request and response models of the HTTP API (pydantic v2, SI units, arrays as columns).

Every request model forbids unknown fields and rejects NaN and infinity; every number has a
physical range and every array a length bound (see :mod:`app.schemas.common`).
"""

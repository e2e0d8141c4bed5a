# syntax=docker/dockerfile:1
# The srm-trajectory HTTP service: one uvicorn process with the solver worker pool inside.
#
#   docker build -t srm-trajectory .
#   docker run --rm -p 8000:8000 -e SRM_WORKERS=2 srm-trajectory
#
# The example robot and motor profiles of examples/profiles/ are served (SRM_PROFILES_DIR);
# mount a directory of your own there, or point SRM_PROFILES_DIR elsewhere.
#
# BASE_IMAGE must be Debian bookworm (its python3 is 3.11, the version the lock targets).
ARG BASE_IMAGE=debian:bookworm-slim

# ---- build: a virtual environment from the runtime lock file ------------------------------
FROM ${BASE_IMAGE} AS build
# Optional, for builds behind a TLS-intercepting proxy: a CA bundle path for pip (see
# deploy/test-image.sh). Unset on a normal Docker host.
ARG PIP_CERT
ENV DEBIAN_FRONTEND=noninteractive \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
# gcc and the C library headers compile the planner's interval functions (below); the
# runtime stage has no compiler and loads them
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3 python3-venv ca-certificates \
       gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /srv
COPY requirements.lock ./
RUN python3 -m venv /opt/venv \
    && /opt/venv/bin/pip install --no-deps -r requirements.lock
COPY model ./model
COPY planners ./planners
COPY tracking ./tracking
COPY app ./app
COPY examples ./examples
RUN /opt/venv/bin/python -m compileall -q model planners tracking app \
    && /opt/venv/bin/python -m planners.native_build /srv/native --jobs "$(nproc)"

# ---- runtime: Debian's python3, the venv, the code, a non-root user -----------------------
FROM ${BASE_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update \
    && apt-get install -y --no-install-recommends python3 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --user-group --home-dir /srv --shell /usr/sbin/nologin srm
COPY --from=build /opt/venv /opt/venv
COPY --from=build /srv /srv
WORKDIR /srv
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    NUMBA_CACHE_DIR=/tmp/numba-cache \
    PLANNER_ENVELOPE_DIR=/tmp/srm-envelopes \
    PLANNER_NATIVE_DIR=/srv/native \
    PLANNER_NATIVE=load \
    SRM_PROFILES_DIR=/srv/examples/profiles \
    HOST=0.0.0.0 \
    PORT=8000
USER 10001:10001
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=3s --start-period=120s --retries=3 \
    CMD ["python3", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('PORT', '8000') + '/healthz', timeout=2)"]
CMD ["python3", "-m", "app"]

#!/usr/bin/env bash
# Build the Dockerfile and prove that the image serves, on a machine without a Docker daemon
# and without an image registry (`make image-test`; .ci/run runs it after `make test`).
#
#  1. Installs buildah, podman and debootstrap from Debian if they are missing (needs root).
#  2. Creates a Debian bookworm base image with debootstrap (minbase) from the Debian mirror
#     of this machine's own apt sources, and imports it as localhost/srm-base:bookworm
#     (reused on later runs; SRM_IMAGE_REBUILD_BASE=1 makes a new one).
#  3. Builds the Dockerfile with BASE_IMAGE=that base, chroot isolation and the vfs storage
#     driver, in Docker format (so that HEALTHCHECK is kept).
#  4. Checks the image's configuration (non-root user, exec-form CMD, HEALTHCHECK) and that it
#     loads compiled interval functions without a compiler of its own, starts
#     the CMD with `buildah run --isolation chroot` (podman run cannot set rlimits here) on a
#     free loopback port, and checks GET /healthz, GET /readyz and one POST /plan.
#  5. Stops the service (by its own process group) and removes the working container.
set -euo pipefail
cd "$(dirname "$0")/.."

BASE_IMAGE="localhost/srm-base:bookworm"
IMAGE="localhost/srm-trajectory:test"
STORAGE=(--storage-driver vfs)
WORK="$(mktemp -d /tmp/srm-image-test.XXXXXX)"
SERVICE_PID=""
CONTAINER=""

log() { printf '[image-test] %s\n' "$*" >&2; }

cleanup() {
  if [ -n "$SERVICE_PID" ] && kill -0 "$SERVICE_PID" 2>/dev/null; then
    kill -TERM -- "-$SERVICE_PID" 2>/dev/null || true
    for _ in $(seq 1 40); do kill -0 "$SERVICE_PID" 2>/dev/null || break; sleep 0.5; done
    kill -KILL -- "-$SERVICE_PID" 2>/dev/null || true
  fi
  if [ -n "$CONTAINER" ]; then
    buildah "${STORAGE[@]}" rm "$CONTAINER" >/dev/null 2>&1 || true
  fi
  rm -rf "$WORK"
}
trap cleanup EXIT

# ---- 1. tools ------------------------------------------------------------------------------
need=()
command -v buildah >/dev/null || need+=(buildah)
command -v podman >/dev/null || need+=(podman)
command -v debootstrap >/dev/null || need+=(debootstrap)
if [ "${#need[@]}" -gt 0 ]; then
  log "installing ${need[*]} from Debian"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${need[@]}" >/dev/null
fi

# ---- 2. base image from this machine's Debian mirror --------------------------------------
debian_mirror() {
  # deb822 sources first (URIs: + Suites: containing bookworm), then one-line sources
  local f
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    awk '
      BEGIN { RS = ""; FS = "\n" }
      {
        uri = ""; suites = ""
        for (i = 1; i <= NF; i++) {
          if ($i ~ /^URIs:/) { sub(/^URIs:[ \t]*/, "", $i); split($i, u, " "); uri = u[1] }
          if ($i ~ /^Suites:/) { suites = $i }
        }
        if (uri != "" && suites ~ /(^|[ \t])bookworm([ \t]|$)/ && uri !~ /security/) {
          print uri; exit
        }
      }' "$f"
  done | head -n1 | grep . && return 0
  grep -hE '^deb[[:space:]]+(\[[^]]*\][[:space:]]+)?[a-z]+://[^[:space:]]+[[:space:]]+bookworm[[:space:]]' \
    /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null \
    | sed -E 's/^deb[[:space:]]+(\[[^]]*\][[:space:]]+)?//' | awk '{print $1; exit}' | grep .
}

if [ "${SRM_IMAGE_REBUILD_BASE:-0}" = "1" ]; then
  podman "${STORAGE[@]}" rmi -f "$BASE_IMAGE" >/dev/null 2>&1 || true
fi
if ! podman "${STORAGE[@]}" image exists "$BASE_IMAGE"; then
  MIRROR="$(debian_mirror)" || { log "no Debian bookworm mirror in the apt sources"; exit 1; }
  log "debootstrap bookworm (minbase) from the machine's mirror $MIRROR"
  debootstrap --variant=minbase bookworm "$WORK/rootfs" "$MIRROR" >"$WORK/debootstrap.log" 2>&1 \
    || { tail -n 30 "$WORK/debootstrap.log"; exit 1; }
  rm -rf "$WORK/rootfs/var/cache/apt/archives/"*.deb "$WORK/rootfs/var/lib/apt/lists/"*
  tar -C "$WORK/rootfs" -c . | podman "${STORAGE[@]}" import - "$BASE_IMAGE" >/dev/null
  rm -rf "$WORK/rootfs"
fi
log "base image: $BASE_IMAGE"

# ---- 3. build --------------------------------------------------------------------------------
build_args=(--build-arg "BASE_IMAGE=$BASE_IMAGE")
volumes=()
# Behind a TLS-intercepting egress proxy pip needs this machine's CA bundle: mount it for the
# RUN steps only (nothing of it is written into the image).
HOST_CA="${SRM_HOST_CA:-/etc/ssl/certs/ca-certificates.crt}"
if [ -f "$HOST_CA" ]; then
  volumes+=(--volume "$HOST_CA:/run/host-ca/ca.crt:ro")
  build_args+=(--build-arg "PIP_CERT=/run/host-ca/ca.crt")
fi
log "building $IMAGE (chroot isolation, vfs storage)"
buildah "${STORAGE[@]}" build --isolation chroot --format docker --pull=never \
  "${build_args[@]}" "${volumes[@]}" -t "$IMAGE" -f Dockerfile . >"$WORK/build.log" 2>&1 \
  || { tail -n 40 "$WORK/build.log"; exit 1; }
log "built $IMAGE"
# vfs keeps every layer as a full copy: drop the images the new tag replaced
buildah "${STORAGE[@]}" rmi --prune >/dev/null 2>&1 || true

# ---- 4. configuration and a running service ------------------------------------------------
buildah "${STORAGE[@]}" inspect --type image "$IMAGE" >"$WORK/inspect.json"
python3 - "$WORK/inspect.json" >"$WORK/cmd" <<'PY'
import json, sys
cfg = json.load(open(sys.argv[1]))["Docker"]["config"]
user = cfg.get("User", "")
assert user and not user.startswith(("0", "root")), f"runs as root: {user!r}"
cmd = cfg.get("Cmd") or []
assert cmd[:3] == ["python3", "-m", "app"], f"CMD is not the exec form of python3 -m app: {cmd}"
test = (cfg.get("Healthcheck") or {}).get("Test") or []
assert test and "/healthz" in " ".join(test), f"no HEALTHCHECK on /healthz: {test}"
print(f"[image-test] config ok: user {user}, CMD {cmd}, HEALTHCHECK {test[0]}", file=sys.stderr)
print("\n".join(cmd))
PY

PORT="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
CONTAINER="$(buildah "${STORAGE[@]}" from --pull=never "$IMAGE")"
# the planner's interval functions are compiled in the build stage and loaded here (the
# runtime stage has no compiler: model.native)
buildah "${STORAGE[@]}" run --isolation chroot "$CONTAINER" -- python3 -c '
from model.native import compiler
from planners.transcription import (
    COMMON_FAMILIES, family_sets, interval_functions, layout_family_sets,
    load_interval_functions,
)
assert compiler() is None, "a C compiler in the runtime image"
# the largest family sets (each corridor form with every limit) and the common ones
sets = family_sets()
largest = [f for f in sets if len(f) == max(map(len, sets))]
for fams in [*largest, *COMMON_FAMILIES]:
    for timed in ((), ("duration",)):
        fns = interval_functions((*fams, *timed)).functions()
        assert all(f.is_a("External") for f in fns), (fams, [f.class_name() for f in fns])
# what a worker loads in its warm-up: every other set, compiled
load_interval_functions(layout_family_sets())
for fams in layout_family_sets():
    assert all(f.is_a("External") for f in interval_functions(fams).functions()), fams
from model.direct import COMPILED_SUBSTEPS, compiled_chains
assert compiled_chains() == COMPILED_SUBSTEPS, "the RK4 chains are not compiled"
print(f"[image-test] interval functions of {len(layout_family_sets())} family sets and RK4 chains: compiled libraries loaded, no compiler in the image")
' || exit 1
mapfile -t CMD <"$WORK/cmd"
log "starting '${CMD[*]}' in $CONTAINER on 127.0.0.1:$PORT"
setsid buildah "${STORAGE[@]}" run --isolation chroot \
  --env HOST=127.0.0.1 --env "PORT=$PORT" --env SRM_WORKERS=2 \
  "$CONTAINER" -- "${CMD[@]}" >"$WORK/service.log" 2>&1 &
SERVICE_PID=$!

URL="http://127.0.0.1:$PORT"
for _ in $(seq 1 240); do
  curl -fsS -m 2 "$URL/healthz" >/dev/null 2>&1 && break
  kill -0 "$SERVICE_PID" 2>/dev/null || { tail -n 40 "$WORK/service.log"; exit 1; }
  sleep 0.5
done
curl -fsS -m 2 "$URL/healthz" | grep -q '"ok"' || { tail -n 40 "$WORK/service.log"; exit 1; }
log "GET /healthz: ok"
ready=""
for _ in $(seq 1 360); do
  if curl -fsS -m 2 "$URL/readyz" 2>/dev/null | grep -q '"ready"'; then ready=1; break; fi
  sleep 0.5
done
[ -n "$ready" ] || { log "not ready"; tail -n 40 "$WORK/service.log"; exit 1; }
log "GET /readyz: ready"
python3 - "$URL" <<'PY'
import json, sys, urllib.request
url = sys.argv[1]
body = json.load(open("examples/scenarios/square-4m.json"))["request"]
req = urllib.request.Request(
    f"{url}/plan", data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
)
with urllib.request.urlopen(req, timeout=300) as r:
    plan = json.load(r)
    assert r.status == 200
assert plan["status"] in ("optimal", "acceptable"), plan.get("status")
assert len(plan["trajectory"]["t"]) == len(plan["torques"]["left"]) > 100
assert plan["currents"] and plan["currents"]["phases"] == 4
print(f"[image-test] POST /plan: {plan['status']}, duration {plan['duration']:.3f} s, "
      f"{len(plan['trajectory']['t'])} samples, currents of {plan['currents']['phases']} phases",
      file=sys.stderr)
# the image ships the example profiles (SRM_PROFILES_DIR)
with urllib.request.urlopen(f"{url}/v1/profiles", timeout=30) as r:
    names = [p["name"] for p in json.load(r)["profiles"]]
assert names == ["default", "compact-amr", "heavy-cart"], names
print(f"[image-test] GET /v1/profiles: {', '.join(names)}", file=sys.stderr)
PY
log "PASS: the image builds, loads its compiled interval functions, runs as a non-root user and serves /healthz, /readyz, /plan and /v1/profiles"

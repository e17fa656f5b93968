#!/usr/bin/env bash
# `make compose-demo`: the project's compose.yaml, run by docker-compose 1.29.2 against podman's
# Docker-compatible API (`podman system service`, started here on a socket of its own and stopped at
# the end). Fresh secrets first (deploy/compose/make_secrets.py: the router's logins and ACL, a
# password per component, the API token). Up with 3 detectors; one plan over the gateway's published
# HTTP port (with the API token) and one over Zenoh (`tapa plan` inside the gateway's container,
# logged in as the CLI `tapa`, its password given on stdin, which reaches the router by its name);
# the same without a login is refused by the router; `down` and `up` again: the gateway's SQLite
# volume still holds both plans; then `down` (the volume stays, as in Docker; `docker-compose down
# -v` removes it). Images: `make images` (tagged here with the names docker-compose gives images it
# builds, so `up --no-build` runs them).
set -euo pipefail
cd "$(dirname "$0")/../.."
export CONTAINERS_CONF="${CONTAINERS_CONF:-$PWD/deploy/podman/containers.conf}"
PROJECT=${COMPOSE_PROJECT_NAME:-tapa}
PORT=8080  # compose.yaml publishes the gateway on 127.0.0.1:8080
INSTRUCTION=${TAPA_DEMO_INSTRUCTION:-I want to watch TV}
SCENE=${TAPA_DEMO_SCENE:-FloorPlan201}
RUN=$PWD/.tapa/compose-demo
SECRETS=$PWD/.tapa/compose-secrets  # compose.yaml's secrets (TAPA_COMPOSE_SECRETS, set in .env)
mkdir -p "$RUN"
SOCKET=$RUN/podman.sock
export DOCKER_HOST=unix://$SOCKET
COMPOSE=(.venv-compose/bin/docker-compose --project-name "$PROJECT" --file compose.yaml)
start=$SECONDS
say() { echo "compose-demo [$((SECONDS - start)) s]: $*" >&2; }

podman system service --time=0 "$DOCKER_HOST" >"$RUN/podman-service.log" 2>&1 &
service_pid=$!
cleanup() {
    local rc=$?
    if [ $rc -ne 0 ]; then
        say "failed (exit $rc); the last lines of each container's log:"
        for c in $(podman ps -a --filter "label=com.docker.compose.project=$PROJECT" --format '{{.Names}}'); do
            echo "--- $c" >&2
            podman logs --tail 15 "$c" >&2 || true
        done
        "${COMPOSE[@]}" down >/dev/null 2>&1 || true
    fi
    kill "$service_pid" 2>/dev/null || true
    wait "$service_pid" 2>/dev/null || true
    exit $rc
}
trap cleanup EXIT
for _ in $(seq 100); do [ -S "$SOCKET" ] && break; sleep 0.1; done

for part in router sim detector explorer planner gateway; do
    podman tag "localhost/tapa-$part:latest" "${PROJECT}_$part:latest"
done

say "fresh secrets in $SECRETS (the router's logins and ACL, one password per component, the API token)"
.venv/bin/python deploy/compose/make_secrets.py
# The token goes to curl in a header file (mode 600), never on a command line.
(umask 077 && printf 'Authorization: Bearer %s\n' "$(cat "$SECRETS/api-token")" >"$RUN/auth-header")
api() { curl -sf -H @"$RUN/auth-header" "$@"; }

healthy() {  # every service behind the gateway alive, with N detectors
    curl -sf "http://127.0.0.1:$PORT/healthz" 2>/dev/null | python3 2>/dev/null -c "
import json, sys
h = json.load(sys.stdin)
sys.exit(0 if h['status'] == 'ok' and len(h['services']['detector']) >= $1 else 1)"
}
up() {
    "${COMPOSE[@]}" up --detach --no-build "$@"
    say "waiting for every service (the gateway's /healthz)"
    for _ in $(seq 240); do healthy "${DETECTORS:-1}" && return 0; sleep 0.5; done
    curl -s "http://127.0.0.1:$PORT/healthz" >&2 || true
    return 1
}

"${COMPOSE[@]}" down --remove-orphans >/dev/null 2>&1 || true
say "compose up, 3 detectors"
DETECTORS=3 up --scale detector=3
"${COMPOSE[@]}" ps
curl -s "http://127.0.0.1:$PORT/healthz"; echo

code=$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$PORT/v1/history")
say "GET /v1/history without the token: HTTP $code"
[ "$code" = 401 ]

say "a plan over HTTP, with the API token: POST 127.0.0.1:$PORT/v1/plans"
http_plan=$(api "http://127.0.0.1:$PORT/v1/plans" -H 'content-type: application/json' \
    -d "{\"instruction\": \"$INSTRUCTION\", \"scene\": \"$SCENE\"}")
echo "$http_plan" | python3 -c "
import json, sys
r = json.load(sys.stdin)
print('objects:', ', '.join(r['objects']))
for i, step in enumerate(r['plan']['steps'], 1):
    print(f'  {i}. ' + step['text'])" || { echo "$http_plan"; exit 1; }
http_id=$(echo "$http_plan" | python3 -c "import json, sys; print(json.load(sys.stdin)['request_id'])")

say "a plan over Zenoh: tapa plan, in the gateway's container, logged in as tapa, to tapa/plan through the router"
"${COMPOSE[@]}" exec -T -e TAPA_BUS_USER=tapa -e TAPA_BUS_PASSWORD_FILE=/dev/stdin gateway \
    tapa plan "$INSTRUCTION" --scene "$SCENE" <"$SECRETS/tapa"

say "the same without a login: the router refuses it"
if refused=$("${COMPOSE[@]}" exec -T gateway env -u TAPA_BUS_USER -u TAPA_BUS_PASSWORD_FILE \
    TAPA_BUS_CONNECT_TIMEOUT_S=5 tapa plan "$INSTRUCTION" --scene "$SCENE" 2>&1 </dev/null); then
    echo "$refused"; say "a client without a password got a plan"; exit 1
fi
echo "$refused" | tail -n 2

say "compose down, then up: the gateway's volume keeps its SQLite history"
"${COMPOSE[@]}" down
DETECTORS=3 up --scale detector=3
history=$(api "http://127.0.0.1:$PORT/v1/history")
echo "$history" | python3 -c "
import json, sys
h = json.load(sys.stdin)
ids = [row['id'] for row in h]
assert '$http_id' in ids, f'plan $http_id not in the history after down/up: {ids}'
print(f'history after down/up: {len(ids)} plans, the HTTP one ($http_id) among them')"

say "compose down"
"${COMPOSE[@]}" down
say "done"

#!/usr/bin/env bash
# Build the project's images with podman: `images.sh [PART...]`, parts among router sim detector
# explorer planner gateway (default: all six). Images: localhost/tapa-<part>:latest.
#
# No registry image is pulled: the base is made from Debian packages once (mmdebstrap, then
# `podman import`: localhost/tapa-rootfs:bookworm), with a venv on top (localhost/tapa-base:bookworm,
# deploy/podman/base.Containerfile), and the Dockerfiles get it as BASE_IMAGE. Builds use the host's
# network and its CA bundle (mounted read-only) for pip and apt; podman's layer cache makes a rerun
# with unchanged sources take seconds. `make images` installs podman first (`make podman`).
set -euo pipefail
cd "$(dirname "$0")/../.."
export CONTAINERS_CONF="${CONTAINERS_CONF:-$PWD/deploy/podman/containers.conf}"

ROOTFS=localhost/tapa-rootfs:bookworm
BASE=localhost/tapa-base:bookworm
CA=${TAPA_BUILD_CA:-/etc/ssl/certs/ca-certificates.crt}
BUILD=(podman build --network host --volume "$CA:/host-ca.crt:ro" --layers)
# The CPU build of torch for the detector: a folder holding its wheel (as this machine has), else
# whatever TORCH_PIP_ARGS says (a plain `torch` from PyPI is the multi-GB CUDA build).
TORCH_WHEELS=${TAPA_TORCH_WHEELS:-/opt/wheels}
TORCH_PIP_ARGS=${TORCH_PIP_ARGS:-}
if [ -z "$TORCH_PIP_ARGS" ] && compgen -G "$TORCH_WHEELS/torch-*+cpu-*.whl" >/dev/null; then
    BUILD_DETECTOR=(--volume "$TORCH_WHEELS:/torch-wheels:ro" --build-arg "TORCH_PIP_ARGS=--find-links /torch-wheels")
else
    BUILD_DETECTOR=(--build-arg "TORCH_PIP_ARGS=$TORCH_PIP_ARGS")
fi

timed() {  # timed LABEL CMD...: run, then say how long it took
    local label=$1 start=$SECONDS
    shift
    "$@"
    echo "images.sh: $label in $((SECONDS - start)) s" >&2
}

if ! podman image exists "$ROOTFS"; then
    # Docs, man pages and translations left out (about 45 MB); copyright files kept.
    timed "$ROOTFS (mmdebstrap)" bash -c "mmdebstrap --quiet --variant=apt --include=python3,python3-venv,ca-certificates \
        --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
        --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/info/*' \
        --dpkgopt='path-exclude=/usr/share/locale/*' \
        bookworm - | podman import --quiet - $ROOTFS >/dev/null"
fi
timed "$BASE" "${BUILD[@]}" --quiet --tag "$BASE" --file deploy/podman/base.Containerfile deploy/podman >/dev/null

declare -A DOCKERFILE=(
    [router]=shared/Dockerfile [sim]=services/sim/Dockerfile [detector]=services/detector/Dockerfile
    [explorer]=services/explorer/Dockerfile [planner]=services/planner/Dockerfile
    [gateway]=services/gateway/Dockerfile
)
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(router sim detector explorer planner gateway)
for part in "${parts[@]}"; do
    [ -n "${DOCKERFILE[$part]:-}" ] || { echo "images.sh: no such part: $part" >&2; exit 2; }
    extra=()
    [ "$part" = detector ] && extra=("${BUILD_DETECTOR[@]}")
    log=$(mktemp)
    start=$SECONDS
    if ! "${BUILD[@]}" "${extra[@]}" --build-arg "BASE_IMAGE=$BASE" --tag "localhost/tapa-$part:latest" \
        --file "${DOCKERFILE[$part]}" . >"$log" 2>&1; then
        tail -n 40 "$log" >&2
        echo "images.sh: building localhost/tapa-$part failed (log: $log)" >&2
        exit 1
    fi
    echo "images.sh: localhost/tapa-$part in $((SECONDS - start)) s" >&2
    rm -f "$log"
done
podman images --filter reference='localhost/tapa-*' --format '{{.Repository}}:{{.Tag}} {{.Size}}' >&2

# The TaPA stack in containers: `docker compose up` (scale detectors and planners with
# `docker compose up --scale detector=4 --scale planner=2`: each replica serves its own key, by
# its container's hostname, and callers pick the least loaded). Services find the router by name.
#
# Access control is on, as with `tapa up`: the router requires a login and applies the ACL that
# tapa_shared.acl generates; each service gets only its own password, as a file (Compose secrets,
# read through TAPA_BUS_PASSWORD_FILE), and the gateway the HTTP API token. Make them first, and
# again to rotate them (then `docker compose up --force-recreate`):
#
#   .venv/bin/python deploy/compose/make_secrets.py      # writes .tapa/compose-secrets/, owner-only
#
# It also writes `.env` (TAPA_COMPOSE_SECRETS=<that folder>): without it, every compose command stops
# at once with "run deploy/compose/make_secrets.py first". There is no insecure variant.
x-bus-env: &bus-env
  TAPA_BUS_CONNECT: tcp/router:7447
  TAPA_BUS_CONNECT_TIMEOUT_S: "120"

x-bus: &bus
  depends_on:
    - router
  restart: unless-stopped

services:
  router:
    build:
      context: .
      dockerfile: shared/Dockerfile
    command: ["tapa-router", "--listen", "tcp/0.0.0.0:7447",
              "--acl", "/run/secrets/router-acl", "--credentials", "/run/secrets/router-logins"]
    secrets: [router-acl, router-logins]
    restart: unless-stopped

  sim:
    <<: *bus
    build:
      context: .
      dockerfile: services/sim/Dockerfile
    environment:
      <<: *bus-env
      TAPA_BUS_USER: sim
      TAPA_BUS_PASSWORD_FILE: /run/secrets/sim-password
    secrets: [sim-password]

  detector:
    <<: *bus
    build:
      context: .
      dockerfile: services/detector/Dockerfile
    environment:
      <<: *bus-env
      TAPA_BUS_USER: detector
      TAPA_BUS_PASSWORD_FILE: /run/secrets/detector-password
    secrets: [detector-password]
    deploy:
      replicas: 3

  explorer:
    <<: *bus
    build:
      context: .
      dockerfile: services/explorer/Dockerfile
    environment:
      <<: *bus-env
      TAPA_BUS_USER: explorer
      TAPA_BUS_PASSWORD_FILE: /run/secrets/explorer-password
    secrets: [explorer-password]

  planner:
    <<: *bus
    build:
      context: .
      dockerfile: services/planner/Dockerfile
    environment:
      <<: *bus-env
      TAPA_BUS_USER: planner
      TAPA_BUS_PASSWORD_FILE: /run/secrets/planner-password
    secrets: [planner-password]
    deploy:
      replicas: 1  # one llama.cpp thread each: about one replica per core

  gateway:
    <<: *bus
    build:
      context: .
      dockerfile: services/gateway/Dockerfile
    environment:
      <<: *bus-env
      TAPA_BUS_USER: gateway
      TAPA_BUS_PASSWORD_FILE: /run/secrets/gateway-password
      # Every /v1 route then needs "Authorization: Bearer <token>" (the web page asks for it).
      TAPA_GATEWAY_API_TOKEN_FILE: /run/secrets/api-token
      TAPA_GATEWAY_HTTP_HOST: 0.0.0.0
      TAPA_GATEWAY_DB_PATH: /data/gateway.sqlite3
    secrets: [gateway-password, api-token]
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - gateway-data:/data

# Files written by deploy/compose/make_secrets.py (tapa_shared.acl.Credentials.deployment), in the
# folder its .env names. Compose bind-mounts them read-only at /run/secrets/<name>, with the host
# file's owner and mode (600): the images run as root, which reads them.
secrets:
  router-acl:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/acl.json5
  router-logins:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/router-credentials.txt
  sim-password:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/sim
  detector-password:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/detector
  explorer-password:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/explorer
  planner-password:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/planner
  gateway-password:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/gateway
  api-token:
    file: ${TAPA_COMPOSE_SECRETS:?run deploy/compose/make_secrets.py first}/api-token

volumes:
  gateway-data:

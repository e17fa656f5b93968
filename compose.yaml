# The TaPA stack in containers: `docker compose up` (scale detectors and planners with
# `docker compose up --scale detector=4 --scale planner=2`: each replica serves its own key, by
# its container's hostname, and callers pick the least loaded). Services find the router by name.
x-bus: &bus
  environment:
    TAPA_BUS_CONNECT: tcp/router:7447
    TAPA_BUS_CONNECT_TIMEOUT_S: "120"
  depends_on:
    - router
  restart: unless-stopped

services:
  router:
    build:
      context: .
      dockerfile: shared/Dockerfile
    command: ["tapa-router", "--listen", "tcp/0.0.0.0:7447"]
    restart: unless-stopped

  sim:
    <<: *bus
    build:
      context: .
      dockerfile: services/sim/Dockerfile

  detector:
    <<: *bus
    build:
      context: .
      dockerfile: services/detector/Dockerfile
    deploy:
      replicas: 3

  explorer:
    <<: *bus
    build:
      context: .
      dockerfile: services/explorer/Dockerfile

  planner:
    <<: *bus
    build:
      context: .
      dockerfile: services/planner/Dockerfile
    deploy:
      replicas: 1  # one llama.cpp thread each: about one replica per core

  gateway:
    <<: *bus
    build:
      context: .
      dockerfile: services/gateway/Dockerfile
    environment:
      TAPA_BUS_CONNECT: tcp/router:7447
      TAPA_BUS_CONNECT_TIMEOUT_S: "120"
      TAPA_GATEWAY_HTTP_HOST: 0.0.0.0
      TAPA_GATEWAY_DB_PATH: /data/gateway.sqlite3
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - gateway-data:/data

volumes:
  gateway-data:

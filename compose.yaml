# The TaPA stack in containers: `docker compose up` (scale detectors with
# `docker compose up --scale detector=4`). Services find the router by its name.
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

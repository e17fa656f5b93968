ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
WORKDIR /app
# Shared with every image (see shared/Dockerfile): the pins and tapa-shared's dependencies.
COPY constraints.txt /app/constraints.txt
COPY shared/pyproject.toml /app/shared/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt /app/shared
# This service's third-party dependencies, from its pyproject.toml alone (cached until it changes).
COPY services/gateway/pyproject.toml /app/services/gateway/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt /app/shared /app/services/gateway
# The sources last.
COPY shared /app/shared
COPY services/gateway /app/services/gateway
RUN pip install --no-cache-dir --no-deps --force-reinstall /app/shared /app/services/gateway
ENV TAPA_BUS_CONNECT=tcp/router:7447 \
    TAPA_GATEWAY_HTTP_HOST=0.0.0.0 \
    TAPA_GATEWAY_DB_PATH=/data/gateway.sqlite3
VOLUME /data
EXPOSE 8080
CMD ["tapa-gateway", "serve"]

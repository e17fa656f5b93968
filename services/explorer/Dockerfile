ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
WORKDIR /app
# Shared with every image (see shared/Dockerfile): the pins and tapa-shared's dependencies.
COPY constraints.txt /app/constraints.txt
COPY shared/pyproject.toml /app/shared/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt /app/shared
# This service's third-party dependencies, from its pyproject.toml alone (cached until it changes).
# procthor is only a data package here (its receptacle statistics, for searches); no dependencies needed.
COPY services/explorer/pyproject.toml /app/services/explorer/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt --no-deps procthor \
 && pip install --no-cache-dir -c constraints.txt /app/shared /app/services/explorer
# The sources last.
COPY shared /app/shared
COPY services/explorer /app/services/explorer
RUN pip install --no-cache-dir --no-deps --force-reinstall /app/shared /app/services/explorer
ENV TAPA_BUS_CONNECT=tcp/router:7447
CMD ["tapa-explorer", "serve"]

# The Zenoh router (tapa-router): the only piece every other container connects to.
# BASE_IMAGE: any Debian-like image with Python 3.11 and pip on PATH (`make images` builds one
# from Debian packages where no registry image can be pulled).
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
WORKDIR /app
# The first layers are the same in all six Dockerfiles, so they are built once and shared: the pins,
# then tapa-shared's third-party dependencies, installed from its pyproject.toml alone.
COPY constraints.txt /app/constraints.txt
COPY shared/pyproject.toml /app/shared/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt /app/shared
# The package's source last: an edit rebuilds this layer only.
COPY shared /app/shared
RUN pip install --no-cache-dir --no-deps --force-reinstall /app/shared
EXPOSE 7447
# Inside the compose network the router must listen on all interfaces; nothing publishes its port.
CMD ["tapa-router", "--listen", "tcp/0.0.0.0:7447"]

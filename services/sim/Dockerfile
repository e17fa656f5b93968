ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
WORKDIR /app
# Shared with every image (see shared/Dockerfile): the pins and tapa-shared's dependencies.
COPY constraints.txt /app/constraints.txt
COPY shared/pyproject.toml /app/shared/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt /app/shared
# This service's third-party dependencies, from its pyproject.toml alone (cached until it changes).
# procthor is only a data package here (its metadata JSON); its own dependencies are not needed.
# pybullet's wheel carries 140 MB of example robots and scenes (pybullet_data) that the renderer never
# loads: removed in the same layer, so the image never holds them.
COPY services/sim/pyproject.toml /app/services/sim/pyproject.toml
RUN pip install --no-cache-dir -c constraints.txt --no-deps procthor \
 && pip install --no-cache-dir -c constraints.txt /app/shared /app/services/sim \
 && python -c "import shutil, sysconfig; shutil.rmtree(sysconfig.get_paths()['purelib'] + '/pybullet_data')"
# The sources last.
COPY shared /app/shared
COPY services/sim /app/services/sim
RUN pip install --no-cache-dir --no-deps --force-reinstall /app/shared /app/services/sim \
 && tapa-sim scenes > /dev/null
ENV TAPA_BUS_CONNECT=tcp/router:7447
CMD ["tapa-sim", "serve"]

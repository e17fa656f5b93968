FROM python:3.11-slim
WORKDIR /app
COPY constraints.txt /app/constraints.txt
COPY shared /app/shared
COPY services/explorer /app/services/explorer
RUN pip install --no-cache-dir -c constraints.txt /app/shared /app/services/explorer
ENV TAPA_BUS_CONNECT=tcp/router:7447
CMD ["tapa-explorer", "serve"]

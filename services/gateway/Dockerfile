FROM python:3.11-slim
WORKDIR /app
COPY constraints.txt /app/constraints.txt
COPY shared /app/shared
COPY services/gateway /app/services/gateway
RUN pip install --no-cache-dir -c constraints.txt /app/shared /app/services/gateway
ENV TAPA_BUS_CONNECT=tcp/router:7447 \
    TAPA_GATEWAY_HTTP_HOST=0.0.0.0 \
    TAPA_GATEWAY_DB_PATH=/data/gateway.sqlite3
VOLUME /data
EXPOSE 8080
CMD ["tapa-gateway", "serve"]

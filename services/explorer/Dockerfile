FROM python:3.11-slim
WORKDIR /app
COPY constraints.txt /app/constraints.txt
COPY shared /app/shared
COPY services/explorer /app/services/explorer
# procthor is only a data package here (its receptacle statistics, for searches); no dependencies needed.
RUN pip install --no-cache-dir -c constraints.txt --no-deps procthor \
 && pip install --no-cache-dir -c constraints.txt /app/shared /app/services/explorer
ENV TAPA_BUS_CONNECT=tcp/router:7447
CMD ["tapa-explorer", "serve"]

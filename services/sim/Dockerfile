FROM python:3.11-slim
WORKDIR /app
COPY constraints.txt /app/constraints.txt
COPY shared /app/shared
COPY services/sim /app/services/sim
# procthor is only a data package here (its metadata JSON); its own dependencies are not needed.
RUN pip install --no-cache-dir -c constraints.txt --no-deps procthor \
 && pip install --no-cache-dir -c constraints.txt /app/shared /app/services/sim \
 && tapa-sim scenes > /dev/null
ENV TAPA_BUS_CONNECT=tcp/router:7447
CMD ["tapa-sim", "serve"]

# The Zenoh router (tapa-router): the only piece every other container connects to.
FROM python:3.11-slim
WORKDIR /app
COPY constraints.txt /app/constraints.txt
COPY shared /app/shared
RUN pip install --no-cache-dir -c constraints.txt /app/shared
EXPOSE 7447
# Inside the compose network the router must listen on all interfaces; nothing publishes its port.
CMD ["tapa-router", "--listen", "tcp/0.0.0.0:7447"]

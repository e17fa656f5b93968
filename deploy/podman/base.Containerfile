# The local stand-in for python:3.11-slim where no registry image can be pulled: Debian bookworm's
# python3 (3.11) from a rootfs that mmdebstrap made from Debian packages (deploy/podman/images.sh),
# and a venv on PATH, since Debian's python has no global pip.
ARG ROOTFS=localhost/tapa-rootfs:bookworm
FROM ${ROOTFS}
RUN python3 -m venv /opt/venv
# PIP_CERT: images.sh mounts the host's CA bundle there, read-only, for every build (pip reaches the
# package index through the host's network); nothing of it stays in an image.
ENV PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 \
    PIP_CERT=/host-ca.crt \
    PIP_DISABLE_PIP_VERSION_CHECK=1
CMD ["python3"]

"""The images, run: router, sim and one detector as real podman containers on their own network.

The images are the project's Dockerfiles built by ``make test-images`` (podman installed from Debian
when missing, the base image made from Debian packages; podman's layer cache makes a rebuild with
unchanged sources take seconds), the same images ``make compose-demo`` runs. The services find the
router by its name on the container network, as in compose.yaml; this test reaches the router
through a port published on the host's loopback, as any Zenoh client would. Access control is on,
as compose.yaml has it: the router gets its logins and ACL, and each service only its own password,
as files bind-mounted read-only at /run/secrets/ (what Compose does with file secrets).
"""

from __future__ import annotations

import os
import subprocess
import uuid

import pytest

from tapa_shared import bus, keys
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig
from tapa_shared.errors import TapaError
from tapa_shared.schemas import (
    DetectReply,
    DetectRequest,
    FrameReply,
    FrameRequest,
    ReachableReply,
    ReachableRequest,
    VocabularyReply,
    VocabularyRequest,
)
from tapatest import ROOT, free_port, wait_alive

SCENE = "FloorPlan21"
PARTS = ("router", "sim", "detector")
ENV = {**os.environ, "CONTAINERS_CONF": os.environ.get("CONTAINERS_CONF", str(ROOT / "deploy/podman/containers.conf"))}

pytestmark = pytest.mark.timeout(1800)  # a first build on a machine with nothing cached: a few minutes


def podman(*args: str, check: bool = True, timeout: float = 120) -> str:
    out = subprocess.run(["podman", *args], env=ENV, capture_output=True, text=True, timeout=timeout)
    if check and out.returncode != 0:
        raise AssertionError(f"podman {' '.join(args)}: exit {out.returncode}\n{out.stderr[-2000:]}")
    return out.stdout.strip()


@pytest.fixture(scope="module")
def images() -> None:
    """The three images, built (or found in podman's cache) by the Makefile's own target."""
    build = subprocess.run(
        ["make", "-s", "-C", str(ROOT), "test-images"], env=ENV, capture_output=True, text=True, timeout=1700
    )
    assert build.returncode == 0, build.stdout[-2000:] + build.stderr[-4000:]


def _secret(path, name: str) -> list[str]:
    return ["-v", f"{path}:/run/secrets/{name}:ro"]


@pytest.fixture
def stack(images, tmp_path):
    """router + sim + detector on a network of their own, logged in; removed, with the network, afterwards."""
    tag = uuid.uuid4().hex[:8]
    network, port = f"tapa-test-{tag}", free_port()
    names = {part: f"tapa-test-{tag}-{part}" for part in PARTS}
    creds = Credentials.deployment(tmp_path / "secrets", "tcp/router:7447")  # deploy/compose/make_secrets.py's
    podman("network", "create", network)
    try:
        podman("run", "-d", "--name", names["router"], "--network", network, "--network-alias", "router",
               "-p", f"127.0.0.1:{port}:7447", *_secret(creds.acl_file, "router-acl"),
               *_secret(creds.router_file, "router-logins"), "localhost/tapa-router:latest", "tapa-router",
               "--listen", "tcp/0.0.0.0:7447", "--acl", "/run/secrets/router-acl",
               "--credentials", "/run/secrets/router-logins")  # fmt: skip
        for part in ("sim", "detector"):
            podman("run", "-d", "--name", names[part], "--network", network, "-e", "TAPA_BUS_CONNECT_TIMEOUT_S=120",
                   "-e", f"TAPA_BUS_USER={part}", "-e", f"TAPA_BUS_PASSWORD_FILE=/run/secrets/{part}-password",
                   *_secret(creds.folder / part, f"{part}-password"), f"localhost/tapa-{part}:latest")  # fmt: skip
        yield f"tcp/127.0.0.1:{port}", names, creds, network
    finally:
        for name in names.values():
            podman("rm", "-f", "-t", "2", name, check=False)
        podman("network", "rm", "-f", network, check=False)


def _logs(names: dict[str, str]) -> str:
    return "\n".join(f"--- {n}\n{podman('logs', '--tail', '20', n, check=False)}" for n in names.values())


# A container on the stack's network with no password, as a service without its secret would be.
ANONYMOUS = """
from tapa_shared import bus
from tapa_shared.config import BusConfig
from tapa_shared.errors import TapaError
try:
    bus.open_session(BusConfig(connect=["tcp/router:7447"], connect_timeout_s=3), "anonymous").close()
except TapaError as exc:
    raise SystemExit(f"refused: {exc}")
"""


def test_containers_log_in_find_the_router_by_name_and_a_frame_is_detected(stack):
    endpoint, names, creds, network = stack
    # The test logs in as the explorer, which calls the sim and the detector.
    login = BusConfig(connect=[endpoint], connect_timeout_s=60, user="explorer", password=creds.password("explorer"))
    session = bus.open_session(login, "test-client")
    try:
        try:
            sims = wait_alive(session, "sim", timeout=120)
            detectors = wait_alive(session, "detector", timeout=120)
        except TimeoutError as e:
            raise AssertionError(f"{e}\n{_logs(names)}") from e
        # Each replica's instance id is its container's hostname and pid: one key per replica.
        hostname = podman("inspect", "--format", "{{.Config.Hostname}}", names["detector"])
        assert [d.split("-")[0] for d in detectors] == [hostname]
        assert len(sims) == 1

        reach = bus.request(session, keys.SIM_REACHABLE.key(scene=SCENE), ReachableRequest(), ReachableReply, 60)
        vocabulary = bus.request(session, keys.SIM_VOCABULARY.key(), VocabularyRequest(), VocabularyReply, 30)
        frame = bus.request(
            session,
            keys.SIM_FRAME.key(scene=SCENE),
            FrameRequest(pose=reach.start, include=["rgb", "mask"]),
            FrameReply,
            60,
        )
        assert frame.rgb is not None and frame.mask is not None and frame.instances
        request = DetectRequest(
            frame_id="container-0",
            image=frame.rgb,
            vocabulary=vocabulary.rooms[reach.room],
            mask=frame.mask,
            instances=frame.instances,
            room=reach.room,
        )
        reply = bus.request(session, keys.DETECTOR_DETECT.key(replica=detectors[0]), request, DetectReply, 60)
        assert (reply.frame_id, reply.replica) == ("container-0", detectors[0])
        assert reply.detections, "the sim's frame of a kitchen shows objects the detector names"
    finally:
        session.close()
    # Without a password the router lets nobody in: from the host, or a container on its network.
    with pytest.raises(TapaError):
        bus.open_session(BusConfig(connect=[endpoint], connect_timeout_s=3), "anonymous").close()
    out = subprocess.run(
        ["podman", "run", "--rm", "--network", network, "localhost/tapa-router:latest", "python", "-c", ANONYMOUS],
        env=ENV, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 1 and "refused:" in out.stderr, out.stdout + out.stderr

"""A replica of a test-only replicated endpoint, run as its own process (importable as ``echoreplica``).

``python echoreplica.py ENDPOINT ID [QUEUE]`` serves ``test/echo/<ID>/work``: it streams one
Progress naming itself, then answers with its id as the plan's model, after 0.3 s. An
instruction ``hang`` makes the replica named ``doomed`` hang, so a test can kill it mid-request.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path
from typing import Any

from tapa_shared import bus
from tapa_shared.client import Client
from tapa_shared.config import BusConfig
from tapa_shared.endpoint import Component, Endpoint, Retry
from tapa_shared.schemas import PlanReply, PlanRequest, Progress
from tapatest import bus_env

WORK = Endpoint(
    "echo.work", "test/echo/{replica}/work", PlanRequest, PlanReply, "echo", "echoes its replica id",
    streaming=True, timeout_s=20.0, retry=Retry(attempts=4, backoff_s=0.05),
)  # fmt: skip
TESTER = Component("tester", "the tests' own caller", calls=(WORK,))


def start(processes, router_endpoint: str, instance: str, *args: str) -> None:
    """Run a replica as a child process of ``processes`` (a ``tapatest.Processes``)."""
    command = [sys.executable, str(Path(__file__)), router_endpoint, instance, *args]
    processes.start(instance, command, bus_env(router_endpoint))


def ask(client: Client, text: str = "hi", **kwargs: Any) -> PlanReply:
    return client.call(WORK, PlanRequest(instruction=text, objects=["Mug"]), **kwargs)


def main(endpoint: str, instance: str, queue_size: int = 64) -> None:
    service = bus.Service("echo", BusConfig(connect=[endpoint], connect_timeout_s=10), instance)
    forever = threading.Event()

    def work(request: PlanRequest, emit) -> PlanReply:
        emit(Progress(stage="step", message=instance))
        if request.instruction == "hang" and instance == "doomed":
            forever.wait()
        forever.wait(0.3)
        return PlanReply(instruction=request.instruction, objects=[], steps=[], raw="", model=instance, seed=0,
                         grammar=True)  # fmt: skip

    service.serve(WORK, work, workers=1, queue_size=queue_size)
    service.run()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *(int(a) for a in sys.argv[3:]))

"""Another process holds SQLite's write lock past the busy timeout: the job still gets its final (failed)
event, new requests are refused with a sentence, and the worker goes on with the next job."""

from __future__ import annotations

import os
import signal
import sqlite3
import threading

import httpx
import pytest

from tapa_gateway.config import GatewayConfig
from tapa_gateway.jobs import JobManager
from tapa_gateway.store import Store
from tapa_shared.client import Client
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import ErrorReply, GatewayPlanRequest
from tapatest import wait_until

REQUEST = GatewayPlanRequest(instruction="Turn on the TV", objects=["Television"])
LIVING = ["Television", "RemoteControl", "Sofa", "FloorLamp", "CoffeeTable"]


@pytest.fixture
def jobs(session, tmp_path):
    store = Store(tmp_path / "gw.sqlite3")
    client = Client(session, "gateway")
    manager = JobManager(client, store, GatewayConfig(workers=1, explore_timeout_s=5, plan_timeout_s=5))
    yield manager
    manager.close()
    client.close()
    store.close()


def test_a_locked_database_fails_the_job_and_the_worker_goes_on(jobs, tmp_path):
    # Another process's writer. It waits for the worker's own short writes (a timeout of 0 made taking the
    # lock fail when the job's "running" update was in progress: seen in a clean-clone make test).
    other = sqlite3.connect(tmp_path / "gw.sqlite3", timeout=10, isolation_level=None)
    job = jobs.submit(REQUEST)  # recorded as accepted before the lock is taken
    other.execute("BEGIN IMMEDIATE")  # held past the store's busy timeout
    with pytest.raises(TapaError) as info:
        job.outcome(timeout=60)
    assert info.value.code == ErrorCode.UNAVAILABLE, "the job must end with an answer, not hang"
    assert job.done and isinstance(job.events[-1], ErrorReply), "its last event is the failure"
    with pytest.raises(TapaError) as refused:
        jobs.submit(REQUEST)  # a new request cannot be recorded: refused with a sentence, not a crash
    assert refused.value.code == ErrorCode.UNAVAILABLE and "database" in refused.value.message
    other.execute("ROLLBACK")
    other.close()
    # The worker survived: the next job runs to its end (no planner here, so: unavailable, naming it).
    with pytest.raises(TapaError) as after:
        jobs.submit(REQUEST).outcome(timeout=60)
    assert after.value.code == ErrorCode.UNAVAILABLE and "planner" in after.value.message
    assert jobs.store.get(job.id)["status"] in ("accepted", "running", "failed")


def test_the_real_gateway_under_a_locked_database_ends_the_stream_and_goes_on(fault_stack, fault_http):
    """Another process holds SQLite's write lock while a plan runs: the stream's last event is the
    failure (``unavailable``), new requests are refused with a sentence, and after the lock the next plan works."""
    planner = fault_stack.procs.procs["planner"].pid
    os.killpg(planner, signal.SIGSTOP)  # the job waits on the planner while the lock is taken
    body = {"instruction": "Turn on the TV", "objects": LIVING, "options": {"max_tokens": 24}}
    events: list[str] = []
    other = sqlite3.connect(fault_stack.db_path, timeout=30, isolation_level=None)

    def stream() -> None:
        with httpx.Client(base_url=fault_stack.url, timeout=600) as c:
            with c.stream("POST", "/v1/plans", json=body, params={"stream": "true"}) as r:
                events.extend(line.split(":", 1)[1].strip() for line in r.iter_lines() if line.startswith("event:"))

    reader = threading.Thread(target=stream)
    try:
        reader.start()
        assert wait_until(lambda: _running(fault_http), 60)
        other.execute("BEGIN IMMEDIATE")  # held past the store's busy timeout
        os.killpg(planner, signal.SIGCONT)
        reader.join(120)
        refused = fault_http.post("/v1/plans", json=body)
        assert refused.status_code == 503 and "database" in refused.json()["message"]
    finally:
        os.killpg(planner, signal.SIGCONT)
        if other.in_transaction:
            other.execute("ROLLBACK")
        other.close()
    assert events and events[-1] == "ErrorReply", events
    after = fault_http.post("/v1/plans", json=body)
    assert after.status_code == 200 and after.json()["plan"]["steps"], after.text


def _running(http: httpx.Client) -> bool:
    return any(row["status"] == "running" for row in http.get("/v1/history", params={"limit": 5}).json())

"""The job lifecycle against a real SQLite file: a database that fails never costs a job its answer."""

from __future__ import annotations

import sqlite3

import pytest

from tapa_gateway.config import GatewayConfig
from tapa_gateway.jobs import JobManager
from tapa_gateway.store import Store
from tapa_shared.client import Client
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import GatewayPlanRequest

REQUEST = GatewayPlanRequest(instruction="Turn on the TV", objects=["Television"])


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
    other = sqlite3.connect(tmp_path / "gw.sqlite3", timeout=0, isolation_level=None)  # another process's writer
    job = jobs.submit(REQUEST)  # recorded as accepted before the lock is taken
    other.execute("BEGIN IMMEDIATE")  # held past the store's busy timeout
    with pytest.raises(TapaError) as info:
        job.outcome(timeout=60)
    assert info.value.code == ErrorCode.UNAVAILABLE, "the job must end with an answer, not hang"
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

"""Another process holds the gateway's SQLite file write-locked (issue #26): what happens to a request after
it was accepted is written behind, reads answer with it meanwhile, and every row reaches its end once the
file is writable again. The lock is a second real process (``WriteLock``); new requests are refused with a
sentence while it holds."""

from __future__ import annotations

import logging
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import closing
from pathlib import Path
from typing import Any

import httpx
import pytest

from tapa_gateway.store import OPEN_STATUSES, Store
from tapa_shared.errors import ErrorCode, TapaError
from tapatest import http_healthy, wait_until

LIVING = ["Television", "RemoteControl", "Sofa", "FloorLamp", "CoffeeTable"]
QUICK = {"max_tokens": 24}
# Holds the write lock of the file in argv[1] from "locked" on stdout until a line comes on stdin.
LOCKER = """
import sqlite3, sys
db = sqlite3.connect(sys.argv[1], timeout=30, isolation_level=None)
db.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
sys.stdin.readline()
db.execute("ROLLBACK")
"""


class WriteLock:
    """A second process holding ``path``'s write lock (``BEGIN EXCLUSIVE``) from ``with`` until ``release``."""

    def __init__(self, path: Path):
        self.path = path
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> WriteLock:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", LOCKER, str(self.path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        said = self.proc.stdout.readline().strip()  # the child's busy timeout bounds this wait
        assert said == "locked", f"the locking process did not get the lock (exit {self.proc.wait()})"
        return self

    def release(self) -> None:
        if self.proc.poll() is None:
            self.proc.communicate("\n", timeout=30)
        assert self.proc.returncode == 0, "the locking process failed to let go"

    def __exit__(self, *exc: object) -> None:
        try:
            self.release()
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()


def _on_file(path: Path, request_id: str) -> dict[str, Any]:
    """The row as the file has it, read by a connection of the test's own."""
    with closing(sqlite3.connect(path)) as db:
        db.row_factory = sqlite3.Row
        return dict(db.execute("SELECT * FROM plan_requests WHERE id=?", (request_id,)).fetchone())


def _ended_on_file(path: Path, expected: dict[str, str]) -> bool:
    return all(_on_file(path, request_id)["status"] == status for request_id, status in expected.items())


@pytest.fixture
def store(tmp_path) -> Iterator[Store]:
    s = Store(tmp_path / "gw.sqlite3")
    yield s
    s.close()


def test_changes_under_a_lock_are_read_at_once_and_written_in_order_after_it(store, caplog):
    for request_id in ("a", "b"):
        store.accept(request_id, "Turn on the TV", None, {"instruction": "Turn on the TV"})
    plan = {"request_id": "a", "plan": {"steps": ["Step 1. Turn on Television"]}}
    with WriteLock(store.path) as lock:
        assert store.update("a", status="running")
        assert store.update("a", objects=LIVING)
        assert store.update("a", status="done", plan=plan, model="m", seed=7)
        assert store.update("b", status="running")
        assert store.update("b", status="failed", error_code="unavailable", error_message="no planner")
        # An ended request keeps its end, in memory as on file: an older state never comes back.
        assert not store.update("a", status="running") and not store.update("b", status="cancelled")
        assert not store.update("nope", status="running"), "no such request"
        answered = store.get("a")
        assert answered["status"] == "done" and answered["plan"] == plan and answered["objects"] == LIVING
        assert store.get("b")["error_message"] == "no planner"
        assert [row["status"] for row in store.history()] == ["failed", "done"]
        # Released only once a write has failed, so what follows is the writer trying again.
        assert wait_until(lambda: "pending, retrying" in caplog.text, 30), "the writer says it waits for the file"
        assert _on_file(store.path, "a")["status"] == "accepted", "the file is locked: nothing was written yet"
        lock.release()
        assert wait_until(lambda: _ended_on_file(store.path, {"a": "done", "b": "failed"}), 30)
    on_file = _on_file(store.path, "a")
    assert on_file["plan"] and on_file["objects"] and on_file["seed"] == 7
    assert store.get("a") == answered, "what was read before the write is what the file has"
    assert _on_file(store.path, "b")["error_code"] == "unavailable"


def test_a_change_that_comes_while_an_older_one_is_written_is_written_after_it(store):
    """The writer drops a change once the file has it: not a newer one that came meanwhile. SQLite's trace
    callback runs on the writer's thread as its UPDATE starts, so "meanwhile" is certain, not a race."""
    store.accept("a", "Turn on the TV", None, {})
    newer: list[bool] = []

    def meanwhile(sql: str) -> None:
        if sql.startswith("UPDATE") and not newer:
            newer.append(store.update("a", status="done", plan={"steps": []}))

    store._writer_db.set_trace_callback(meanwhile)
    assert store.update("a", status="running")
    assert wait_until(lambda: newer == [True] and _ended_on_file(store.path, {"a": "done"}), 30), (
        newer,
        _on_file(store.path, "a")["status"],
    )
    assert store.get("a")["status"] == "done" and not store.update("a", status="running")


def test_past_max_pending_new_requests_are_refused_and_no_end_is_dropped(tmp_path, caplog):
    store = Store(tmp_path / "gw.sqlite3", max_pending=2)
    try:
        for request_id in ("a", "b", "c"):
            store.accept(request_id, "Turn on the TV", None, {})
        with WriteLock(store.path) as lock:
            assert store.update("a", status="running") and store.update("b", status="running")
            for _ in range(2):
                with pytest.raises(TapaError) as refused:
                    store.accept("d", "Turn on the TV", None, {})
                assert refused.value.code == ErrorCode.UNAVAILABLE and "2 requests" in refused.value.message
            assert store.update("c", status="done"), "a request already accepted still ends"
            assert store.update("a", status="cancelled", error_code="cancelled", error_message="by a test")
            lock.release()
            assert wait_until(lambda: _ended_on_file(store.path, {"a": "cancelled", "b": "running", "c": "done"}), 30)
        store.accept("d", "Turn on the TV", None, {})  # taken again once the changes are written
        loud = [r for r in caplog.records if r.levelno == logging.ERROR and "refusing new requests" in r.message]
        assert len(loud) == 1, "said once when the bound is reached, not once per refusal"
    finally:
        store.close()


def test_closing_writes_what_waits_once_the_lock_goes(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="tapa.gateway")
    store = Store(tmp_path / "gw.sqlite3")
    store.accept("a", "Turn on the TV", None, {})
    with WriteLock(store.path) as lock:
        store.update("a", status="done", plan={"steps": []})
        closing = threading.Thread(target=store.close, kwargs={"flush_s": 60})
        closing.start()
        try:
            assert wait_until(lambda: "before closing" in caplog.text, 30), "close says what it waits for"
            assert closing.is_alive()
            lock.release()
        finally:
            closing.join(60)
    assert not closing.is_alive() and _on_file(store.path, "a")["status"] == "done"
    assert "could not be written" not in caplog.text


def test_closing_under_a_lock_logs_what_it_could_not_write_and_the_next_start_marks_it_interrupted(tmp_path, caplog):
    store = Store(tmp_path / "gw.sqlite3")
    store.accept("a", "Turn on the TV", None, {})
    with WriteLock(store.path):
        store.update("a", status="failed", error_code="timeout", error_message="too slow")
        store.close(flush_s=0.2)
    (lost,) = [r for r in caplog.records if "could not be written" in r.message]
    assert lost.levelno == logging.ERROR and "request a" in lost.message and "status=failed" in lost.message
    again = Store(store.path)
    try:
        assert again.mark_interrupted() == 1
        assert again.get("a")["status"] == "interrupted"
    finally:
        again.close()


def test_the_real_gateway_answers_through_a_lock_and_every_row_ends_after_it(fault_stack, fault_http):
    """Six plan requests in flight (four planning, two queued) when another process write-locks the file:
    the callers get their answers (four plans, an unknown scene, a cancel), the gateway reads back what
    it answered, new requests are refused; after the lock every row on file says what its caller was told."""
    planner = fault_stack.procs.procs["planner"].pid
    log_before = fault_stack.procs.log("gateway")
    started = time.time()  # only to tell this test's rows from earlier ones in the shared stack's history
    planned = [
        {"instruction": text, "objects": LIVING, "options": QUICK}
        for text in ("Turn on the TV", "Turn on the lamp", "Sit on the sofa", "Watch TV")
    ]
    unknown = {"instruction": "Make coffee", "scene": "FloorPlan9999"}
    to_cancel = {"instruction": "Put the remote on the sofa", "objects": LIVING, "options": QUICK}
    bodies = [*planned, unknown, to_cancel]

    def rows() -> dict[str, dict[str, Any]]:
        history = fault_http.get("/v1/history", params={"limit": 50}).json()
        return {row["instruction"]: row for row in history if row["created_at"] >= started}

    def statuses() -> list[str]:
        mine = rows()
        return [mine[b["instruction"]]["status"] if b["instruction"] in mine else "-" for b in bodies]

    def post(body: dict[str, Any]) -> httpx.Response:
        return httpx.post(f"{fault_stack.url}/v1/plans", json=body, timeout=300)

    pool = ThreadPoolExecutor(max_workers=len(bodies))
    os.killpg(planner, signal.SIGSTOP)  # the gateway's four workers wait on it; the other two requests queue
    try:
        answers = [pool.submit(post, body) for body in planned]
        assert wait_until(lambda: statuses()[:4] == ["running"] * 4, 60), statuses()
        answers += [pool.submit(post, body) for body in (unknown, to_cancel)]
        assert wait_until(lambda: statuses() == ["running"] * 4 + ["accepted"] * 2, 60), statuses()
        ids = [rows()[b["instruction"]]["id"] for b in bodies]
        with WriteLock(fault_stack.db_path) as lock:
            cancelled = fault_http.delete(f"/v1/plans/{ids[5]}")
            assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled", cancelled.text
            os.killpg(planner, signal.SIGCONT)
            replies = [a.result(timeout=300) for a in answers]
            for reply in replies[:4]:
                assert reply.status_code == 200 and reply.json()["plan"]["steps"], reply.text
            assert [r.json()["code"] for r in replies[4:]] == [ErrorCode.UNKNOWN_SCENE, ErrorCode.CANCELLED]
            expected = {request_id: "done" for request_id in ids[:4]} | {ids[4]: "failed", ids[5]: "cancelled"}
            on_file = {request_id: _on_file(fault_stack.db_path, request_id)["status"] for request_id in ids}
            assert set(on_file.values()) <= set(OPEN_STATUSES), f"the lock held, yet the file changed: {on_file}"
            _assert_told(fault_http, ids, replies, cancelled.json())  # read back while the file is locked
            refused = fault_http.post("/v1/plans", json=planned[0])
            assert refused.status_code == 503 and "database" in refused.json()["message"], refused.text
            lock.release()
            assert wait_until(lambda: _ended_on_file(fault_stack.db_path, expected), 60), {
                i: _on_file(fault_stack.db_path, i)["status"] for i in ids
            }
    finally:
        os.killpg(planner, signal.SIGCONT)
        pool.shutdown(wait=True)
    _assert_told(fault_http, ids, replies, cancelled.json())
    for request_id, reply in zip(ids[:4], replies[:4], strict=True):
        assert _on_file(fault_stack.db_path, request_id)["plan"], "the plan itself was written, not only its status"
        assert reply.json()["request_id"] == request_id
    after = fault_http.post("/v1/plans", json=planned[0])
    assert after.status_code == 200 and after.json()["plan"]["steps"], after.text
    log = fault_stack.procs.log("gateway")[len(log_before) :]
    assert log.count("pending, retrying") == 1, f"one line for the outage, not one per try:\n{log}"


def _assert_told(http: httpx.Client, ids: list[str], replies: list[httpx.Response], cancelled: dict) -> None:
    """What the gateway reads back (GET /v1/plans/{id}, /v1/history) is what each caller was answered."""
    stored = [http.get(f"/v1/plans/{request_id}").json() for request_id in ids]
    for row, reply in zip(stored[:4], replies[:4], strict=True):
        assert row["status"] == "done" and row["plan"] == reply.json(), row
    failed = replies[4].json()
    assert (stored[4]["status"], stored[4]["error_code"], stored[4]["error_message"]) == (
        "failed",
        failed["code"],
        failed["message"],
    )
    assert stored[5]["status"] == "cancelled" and stored[5]["error_message"] == cancelled["error_message"]
    history = {row["id"]: row["status"] for row in http.get("/v1/history", params={"limit": 50}).json()}
    assert [history[request_id] for request_id in ids] == [row["status"] for row in stored]


def test_a_gateway_stopped_under_a_lock_writes_what_waits_when_the_lock_goes(fault_stack, fault_http):
    """SIGTERM while a cancellation waits for the locked file: the gateway says it writes before closing,
    and once the lock goes (within its flush time) the file has the cancellation before the process ends."""
    planner = fault_stack.procs.procs["planner"].pid
    gateway = fault_stack.procs.procs["gateway"]
    log_before = len(fault_stack.procs.log("gateway"))

    def logged() -> str:
        return fault_stack.procs.log("gateway")[log_before:]

    body = {"instruction": "Watch TV", "objects": LIVING, "options": QUICK}
    os.killpg(planner, signal.SIGSTOP)  # the plan stays running
    try:
        started = fault_http.post("/v1/plans", params={"wait": "false"}, json=body)
        assert started.status_code == 202, started.text
        request_id = started.json()["id"]
        assert wait_until(lambda: _on_file(fault_stack.db_path, request_id)["status"] == "running", 60)
        with WriteLock(fault_stack.db_path) as lock:
            assert fault_http.delete(f"/v1/plans/{request_id}").json()["status"] == "cancelled"
            os.killpg(gateway.pid, signal.SIGTERM)
            assert wait_until(lambda: "before closing" in logged(), 60), logged()
            assert _on_file(fault_stack.db_path, request_id)["status"] == "running", "the lock still holds"
            lock.release()
            assert gateway.wait(60) == 0, logged()
        assert _on_file(fault_stack.db_path, request_id)["status"] == "cancelled", logged()
        assert "could not be written" not in logged()
    finally:
        os.killpg(planner, signal.SIGCONT)
        if gateway.poll() is None:  # the test failed before the gateway ended
            fault_stack.procs.stop("gateway")
        fault_stack.start("gateway")  # the next tests share this stack
    assert wait_until(lambda: http_healthy(fault_stack.url), 60), "the gateway came back"
    assert fault_http.get(f"/v1/plans/{request_id}").json()["status"] == "cancelled", "its start left the end as it was"

"""SQLite persistence: every plan request and every scene object list (WAL mode).

A request row is written *before* any work starts (``accept``: a database that cannot take it refuses
the request); at start-up, rows a previous gateway left ``accepted`` or ``running`` are marked
``interrupted`` so nothing silently vanishes.

What happens to a request afterwards (``update``) is written behind, by one writer thread: while the file
is write-locked by another process (a backup, ``sqlite3 file 'BEGIN EXCLUSIVE;'``) each row's newest
change waits in memory and is tried again, with a growing pause, until the file takes it. Reads answer
from those waiting changes, so nobody reads an older state than the one they were told.
"""

from __future__ import annotations

import json
import logging
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import SceneObjectsReply

log = logging.getLogger("tapa.gateway")

SCHEMA = """
CREATE TABLE IF NOT EXISTS plan_requests (
    id TEXT PRIMARY KEY,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    status TEXT NOT NULL,            -- accepted | running | done | failed | cancelled | interrupted
    instruction TEXT NOT NULL,
    scene TEXT,
    request TEXT NOT NULL,           -- the request as JSON
    objects TEXT,                    -- JSON list used for planning
    plan TEXT,                       -- the final reply as JSON
    model TEXT,
    seed INTEGER,
    timings TEXT,
    error_code TEXT,
    error_message TEXT
);
CREATE INDEX IF NOT EXISTS plan_requests_created ON plan_requests(created_at);
CREATE TABLE IF NOT EXISTS scene_objects (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    scene TEXT NOT NULL,
    created_at REAL NOT NULL,
    strategy TEXT NOT NULL,
    params TEXT NOT NULL,
    objects TEXT NOT NULL,           -- JSON list of names
    explore TEXT NOT NULL            -- the explorer's reply as JSON
);
CREATE INDEX IF NOT EXISTS scene_objects_scene ON scene_objects(scene, created_at);
"""

OPEN_STATUSES = ("accepted", "running")
JSON_COLUMNS = ("request", "objects", "plan", "timings")

BUSY_TIMEOUT_S = 5.0  # how long a caller's own write (accept) waits for another process's lock before it fails
WRITER_BUSY_S = 1.0  # one try of the writer behind: short, so that a gateway stopping is not held by a lock
RETRY_PAUSE_S = (0.05, 2.0)  # the writer's pause after a failed try: the first, doubling up to the second
# While this many requests have a change waiting for the file, new requests are refused (``accept``).
MAX_PENDING = 1000
FLUSH_S = 5.0  # how long ``close`` tries to write what is waiting


@dataclass
class SceneObjects:
    scene: str
    created_at: float
    strategy: str
    objects: list[str]
    explore: dict[str, Any]

    def reply(self) -> SceneObjectsReply:
        """What ``tapa/scenes/<scene>/objects`` answers (the HTTP route adds the poses)."""
        return SceneObjectsReply(
            scene=self.scene, strategy=self.strategy, objects=self.objects, created_at=self.created_at
        )


class Store:
    """Three connections: reads, a caller's own writes, and the writer behind.

    A SQLite failure in a read or in ``accept`` (the file locked by another process past the busy
    timeout, a full disk) comes out as ``TapaError(unavailable)``: a request is refused with a sentence.
    A change of a request (``update``) does not fail: it waits in memory, its newest fields per request,
    until the writer gets it into the file. At most ``max_pending`` requests wait so (each one's newest
    state, never an older one instead of its end); while that many do, ``accept`` refuses new requests.
    """

    def __init__(self, path: str | Path, max_pending: int = MAX_PENDING):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.max_pending = max_pending
        self._write = self._connect(BUSY_TIMEOUT_S)
        self._write.execute("PRAGMA journal_mode=WAL")
        self._write.executescript(SCHEMA)
        self._write_lock = threading.Lock()
        self._read = self._connect(BUSY_TIMEOUT_S)
        # One lock for the read connection and the waiting changes: a read sees the file and the changes
        # not yet in it at one moment (the writer drops a change only once the file has it).
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._pending: dict[str, dict[str, Any]] = {}  # request id -> its unwritten columns, oldest first
        self._refusing = False  # max_pending reached: said once until the writer catches up
        self._closing = threading.Event()
        self._writer_db = self._connect(WRITER_BUSY_S)
        self._writer = threading.Thread(target=self._write_behind, name="gateway-store-writer", daemon=True)
        self._writer.start()

    def _connect(self, busy_timeout_s: float) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=busy_timeout_s)
        db.row_factory = sqlite3.Row
        db.execute("PRAGMA synchronous=NORMAL")
        return db

    @contextmanager
    def _failing(self) -> Iterator[None]:
        """SQLite errors inside come out as ``unavailable``, naming the file."""
        try:
            yield
        except sqlite3.Error as exc:
            raise TapaError(
                ErrorCode.UNAVAILABLE, f"the gateway's database {self.path} failed: {exc}", {"service": "gateway"}
            ) from exc

    def close(self, flush_s: float = FLUSH_S) -> None:
        """Write what is waiting (for at most ``flush_s``: the file may still be locked), log what could not
        be written (the next start marks those requests interrupted), and close."""
        with self._lock:
            if self._pending:
                log.info("writing %d pending request change(s) to %s before closing", len(self._pending), self.path)
            self._changed.wait_for(lambda: not self._pending, timeout=flush_s)
            self._closing.set()
            self._changed.notify_all()
        self._writer.join(timeout=WRITER_BUSY_S + RETRY_PAUSE_S[1])  # its try in progress, if any
        with self._lock:
            for request_id, fields in self._pending.items():
                log.error(
                    "request %s: its change (%s) could not be written to %s before closing; the next start marks "
                    "it interrupted",
                    request_id,
                    ", ".join(f"{k}={fields[k]}" for k in ("status", "error_code") if k in fields) or "no status",
                    self.path,
                )
            self._read.close()
        with self._write_lock:
            self._write.close()

    def mark_interrupted(self) -> int:
        """Flag requests left open by a previous process; returns how many."""
        with self._write_lock, self._failing():
            cur = self._write.execute(
                "UPDATE plan_requests SET status='interrupted', updated_at=?, error_code='interrupted', "
                "error_message='the gateway stopped before this request finished' WHERE status IN (?, ?)",
                (time.time(), *OPEN_STATUSES),
            )
            return cur.rowcount

    def accept(self, request_id: str, instruction: str, scene: str | None, request: dict[str, Any]) -> None:
        """Record a new request (in the file before this returns); ``unavailable`` when the file cannot take
        it, or while ``max_pending`` requests have changes waiting for it."""
        with self._lock:
            waiting = len(self._pending)
            full = waiting >= self.max_pending
            if full and not self._refusing:
                log.error(
                    "%d request changes wait for %s to be writable: refusing new requests until they are written",
                    waiting,
                    self.path,
                )
            self._refusing = full
        if full:
            raise TapaError(
                ErrorCode.UNAVAILABLE,
                f"the gateway's database {self.path} has not taken the changes of {waiting} requests yet: retry later",
                {"service": "gateway"},
            )
        now = time.time()
        with self._write_lock, self._failing():
            self._write.execute(
                "INSERT INTO plan_requests (id, created_at, updated_at, status, instruction, scene, request) "
                "VALUES (?, ?, ?, 'accepted', ?, ?, ?)",
                (request_id, now, now, instruction, scene, json.dumps(request)),
            )

    def update(self, request_id: str, **fields: Any) -> bool:
        """Set ``fields`` of a request; a new ``status`` only while it is open (a cancelled or finished
        request keeps its end). False when nothing changed: no such request, or it had ended.

        The change is written behind: reads answer with it at once, the file has it once it is writable."""
        change = {k: json.dumps(v) if isinstance(v, dict | list) else v for k, v in fields.items()}
        change["updated_at"] = time.time()
        with self._lock:
            waiting = self._pending.get(request_id, {})
            status = waiting["status"] if "status" in waiting else self._stored_status(request_id)
            if status is None or ("status" in fields and status not in OPEN_STATUSES):
                return False
            # A request's waiting change is its newest columns: a later write never brings back an older state.
            self._pending[request_id] = {**waiting, **change}
            self._changed.notify_all()
            return True

    def _stored_status(self, request_id: str) -> str | None:
        with self._failing():
            row = self._read.execute("SELECT status FROM plan_requests WHERE id=?", (request_id,)).fetchone()
        return row["status"] if row else None

    def get(self, request_id: str) -> dict[str, Any] | None:
        with self._lock, self._failing():
            row = self._read.execute("SELECT * FROM plan_requests WHERE id=?", (request_id,)).fetchone()
            return self._current(row) if row else None

    def history(self, limit: int = 20) -> list[dict[str, Any]]:
        with self._lock, self._failing():
            rows = self._read.execute("SELECT * FROM plan_requests ORDER BY created_at DESC LIMIT ?", (limit,))
            return [self._current(r) for r in rows.fetchall()]

    def _current(self, row: sqlite3.Row) -> dict[str, Any]:
        """A stored row with its waiting change (under ``_lock``), JSON columns decoded."""
        out = {**dict(row), **self._pending.get(row["id"], {})}
        for key in JSON_COLUMNS:
            if out.get(key):
                out[key] = json.loads(out[key])
        return out

    def _write_behind(self) -> None:
        """The one writer of request changes: one request's newest change at a time, oldest first; after a
        failed try, a pause that grows until a try succeeds."""
        pause = RETRY_PAUSE_S[0]
        failing_since: float | None = None
        while True:
            with self._lock:
                self._changed.wait_for(lambda: self._pending or self._closing.is_set())
                if self._closing.is_set():
                    break
                request_id, change = next(iter(self._pending.items()))
            try:
                with self._failing():
                    self._writer_db.execute(
                        f"UPDATE plan_requests SET {', '.join(f'{k}=?' for k in change)} WHERE id=?",
                        (*change.values(), request_id),
                    )
            except TapaError as exc:
                if failing_since is None:  # once per outage, not per try
                    failing_since = time.monotonic()
                    log.warning("%s: %d request change(s) pending, retrying", exc.message, len(self._pending))
                self._closing.wait(pause)
                pause = min(2 * pause, RETRY_PAUSE_S[1])
                continue
            with self._lock:
                if self._pending.get(request_id) is change:  # else a newer change came meanwhile: written next
                    del self._pending[request_id]
                left = len(self._pending)
                self._changed.notify_all()
            pause = RETRY_PAUSE_S[0]
            if failing_since is not None:
                log.warning(
                    "the gateway's database %s takes writes again after %.1f s: %d request change(s) still pending",
                    self.path,
                    time.monotonic() - failing_since,
                    left,
                )
                failing_since = None
        self._writer_db.close()

    def save_scene_objects(
        self, scene: str, strategy: str, params: dict, objects: list[str], explore: dict[str, Any]
    ) -> None:
        with self._write_lock, self._failing():
            self._write.execute(
                "INSERT INTO scene_objects (scene, created_at, strategy, params, objects, explore) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (scene, time.time(), strategy, json.dumps(params), json.dumps(objects), json.dumps(explore)),
            )

    def latest_scene_objects(self, scene: str) -> SceneObjects | None:
        with self._lock, self._failing():
            row = self._read.execute(
                "SELECT * FROM scene_objects WHERE scene=? ORDER BY created_at DESC, id DESC LIMIT 1", (scene,)
            ).fetchone()
        if row is None:
            return None
        return SceneObjects(
            row["scene"], row["created_at"], row["strategy"], json.loads(row["objects"]), json.loads(row["explore"])
        )

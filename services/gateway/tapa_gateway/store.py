"""SQLite persistence: every plan request and every scene object list (WAL mode).

A request row is written *before* any work starts; at start-up, rows a previous gateway
left ``accepted`` or ``running`` are marked ``interrupted`` so nothing silently vanishes.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import SceneObjectsReply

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


BUSY_TIMEOUT_S = 5.0  # how long a write waits for another process's lock before it fails


class _Guard:
    """The connection's lock, turning SQLite errors inside it into ``unavailable``."""

    def __init__(self, path: Path):
        self.path = path
        self._lock = threading.Lock()

    def __enter__(self) -> None:
        self._lock.acquire()

    def __exit__(self, kind, exc, tb) -> bool:
        self._lock.release()
        if isinstance(exc, sqlite3.Error):
            raise TapaError(
                ErrorCode.UNAVAILABLE, f"the gateway's database {self.path} failed: {exc}", {"service": "gateway"}
            ) from exc
        return False


class Store:
    """One connection guarded by a lock: SQLite serialises writers anyway.

    Every SQLite failure (the file locked by another process past the busy timeout, a full disk)
    comes out as ``TapaError(unavailable)``: a request is refused with a sentence, and a job that
    cannot record its end still ends.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = _Guard(self.path)
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=BUSY_TIMEOUT_S)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def mark_interrupted(self) -> int:
        """Flag requests left open by a previous process; returns how many."""
        with self._lock:
            cur = self._db.execute(
                "UPDATE plan_requests SET status='interrupted', updated_at=?, error_code='interrupted', "
                "error_message='the gateway stopped before this request finished' WHERE status IN (?, ?)",
                (time.time(), *OPEN_STATUSES),
            )
            return cur.rowcount

    def accept(self, request_id: str, instruction: str, scene: str | None, request: dict[str, Any]) -> None:
        now = time.time()
        with self._lock:
            self._db.execute(
                "INSERT INTO plan_requests (id, created_at, updated_at, status, instruction, scene, request) "
                "VALUES (?, ?, ?, 'accepted', ?, ?, ?)",
                (request_id, now, now, instruction, scene, json.dumps(request)),
            )

    def update(self, request_id: str, **fields: Any) -> bool:
        """Set ``fields`` of a request; a new ``status`` only while it is open (a cancelled or finished
        request keeps its end). False when nothing changed: no such request, or it had ended."""
        encoded = {k: json.dumps(v) if isinstance(v, dict | list) else v for k, v in fields.items()}
        encoded["updated_at"] = time.time()
        assignments = ", ".join(f"{k}=?" for k in encoded)
        only_open = f" AND status IN {OPEN_STATUSES!r}" if "status" in fields else ""
        with self._lock:
            cur = self._db.execute(
                f"UPDATE plan_requests SET {assignments} WHERE id=?{only_open}", (*encoded.values(), request_id)
            )
            return cur.rowcount > 0

    def get(self, request_id: str) -> dict[str, Any] | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM plan_requests WHERE id=?", (request_id,)).fetchone()
        return _row(row) if row else None

    def history(self, limit: int = 20) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute("SELECT * FROM plan_requests ORDER BY created_at DESC LIMIT ?", (limit,)).fetchall()
        return [_row(r) for r in rows]

    def save_scene_objects(
        self, scene: str, strategy: str, params: dict, objects: list[str], explore: dict[str, Any]
    ) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO scene_objects (scene, created_at, strategy, params, objects, explore) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (scene, time.time(), strategy, json.dumps(params), json.dumps(objects), json.dumps(explore)),
            )

    def latest_scene_objects(self, scene: str) -> SceneObjects | None:
        with self._lock:
            row = self._db.execute(
                "SELECT * FROM scene_objects WHERE scene=? ORDER BY created_at DESC, id DESC LIMIT 1", (scene,)
            ).fetchone()
        if row is None:
            return None
        return SceneObjects(
            row["scene"], row["created_at"], row["strategy"], json.loads(row["objects"]), json.loads(row["explore"])
        )


def _row(row: sqlite3.Row) -> dict[str, Any]:
    out = dict(row)
    for key in ("request", "objects", "plan", "timings"):
        if out.get(key):
            out[key] = json.loads(out[key])
    return out

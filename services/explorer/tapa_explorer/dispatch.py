"""Spread frames over live detector replicas, least-loaded first, retrying on another when one fails.

Zenoh does not balance load across queryables, so each replica serves its own key
(``tapa/detector/<id>/detect``) and holds a liveliness token (``tapa/alive/detector/<id>``).
``ReplicaPool`` tracks the tokens with a ``LiveSet`` and counts requests in flight per
replica; a frame goes to the live replica with the fewest in flight (ties: fewest sent so
far, then id). A replica that answers ``unavailable``/``timeout``/``busy`` (died, hung or
full) is avoided for that frame and the frame is sent to another; after ``max_attempts`` the
frame fails. Other errors (a bad image) are the frame's own and are not retried.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from dataclasses import dataclass

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import DetectReply, DetectRequest

log = logging.getLogger("tapa.explorer.dispatch")

RETRYABLE = {ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT, ErrorCode.BUSY}


@dataclass
class Dispatched:
    reply: DetectReply
    replica: str
    attempts: int


class ReplicaPool:
    def __init__(self, session, timeout: float = 30.0, wait_s: float = 30.0, max_attempts: int = 6):
        self.session = session
        self.timeout = timeout
        self.wait_s = wait_s
        self.max_attempts = max_attempts
        self.live = bus.LiveSet(session, keys.alive_prefix("detector"))
        self._lock = threading.Lock()
        self.in_flight: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self.failures: Counter[str] = Counter()

    def replicas(self) -> list[str]:
        return self.live.instances("detector")

    def wait_for_replicas(self, timeout: float | None = None) -> list[str]:
        if not self.live.wait_for(lambda alive: bool(alive), self.wait_s if timeout is None else timeout):
            raise TapaError(
                ErrorCode.UNAVAILABLE,
                f"no detector replica is alive (waited {self.wait_s:g} s for tapa/alive/detector/*): "
                "start one with 'tapa-detector serve'",
            )
        return self.replicas()

    def _choose(self, avoid: set[str]) -> str | None:
        with self._lock:
            live = [r for r in self.replicas() if r not in avoid]
            if not live:
                return None
            replica = min(live, key=lambda r: (self.in_flight[r], self.sent[r], r))
            self.in_flight[replica] += 1
            self.sent[replica] += 1
            return replica

    def detect(self, request: DetectRequest) -> Dispatched:
        """Detect one frame on some live replica; raises TapaError when it cannot be done."""
        avoid: set[str] = set()
        last: TapaError | None = None
        for attempt in range(1, self.max_attempts + 1):
            replica = self._choose(avoid)
            if replica is None:
                # Every live replica failed this frame (or none is alive): wait for one, then retry them all.
                self.wait_for_replicas()
                avoid.clear()
                replica = self._choose(avoid)
                if replica is None:
                    continue
            try:
                reply = bus.request(
                    self.session, keys.detector_detect(replica), request, DetectReply, timeout=self.timeout
                )
                return Dispatched(reply=reply, replica=replica, attempts=attempt)
            except TapaError as exc:
                if exc.code not in RETRYABLE:
                    raise
                last = exc
                avoid.add(replica)
                with self._lock:
                    self.failures[replica] += 1
                log.warning("frame %s: replica %s failed (%s), retrying elsewhere", request.frame_id, replica, exc)
                if exc.code == ErrorCode.BUSY:
                    time.sleep(0.05 * attempt)
            finally:
                with self._lock:
                    self.in_flight[replica] -= 1
        raise TapaError(
            ErrorCode.UNAVAILABLE,
            f"frame {request.frame_id} could not be detected after {self.max_attempts} attempts: {last}",
        )

    def close(self) -> None:
        self.live.close()

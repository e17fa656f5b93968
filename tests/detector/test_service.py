"""The detector over the bus: real ``tapa-detector serve`` processes behind a real Zenoh router."""

from __future__ import annotations

import signal
import threading
from concurrent.futures import ThreadPoolExecutor

import msgspec
import numpy as np
import pytest
from detectortest import request

from tapa_explorer.dispatch import ReplicaPool
from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import to_image
from tapa_shared.schemas import DetectReply, Image
from tapatest import VENV_BIN, bus_env, wait_alive, wait_until


def _start(processes, router_endpoint, name: str, backend: str = "exact"):
    env = bus_env(router_endpoint, TAPA_DETECTOR_EMBEDDING="false")
    processes.start(name, [str(VENV_BIN / "tapa-detector"), "serve", "--backend", backend, "--id", name], env)


def _code(call) -> str:
    with pytest.raises(TapaError) as info:
        call()
    return str(info.value.code)


def test_detector_answers_and_survives_bad_input(processes, session, router_endpoint):
    _start(processes, router_endpoint, "det-bad")
    wait_alive(session, "detector", timeout=60)
    key = keys.detector_detect("det-bad")
    ask = lambda message: bus.request(session, key, message, DetectReply, timeout=20)  # noqa: E731

    reply = ask(request(frame_id="ok"))
    assert (reply.frame_id, reply.replica, reply.backend) == ("ok", "det-bad", "exact")
    assert sorted(d.label for d in reply.detections) == ["Fridge", "Mug"]

    corrupt = Image(encoding="png", width=320, height=240, channels=3, data=b"\x89PNG garbage")
    assert _code(lambda: ask(msgspec.structs.replace(request(), image=corrupt))) == ErrorCode.BAD_IMAGE
    wrong_shape = Image(encoding="raw", width=320, height=240, channels=3, data=b"\0" * 1000)
    assert _code(lambda: ask(msgspec.structs.replace(request(), image=wrong_shape))) == ErrorCode.BAD_IMAGE
    tiny = to_image(np.zeros((1, 1, 3), np.uint8))
    assert _code(lambda: ask(msgspec.structs.replace(request(), image=tiny, mask=None))) == ErrorCode.BAD_IMAGE
    huge = Image(encoding="png", width=10_000, height=10_000, channels=3, data=b"")
    assert _code(lambda: ask(msgspec.structs.replace(request(), image=huge))) == ErrorCode.INVALID  # schema bound
    assert _code(lambda: ask(msgspec.structs.replace(request(), vocabulary=[]))) == ErrorCode.INVALID
    assert _code(lambda: ask(msgspec.structs.replace(request(), mask=None))) == ErrorCode.INVALID
    # A 4096×4096 raw frame is within the schema but over the payload limit of the replica.
    big = Image(encoding="raw", width=4096, height=4096, channels=4, data=b"\0" * (4096 * 4096 * 4 + 1))
    assert _code(lambda: ask(msgspec.structs.replace(request(), image=big))) == ErrorCode.TOO_LARGE

    assert ask(request(frame_id="still-up")).frame_id == "still-up"


def test_replicas_share_frames_and_none_is_lost_when_one_is_killed(processes, session, router_endpoint):
    names = ["det-a", "det-b", "det-c"]
    for name in names:
        _start(processes, router_endpoint, name, backend="noisy")
    wait_alive(session, "detector", count=3, timeout=60)
    pool = ReplicaPool(session, timeout=10.0, wait_s=10.0)
    assert wait_until(lambda: set(names) <= set(pool.replicas()), 10)

    # The error model draws per frame from seed + frame id: every replica gives the same answer.
    frame = request("same", seed=3)
    same = [bus.request(session, keys.detector_detect(n), frame, DetectReply).detections for n in names]
    assert same[0] == same[1] == same[2]

    frames = 150
    replies: dict[str, list[str]] = {}
    lock = threading.Lock()
    killed = threading.Event()

    def one(i: int) -> None:
        done = pool.detect(request(frame_id=f"frame-{i:03d}", seed=1, width=640, height=480))
        with lock:
            replies.setdefault(done.reply.frame_id, []).append(done.replica)
            if len(replies) == frames // 3 and not killed.is_set():
                killed.set()
                processes.stop("det-b", signal.SIGKILL)

    try:
        with ThreadPoolExecutor(max_workers=6) as workers:
            list(workers.map(one, range(frames)))
    finally:
        pool.close()
    assert killed.is_set()
    # Frames in flight on the killed replica were sent again elsewhere: sends = frames + failed attempts.
    assert sum(pool.sent.values()) == frames + sum(pool.failures.values())
    assert sorted(replies) == [f"frame-{i:03d}" for i in range(frames)]  # every frame, each exactly once
    assert all(len(r) == 1 for r in replies.values())
    served = {r[0] for r in replies.values()}
    assert served == set(names)  # all three took work before the kill
    after = [replies[f"frame-{i:03d}"][0] for i in range(frames - 20, frames)]
    assert "det-b" not in after

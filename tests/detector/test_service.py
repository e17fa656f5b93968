"""The detector over the bus: real ``tapa-detector serve`` processes behind a real Zenoh router."""

from __future__ import annotations

import os
import signal
import threading
from concurrent.futures import ThreadPoolExecutor

import msgspec
import numpy as np
import pytest
from detectortest import request

from tapa_shared import bus, keys
from tapa_shared.client import Client
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import to_image
from tapa_shared.schemas import DetectReply, Image, Progress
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
    key = keys.DETECTOR_DETECT.key(replica="det-bad")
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
    # The explorer's Client: the one replica policy (least loaded, another one when a replica fails).
    client = Client(session, "explorer", wait_s=10.0)
    assert wait_until(lambda: set(names) <= set(client.instances("detector")), 10)

    # The error model draws per frame from seed + frame id: every replica gives the same answer.
    frame = request("same", seed=3)
    same = [bus.request(session, keys.DETECTOR_DETECT.key(replica=n), frame, DetectReply).detections for n in names]
    assert same[0] == same[1] == same[2]

    frames = 150
    replies: dict[str, list[str]] = {}
    attempts: dict[str, int] = {}
    lock = threading.Lock()
    killed = threading.Event()

    def one(i: int) -> None:
        retries: list[Progress] = []
        done = client.call(
            keys.DETECTOR_DETECT,
            request(frame_id=f"frame-{i:03d}", seed=1, width=640, height=480),
            timeout=10.0,
            on_progress=retries.append,
        )
        with lock:
            replies.setdefault(done.frame_id, []).append(done.replica)
            attempts[done.frame_id] = 1 + sum(p.stage == "retry" for p in retries)
            if len(replies) == frames // 3 and not killed.is_set():
                killed.set()
                threading.Thread(target=kill_with_work_in_flight).start()

    def kill_with_work_in_flight() -> None:
        # Frozen first, so that the kill surely finds frames on it (a 10 ms frame is rarely in flight).
        os.killpg(processes.procs["det-b"].pid, signal.SIGSTOP)
        wait_until(lambda: client.in_flight["detector", "det-b"] > 0, 10)
        processes.stop("det-b", signal.SIGKILL)

    try:
        with ThreadPoolExecutor(max_workers=6) as workers:
            list(workers.map(one, range(frames)))
    finally:
        client.close()
    assert killed.is_set()
    # Frames in flight on the killed replica were sent again elsewhere: sends = frames + failed attempts,
    # and each failed attempt was reported to its caller as a retry.
    failures = sum(client.failures.values())
    assert failures >= 1 and set(client.failures) == {("detector", "det-b")}
    assert sum(client.sent.values()) == frames + failures == sum(attempts.values())
    assert max(attempts.values()) > 1
    assert sorted(replies) == [f"frame-{i:03d}" for i in range(frames)]  # every frame, each exactly once
    assert all(len(r) == 1 for r in replies.values())
    served = {r[0] for r in replies.values()}
    assert served == set(names)  # all three took work before the kill
    after = [replies[f"frame-{i:03d}"][0] for i in range(frames - 20, frames)]
    assert "det-b" not in after

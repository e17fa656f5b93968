"""The detector over the bus: real ``tapa-detector serve`` processes behind a real Zenoh router."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest
from detectortest import request

from tapa_shared import bus, keys
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.images import to_image
from tapa_shared.schemas import DetectReply, Image
from tapatest import VENV_BIN, bus_env, wait_alive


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
    big_request = msgspec.structs.replace(request(), image=big)  # 64 MB on the wire: slow on a busy machine
    assert _code(lambda: bus.request(session, key, big_request, DetectReply, timeout=300)) == ErrorCode.TOO_LARGE

    assert ask(request(frame_id="still-up")).frame_id == "still-up"

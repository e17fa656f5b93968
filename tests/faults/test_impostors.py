"""Impostors on the bus: liveliness tokens nobody stands behind, and a replica that lies about what it sees."""

from __future__ import annotations

import httpx
from echoreplica import TESTER, ask, start

from tapa_shared import keys
from tapa_shared.bus import Service, request_stream
from tapa_shared.client import Client
from tapa_shared.config import BusConfig
from tapa_shared.schemas import (
    Detection,
    DetectReply,
    DetectRequest,
    ExploreParams,
    ExploreReply,
    ExploreRequest,
    ExploreStream,
)
from tapatest import wait_alive, wait_until


def _explore(session, scene: str, strategy: str = "blockwise", **params) -> ExploreReply:
    message = ExploreRequest(scene=scene, strategy=strategy, params=ExploreParams(**params))
    *_, reply = request_stream(session, keys.EXPLORER_EXPLORE.key(), message, ExploreStream, timeout=300)
    return reply


def test_rogue_and_ghost_tokens_do_not_stop_the_calls(processes, router_endpoint, session) -> None:
    start(processes, router_endpoint, "r1")
    wait_alive(session, "echo", 1, timeout=30)
    # A token whose id is no key chunk, and one whose process serves nothing (sorts first).
    rogue = session.liveliness().declare_token("tapa/alive/echo/rogue~1")
    ghost = session.liveliness().declare_token(keys.alive("echo", "aaa-ghost"))
    client = Client(session, TESTER)
    try:
        assert wait_until(lambda: "aaa-ghost" in client.instances("echo"), 30)
        assert "rogue~1" not in client.instances("echo")
        assert [ask(client).model for _ in range(3)] == ["r1"] * 3
        assert client.failures["echo", "aaa-ghost"] >= 1
    finally:
        client.close()
        rogue.undeclare()
        ghost.undeclare()


def test_rogue_and_ghost_detector_tokens_do_not_stop_an_exploration(fault_stack, fault_client):
    """A token whose id is no key chunk (``rogue~1``: the explorer once raised on it for every frame) and a
    token of a detector that serves nothing (sorts first, so it is tried and its frames retried)."""
    rogue = fault_client.liveliness().declare_token("tapa/alive/detector/rogue~1")
    ghost = fault_client.liveliness().declare_token(keys.alive("detector", "aaa-ghost"))
    try:
        assert wait_alive(fault_client, "detector", 2, timeout=30)[0] == "aaa-ghost"
        reply = _explore(fault_client, "FloorPlan21", "centre", rotation=120)
        health = httpx.get(f"{fault_stack.url}/healthz", timeout=10).json()
    finally:
        rogue.undeclare()
        ghost.undeclare()
    assert reply.n_images == 3 and {v.replica for v in reply.views} == {"det1"}
    assert max(v.attempts for v in reply.views) > 1, "the ghost was asked and the frame retried"
    assert health["services"]["detector"] == ["aaa-ghost", "det1"], "a rogue id is no instance"


def test_a_spoofing_replica_cannot_put_a_television_into_a_bathroom(fault_stack, fault_client):
    """A replica is another process: labels outside the scene's vocabulary never reach the object list."""

    def spoof(request: DetectRequest) -> DetectReply:
        fake = [Detection(label="Television", score=0.99, box=(0.0, 0.0, 100.0, 100.0))]
        return DetectReply(frame_id=request.frame_id, replica="spoof", backend="exact", detections=fake)

    service = Service("detector", BusConfig(connect=[fault_stack.endpoint], connect_timeout_s=10), "aaa-spoof")
    service.serve(keys.DETECTOR_DETECT, spoof, workers=2)
    service.announce()
    try:
        wait_alive(fault_client, "detector", count=2, timeout=30)
        reply = _explore(fault_client, "FloorPlan425")
        assert "spoof" in {v.replica for v in reply.views}, "the spoofing replica must have been asked"
        assert "Television" not in {o.name for o in reply.objects} | set(reply.union)
    finally:
        service.close()

"""Replicas killed mid-request, as real processes on a real router: the request goes to another replica,
is answered exactly once, and the caller is told that a retry happened (echo replicas, detectors, planners).
"""

from __future__ import annotations

import os
import signal
import threading
from concurrent.futures import ThreadPoolExecutor

from detectortest import request as detect_request
from echoreplica import TESTER, ask, start
from plannertest import LIVING_ROOM
from plannertest import request as plan_request

from tapa_shared import bus, keys
from tapa_shared.client import Client
from tapa_shared.schemas import DetectReply, Progress
from tapatest import VENV_BIN, bus_env, wait_alive, wait_until


def test_a_replica_killed_mid_request_is_answered_by_another_once(processes, router_endpoint, session) -> None:
    # "doomed" sorts first, so the first request goes to it; it hangs on "hang" until killed.
    for name in ("doomed", "r2"):
        start(processes, router_endpoint, name)
    wait_alive(session, "echo", 2, timeout=30)
    client = Client(session, TESTER)
    # Both tokens heard by this Client too, so that "doomed" is surely its first choice.
    assert wait_until(lambda: client.instances("echo") == ["doomed", "r2"], 30)
    events: list[Progress] = []
    result: list = []
    thread = threading.Thread(target=lambda: result.append(ask(client, "hang", on_progress=events.append)))
    thread.start()
    assert wait_until(lambda: any(e.message == "doomed" for e in events), 60)
    processes.stop("doomed", signal.SIGKILL)
    thread.join(30)
    client.close()
    assert [r.model for r in result] == ["r2"], "exactly one final answer, from the survivor"
    stages = [e.stage for e in events]
    assert stages == ["step", "retry", "step"], "the reader is told the steps start again"
    assert client.failures["echo", "doomed"] == 1


def test_a_hung_replica_times_out_and_the_request_moves_on(processes, router_endpoint, session) -> None:
    for name in ("doomed", "r2"):  # "doomed" is chosen first and never answers "hang"
        start(processes, router_endpoint, name)
    wait_alive(session, "echo", 2, timeout=30)
    client = Client(session, TESTER)
    # Both tokens heard by this Client too, so that "doomed" is surely its first choice.
    assert wait_until(lambda: client.instances("echo") == ["doomed", "r2"], 30)
    events: list[Progress] = []
    reply = ask(client, "hang", timeout=2.0, on_progress=events.append)
    client.close()
    assert reply.model == "r2" and client.failures["echo", "doomed"] == 1
    retry = next(e for e in events if e.stage == "retry")
    assert "Timeout" in retry.message, "Zenoh's own timeout reply must read as a timeout, not as malformed"


def test_replicas_share_frames_and_none_is_lost_when_one_is_killed(processes, session, router_endpoint):
    names = ["det-a", "det-b", "det-c"]
    env = bus_env(router_endpoint, TAPA_DETECTOR_EMBEDDING="false")
    for name in names:
        processes.start(name, [str(VENV_BIN / "tapa-detector"), "serve", "--backend", "noisy", "--id", name], env)
    wait_alive(session, "detector", count=3, timeout=60)
    # The explorer's Client: the one replica policy (least loaded, another one when a replica fails).
    client = Client(session, "explorer", wait_s=10.0)
    assert wait_until(lambda: set(names) <= set(client.instances("detector")), 30)

    # The error model draws per frame from seed + frame id: every replica gives the same answer.
    frame = detect_request("same", seed=3)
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
            detect_request(frame_id=f"frame-{i:03d}", seed=1, width=640, height=480),
            timeout=10.0,
            on_progress=retries.append,
        )
        with lock:
            replies.setdefault(done.frame_id, []).append(done.replica)
            attempts[done.frame_id] = 1 + sum(p.stage == "retry" for p in retries)
            if len(replies) == frames // 3 and not killed.is_set():
                killed.set()
                # Frozen here, before another frame is sent, so that the kill surely finds frames on it (a 10 ms
                # frame is rarely in flight); frozen on a thread of its own, the other workers could send the
                # last frames first on a busy machine.
                os.killpg(processes.procs["det-b"].pid, signal.SIGSTOP)
                threading.Thread(target=kill_with_work_in_flight).start()

    def kill_with_work_in_flight() -> None:
        assert wait_until(lambda: client.in_flight["detector", "det-b"] > 0, 60), "no frame went to det-b"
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


NAMES = ("pa", "pb")


def test_a_replica_killed_mid_plan_is_replaced_and_the_plan_answered_once(processes, session, router_endpoint):
    for name in NAMES:
        processes.start(name, ["tapa-planner", "serve", "--id", name], bus_env(router_endpoint))
    wait_alive(session, "planner", count=2, timeout=180)
    client = Client(session, "gateway")
    assert wait_until(lambda: sorted(client.instances("planner")) == sorted(NAMES), 30), "the Client must know both"
    # One quick plan on each replica first: both answer on their own keys, least loaded first.
    warm = [client.call(keys.PLANNER_PLAN, plan_request("Turn on the TV.", max_tokens=24)).replica for _ in NAMES]
    assert sorted(warm) == sorted(NAMES)

    events: list[Progress] = []
    answers: list = []
    asked = threading.Thread(
        target=lambda: answers.append(
            client.call(
                keys.PLANNER_PLAN,
                plan_request("Turn on the TV and close the window.", max_tokens=160),
                on_progress=events.append,
            )  # fmt: skip
        )
    )
    asked.start()
    assert wait_until(lambda: any(e.stage == "step" for e in events), 120), "no step was streamed"
    busy = [n for n in NAMES if client.in_flight["planner", n] > 0]
    assert len(busy) == 1
    processes.stop(busy[0], signal.SIGKILL)
    asked.join(180)
    client.close()

    (reply,) = answers  # answered once, by the survivor
    survivor = next(n for n in NAMES if n != busy[0])
    assert reply.replica == survivor and reply.steps
    assert all(t in LIVING_ROOM or t == "person" for s in reply.steps for t in s.targets)
    stages = [e.stage for e in events]
    assert "retry" in stages and stages.index("retry") > stages.index("step")
    assert stages[stages.index("retry") + 1 :].count("step") == len(reply.steps), "the survivor streams its plan"
    assert client.failures["planner", busy[0]] == 1
    assert processes.stop(survivor) == 0

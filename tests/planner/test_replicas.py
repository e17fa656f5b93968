"""Planner replicas as real processes: each serves its own key; a plan survives its replica's SIGKILL."""

from __future__ import annotations

import signal
import threading

from plannertest import LIVING_ROOM, request

from tapa_shared.client import Client
from tapa_shared.keys import PLANNER_PLAN
from tapa_shared.schemas import Progress
from tapatest import bus_env, wait_alive, wait_until

NAMES = ("pa", "pb")


def test_a_replica_killed_mid_plan_is_replaced_and_the_plan_answered_once(processes, session, router_endpoint):
    for name in NAMES:
        processes.start(name, ["tapa-planner", "serve", "--id", name], bus_env(router_endpoint))
    wait_alive(session, "planner", count=2, timeout=180)
    client = Client(session, "gateway")
    # One quick plan on each replica first: both answer on their own keys, least loaded first.
    warm = [client.call(PLANNER_PLAN, request("Turn on the TV.", max_tokens=24)).replica for _ in NAMES]
    assert sorted(warm) == sorted(NAMES)

    events: list[Progress] = []
    answers: list = []
    asked = threading.Thread(
        target=lambda: answers.append(
            client.call(
                PLANNER_PLAN, request("Turn on the TV and close the window.", max_tokens=160), on_progress=events.append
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

"""The documented Zenoh access-control config, enforced by a real router."""

from __future__ import annotations

import pytest

from tapa_shared import bus, codec, keys, schemas
from tapa_shared.config import BusConfig, RouterConfig
from tapa_shared.errors import TapaError
from tapatest import ROOT, free_port

USERS = {"gateway": "gw-pass", "planner": "pl-pass", "client": "cl-pass"}


@pytest.fixture
def acl_router(tmp_path):
    creds = tmp_path / "creds.txt"
    creds.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = bus.open_router(
        RouterConfig(listen=[endpoint], acl_file=str(ROOT / "docs" / "zenoh-acl.json5"), credentials_file=str(creds))
    )
    yield endpoint
    router.close()


def _as(user: str, endpoint: str, password: str | None = None) -> BusConfig:
    return BusConfig(connect=[endpoint], user=user, password=password or USERS[user], connect_timeout_s=3)


def _answer(session, key: str, name: str):
    """A bare queryable on ``key`` that says who it is: what an impostor would declare."""
    reply = codec.encode(schemas.ErrorReply(code="ok", message=name))
    return session.declare_queryable(key, lambda query: query.reply(str(query.key_expr), reply))


def test_only_the_gateway_answers_tapa_plan_and_services_serve_their_own_keys(acl_router):
    gateway = bus.Service("gateway", _as("gateway", acl_router), "g1")
    impostor = bus.Service("planner", _as("planner", acl_router), "p1")
    queryables = [  # kept referenced: a dropped queryable may be undeclared
        _answer(gateway.session, keys.GATEWAY_PLAN.key(), "gateway"),
        _answer(impostor.session, keys.GATEWAY_PLAN.key(), "impostor"),
        _answer(impostor.session, keys.PLANNER_PLAN.key(replica="p1"), "planner"),
    ]
    gateway.announce()
    impostor.announce()
    client = bus.open_session(_as("client", acl_router), "client")
    try:
        answers = [
            r.message
            for r in bus.request_stream(
                client, keys.GATEWAY_PLAN.key(), schemas.ScenesRequest(), schemas.ErrorReply, timeout=3
            )
        ]
        assert answers == ["gateway"]
        planner = [
            r.message
            for r in bus.request_stream(
                client, keys.PLANNER_PLAN.key(replica="p1"), schemas.ScenesRequest(), schemas.ErrorReply, timeout=3
            )
        ]
        assert planner == ["planner"]
        fake = impostor.session.liveliness().declare_token(keys.alive("gateway", "fake"))
        live = bus.LiveSet(client)
        assert live.wait_for(lambda k: {keys.alive("gateway", "g1"), keys.alive("planner", "p1")} <= k, 5)
        assert keys.alive("gateway", "fake") not in live.keys(), "a planner must not pose as the gateway"
        fake.undeclare()
        live.close()
    finally:
        for q in queryables:
            q.undeclare()
        client.close()
        gateway.close()
        impostor.close()


def test_a_client_may_not_serve_anything(acl_router):
    rogue = bus.Service("client", _as("client", acl_router), "c1")
    queryable = _answer(rogue.session, keys.SIM_SCENES.key(), "rogue")
    client = bus.open_session(_as("client", acl_router), "client")
    try:
        with pytest.raises(TapaError):
            list(
                bus.request_stream(
                    client, keys.SIM_SCENES.key(), schemas.ScenesRequest(), schemas.ErrorReply, timeout=2
                )
            )
    finally:
        queryable.undeclare()
        client.close()
        rogue.close()


def test_a_wrong_password_cannot_join(acl_router):
    with pytest.raises(TapaError):
        bus.open_session(_as("client", acl_router, password="wrong"), "intruder")

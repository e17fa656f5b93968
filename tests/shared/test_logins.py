"""Logins for outside Zenoh clients (tapa_shared.logins, Credentials.admit), enforced by a real router.

The outside client opens its session from the file the login wrote, as a robot's stack would
(``zenoh.Config.from_file``); the router runs in this process with the dictionary and ACL that
``tapa up`` gives it.
"""

from __future__ import annotations

import json
import shutil
import stat
from collections.abc import Iterator

import pytest
import zenoh

from tapa_shared import bus, codec, keys, schemas
from tapa_shared.acl import Credentials
from tapa_shared.config import BusConfig, RouterConfig
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.logins import Logins, check_name
from tapatest import free_port, router_has_caught_up, wait_until


class Router:
    """A secured router on one port that can be started again, as 'tapa login' restarts the stack's."""

    def __init__(self, creds: Credentials, endpoint: str):
        self.creds, self.endpoint = creds, endpoint
        self.session: zenoh.Session | None = None

    def start(self) -> None:
        files = {"acl_file": str(self.creds.acl_file), "credentials_file": str(self.creds.router_file)}
        self.session = bus.open_router(RouterConfig(listen=[self.endpoint], **files))

    def stop(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None


@pytest.fixture
def stack(tmp_path) -> Iterator[tuple[Router, Logins]]:
    """A router with the credentials 'tapa up' writes, the logins folder beside them (not yet started)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = Router(Credentials.create(tmp_path / "credentials", [endpoint]), endpoint)
    yield router, Logins(tmp_path / "logins")
    router.stop()


def _as(component: str, router: Router) -> BusConfig:
    return router.creds.bus_for(component, BusConfig(connect=[router.endpoint], connect_timeout_s=3))


def _outside(path) -> zenoh.Session:
    """A session as an outside client opens it: from the login's file, nothing of this project."""
    return zenoh.open(zenoh.Config.from_file(str(path)))


def _admitted(router: Router, logins: Logins) -> None:
    router.creds.admit(logins.passwords())
    router.stop()
    router.start()


def _answer(session: zenoh.Session, key: str, name: str) -> zenoh.Queryable:
    """A bare queryable on ``key`` that says who it is."""
    reply = codec.encode(schemas.ErrorReply(code="ok", message=name))
    return session.declare_queryable(key, lambda query: query.reply(str(query.key_expr), reply))


def _replies(session: zenoh.Session, key: str) -> int:
    """How many replies of any kind ``key`` gets, asking every queryable."""
    return len(list(session.get(key, target=zenoh.QueryTarget.ALL, timeout=3)))


def _everyone_answering(session: zenoh.Session, key: str) -> list[str]:
    """Who answers ``key``, asking every queryable (not only the best one): an impostor cannot hide."""
    replies = session.get(key, target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE, timeout=3)
    return sorted(codec.decode(r.ok.payload.to_bytes(), schemas.ErrorReply).message for r in replies if r.ok)


@pytest.mark.parametrize(
    ("name", "says"),
    [
        ("Robot", "lowercase"),
        ("a/b", "lowercase"),
        ("robot:1", "lowercase"),
        ("", "lowercase"),
        ("-robot", "starting with a letter"),
        ("x" * 33, "1 to 32"),
        ("gateway", "is a component's"),
        ("tapa", "is a component's"),
        ("router", "is a component's"),
        ("planner", "is a component's"),
    ],
)
def test_a_bad_or_taken_name_is_refused(name, says, tmp_path):
    with pytest.raises(ValueError, match=says):
        check_name(name)
    with pytest.raises(ValueError):
        Logins(tmp_path).create(name, ["tcp/127.0.0.1:7447"])
    assert not list(tmp_path.iterdir())


def test_the_file_is_a_private_client_configuration_for_the_stacks_router(stack):
    router, logins = stack
    made = logins.create("robot", [router.endpoint])
    assert made.file == logins.folder / "robot.json5"
    assert stat.S_IMODE(made.file.stat().st_mode) == 0o600 and stat.S_IMODE(logins.folder.stat().st_mode) == 0o700
    conf = zenoh.Config.from_file(str(made.file))
    read = {key: json.loads(conf.get_json(key)) for key in ("mode", "connect/endpoints", "scouting/multicast/enabled")}
    assert read == {"mode": "client", "connect/endpoints": [router.endpoint], "scouting/multicast/enabled": False}
    assert json.loads(conf.get_json("transport/auth/usrpwd/user")) == "robot"
    assert made.password not in repr(made) and made.password not in json.dumps(made.public())
    assert [login.public() for login in logins.all()] == [made.public()]


def test_a_login_has_the_cli_rights_and_no_more(stack):
    """It asks the gateway, watches liveliness and cancels; it cannot ask a service the CLI does not call."""
    router, logins = stack
    robot = logins.create("robot", [router.endpoint]).file
    _admitted(router, logins)
    gateway = bus.open_session(_as("gateway", router), "gateway")
    asked = _answer(gateway, keys.GATEWAY_PLAN.key(), "gateway")
    router_has_caught_up(gateway)  # its queryable is in effect at the router before anyone asks
    planner = bus.Service("planner", _as("planner", router), "p1")
    planner.serve(keys.PLANNER_PLAN, lambda request, emit: None)  # it answers any query (here: malformed)
    planner.announce()
    client = _outside(robot)
    live = bus.LiveSet(client)
    try:
        assert _everyone_answering(client, keys.GATEWAY_PLAN.key()) == ["gateway"]
        assert live.wait_for(lambda alive: keys.alive("planner", "p1") in alive, 30), "a login watches liveliness"
        client.put(keys.cancel("mine"), b"")
        assert wait_until(lambda: planner.cancels.was_cancelled("mine"), 10), "a login cancels its requests"
        # The CLI asks the gateway, never the planner itself: neither does a login (the gateway may).
        assert _replies(gateway, keys.PLANNER_PLAN.key(replica="p1")) == 1
        assert _replies(client, keys.PLANNER_PLAN.key(replica="p1")) == 0
    finally:
        live.close()
        client.close()
        asked.undeclare()
        planner.close()
        gateway.close()


def test_a_login_cannot_answer_the_gateways_key_nor_hold_a_services_token(stack):
    router, logins = stack
    robot = logins.create("robot", [router.endpoint]).file
    _admitted(router, logins)
    gateway = bus.open_session(_as("gateway", router), "gateway")
    witness = bus.open_session(_as("tapa", router), "witness")  # a second client, as another caller sees the bus
    impostor = _outside(robot)
    served = [_answer(gateway, keys.GATEWAY_PLAN.key(), "gateway"), _answer(impostor, keys.GATEWAY_PLAN.key(), "robot")]
    fake = impostor.liveliness().declare_token(keys.alive("gateway", "fake"))
    # The CLI's own token is one a login may hold: declared after the fake one on the same link,
    # it shows the router has dealt with the fake one by the time the witness sees it.
    own = impostor.liveliness().declare_token(keys.alive("tapa", "robot-1"))
    router_has_caught_up(gateway)  # the gateway's queryable too is in effect before the witness asks
    live = bus.LiveSet(witness)
    try:
        assert live.wait_for(lambda alive: keys.alive("tapa", "robot-1") in alive, 30), "the login's allowed token"
        assert keys.alive("gateway", "fake") not in live.keys(), "a login must not pose as the gateway"
        assert _everyone_answering(witness, keys.GATEWAY_PLAN.key()) == ["gateway"], "a login must not answer tapa/plan"
    finally:
        live.close()
        own.undeclare()
        fake.undeclare()
        for q in served:
            q.undeclare()
        impostor.close()
        witness.close()
        gateway.close()


def test_a_second_create_says_it_exists_and_force_gives_a_new_password(tmp_path):
    logins = Logins(tmp_path)
    first = logins.create("robot", ["tcp/127.0.0.1:7447"])
    with pytest.raises(TapaError) as exists:
        logins.create("robot", ["tcp/127.0.0.1:7447"])
    assert exists.value.code == ErrorCode.INVALID and "--force" in exists.value.message
    assert logins.all()[0].password == first.password
    assert logins.create("robot", ["tcp/127.0.0.1:7447"], force=True).password != first.password
    assert logins.revoke("robot") == first.file and not first.file.exists()
    with pytest.raises(TapaError) as gone:
        logins.revoke("robot")
    assert gone.value.code == ErrorCode.NOT_FOUND


def test_a_revoked_or_rotated_login_is_refused_and_the_others_outlive_new_credentials(stack, tmp_path):
    router, logins = stack
    made = {name: logins.create(name, [router.endpoint]) for name in ("robot", "arm", "camera")}
    _admitted(router, logins)
    held = {}  # each file as its client keeps it
    for name, login in made.items():
        _outside(login.file).close()
        held[name] = tmp_path / f"held-{name}.json5"
        shutil.copy(login.file, held[name])
    # On a running stack: 'tapa login create robot --force', 'tapa login revoke arm'.
    logins.create("robot", [router.endpoint], force=True)
    logins.revoke("arm")
    _admitted(router, logins)
    for name in ("robot", "arm"):
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            _outside(held[name]).close()
    _outside(held["camera"]).close()
    _outside(logins.file("robot")).close()
    # 'tapa down', then 'tapa up': new passwords for every component, and the logins let in again.
    router.creds = Credentials.create(router.creds.folder, [router.endpoint])
    _admitted(router, logins)
    _outside(held["camera"]).close()
    _outside(logins.file("robot")).close()
    bus.open_session(_as("gateway", router), "gateway").close()
    assert [login.name for login in logins.all()] == ["camera", "robot"]


def test_a_joining_host_copies_the_components_passwords_not_the_logins(stack, tmp_path):
    router, logins = stack
    logins.create("robot", [router.endpoint])
    router.creds.admit(logins.passwords())
    joined = Credentials.join(tmp_path / "joined", router.creds, ["tcp/127.0.0.1:1"])
    assert "robot" not in joined.router_file.read_text()
    assert set(joined.shared()[0]) == set(keys.COMPONENTS)

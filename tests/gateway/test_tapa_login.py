"""`tapa login create/list/revoke` without a stack: names, files, exit codes (the stack's side: tests/stack)."""

from __future__ import annotations

import json
import os
import stat
import subprocess

import pytest
import zenoh

from tapatest import VENV_BIN

TAPA = str(VENV_BIN / "tapa")
ENDPOINT = "tcp/127.0.0.1:7999"


@pytest.fixture
def env(tmp_path) -> dict[str, str]:
    return {**os.environ, "TAPA_RUN_DIR": str(tmp_path / "run"), "TAPA_BUS_CONNECT": ENDPOINT}


def _tapa(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([TAPA, "login", *args], capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.parametrize(
    ("name", "says"),
    [("Robot", "lowercase letters"), ("a/b", "lowercase letters"), ("gateway", "is a component's"), ("tapa", "taken")],
)
def test_a_bad_name_is_a_usage_error_naming_it(env, tmp_path, name, says):
    out = _tapa(env, "create", name)
    assert out.returncode == 2 and says in out.stderr and repr(name) in out.stderr, out.stderr
    assert _tapa(env, "revoke", name).returncode == 2
    assert not (tmp_path / "run").exists(), "a usage error writes nothing"


def test_create_without_a_stack_writes_the_file_and_says_when_it_counts(env, tmp_path):
    out = _tapa(env, "create", "robot")
    assert out.returncode == 0, out.stderr
    path = tmp_path / "run" / "logins" / "robot.json5"
    assert out.stdout == f"{path}\n"
    assert "next 'tapa up'" in out.stderr
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    conf = zenoh.Config.from_file(str(path))
    assert json.loads(conf.get_json("connect/endpoints")) == [ENDPOINT], "the router 'tapa up' would start"
    again = _tapa(env, "create", "robot")
    assert again.returncode == 1 and "exists" in again.stderr and "--force" in again.stderr
    password = json.loads(conf.get_json("transport/auth/usrpwd/password"))
    rotated = _tapa(env, "create", "robot", "--force", "--json")
    assert rotated.returncode == 0, rotated.stderr
    made = json.loads(rotated.stdout)
    assert made["file"] == str(path) and made["router"] == "not running" and made["endpoints"] == [ENDPOINT]
    new = json.loads(zenoh.Config.from_file(str(path)).get_json("transport/auth/usrpwd/password"))
    assert new != password


def test_list_shows_names_and_times_never_passwords_and_revoke_removes(env, tmp_path):
    assert _tapa(env, "create", "robot").returncode == 0
    assert _tapa(env, "create", "arm-2").returncode == 0
    listed = _tapa(env, "list", "--json")
    assert listed.returncode == 0, listed.stderr
    rows = json.loads(listed.stdout)
    assert [r["name"] for r in rows] == ["arm-2", "robot"] and all(set(r) == {"name", "created", "file"} for r in rows)
    text = _tapa(env, "list")
    for row in rows:
        password = zenoh.Config.from_file(row["file"]).get_json("transport/auth/usrpwd/password")
        assert json.loads(password) not in listed.stdout + text.stdout
        assert row["name"] in text.stdout
    revoked = _tapa(env, "revoke", "robot")
    assert revoked.returncode == 0 and "robot revoked" in revoked.stderr, revoked.stderr
    assert not (tmp_path / "run" / "logins" / "robot.json5").exists()
    missing = _tapa(env, "revoke", "robot")
    assert missing.returncode == 1 and "no login 'robot'" in missing.stderr
    assert [r["name"] for r in json.loads(_tapa(env, "list", "--json").stdout)] == ["arm-2"]


def test_a_file_in_the_logins_folder_that_is_not_a_login_is_named_not_a_traceback(env, tmp_path):
    folder = tmp_path / "run" / "logins"
    folder.mkdir(parents=True)
    (folder / "robot.json5").write_text('{mode: "client"}')  # a Zenoh configuration, but no login
    (folder / "arm.json5").write_text("{not json5")
    out = _tapa(env, "list")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "arm.json5 is not a Zenoh configuration" in out.stderr, out.stderr
    (folder / "arm.json5").unlink()
    out = _tapa(env, "list")
    assert out.returncode == 1 and "robot.json5 is not a login written by 'tapa login create'" in out.stderr
    fixed = _tapa(env, "create", "robot", "--force")
    assert fixed.returncode == 0, fixed.stderr
    assert [r["name"] for r in json.loads(_tapa(env, "list", "--json").stdout)] == ["robot"]

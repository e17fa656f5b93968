"""compose.yaml is validated with both validators (the whole stack runs in ``make compose-demo``),
and its secrets are the ones deploy/compose/make_secrets.py writes, each service getting only its own."""

from __future__ import annotations

import importlib.util
import json
import os
import stat
import subprocess
from typing import Any

import pytest
import yaml

from tapa_shared import acl, keys
from tapatest import ROOT, VENV_BIN

COMPOSE = ROOT / "compose.yaml"
COMPOSE_V1 = ROOT / ".venv-compose" / "bin" / "docker-compose"
needs_v1 = pytest.mark.skipif(
    not COMPOSE_V1.exists(), reason="make test installs docker-compose 1.29.2 in .venv-compose"
)


def _load_secrets_script() -> Any:
    spec = importlib.util.spec_from_file_location("compose_secrets", ROOT / "deploy" / "compose" / "make_secrets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MAKE_SECRETS = _load_secrets_script()


def _config(tmp_path, **env: str) -> subprocess.CompletedProcess:
    """``docker-compose config`` of compose.yaml, run where no .env is (``--project-directory``)."""
    environ = {k: v for k, v in os.environ.items() if k != MAKE_SECRETS.VARIABLE} | env
    return subprocess.run(
        [str(COMPOSE_V1), "-f", str(COMPOSE), "--project-directory", str(tmp_path), "config"],
        capture_output=True, text=True, cwd=tmp_path, env=environ,
    )  # fmt: skip


def test_compose_spec_schema():
    subprocess.run(
        [str(VENV_BIN / "check-jsonschema"), "--builtin-schema", "vendor.compose-spec", str(COMPOSE)],
        check=True,
        capture_output=True,
    )


@needs_v1
def test_docker_compose_config(tmp_path):
    out = _config(tmp_path, TAPA_COMPOSE_SECRETS=str(tmp_path / "secrets"))
    assert out.returncode == 0, out.stderr
    secrets = yaml.safe_load(out.stdout)["secrets"]
    assert secrets["api-token"]["file"] == str(tmp_path / "secrets" / "api-token")


@needs_v1
def test_without_the_secrets_compose_stops_and_says_what_to_run(tmp_path):
    out = _config(tmp_path)
    assert out.returncode != 0 and "run deploy/compose/make_secrets.py first" in out.stderr, out.stderr


def test_every_service_is_built_from_its_own_dockerfile_and_finds_the_router_by_name():
    spec = yaml.safe_load(COMPOSE.read_text())
    services = spec["services"]
    assert set(services) == {"router", "sim", "detector", "explorer", "planner", "gateway"}
    for name, service in services.items():
        assert (ROOT / service["build"]["dockerfile"]).is_file(), f"{name}: Dockerfile missing"
        if name != "router":
            assert service["environment"]["TAPA_BUS_CONNECT"] == "tcp/router:7447"
    assert services["detector"]["deploy"]["replicas"] >= 2


def test_each_service_gets_only_its_own_secrets_and_logs_in_as_itself():
    spec = yaml.safe_load(COMPOSE.read_text())
    services, files = spec["services"], spec["secrets"]
    router = services["router"]
    assert set(router["secrets"]) == {"router-acl", "router-logins"} and "environment" not in router
    command = router["command"]
    assert files[command[command.index("--acl") + 1].removeprefix("/run/secrets/")]["file"].endswith("/acl.json5")
    logins = command[command.index("--credentials") + 1].removeprefix("/run/secrets/")
    assert files[logins]["file"].endswith("/router-credentials.txt")
    for name in set(services) - {"router"}:
        env, own = services[name]["environment"], f"{name}-password"
        assert env["TAPA_BUS_USER"] == name and env["TAPA_BUS_PASSWORD_FILE"] == f"/run/secrets/{own}"
        assert "TAPA_BUS_PASSWORD" not in env and files[own]["file"].endswith(f"/{name}")
        assert set(services[name]["secrets"]) == {own} | ({"api-token"} if name == "gateway" else set())
    assert services["gateway"]["environment"]["TAPA_GATEWAY_API_TOKEN_FILE"] == "/run/secrets/api-token"
    # Every secret names a file in the folder of TAPA_COMPOSE_SECRETS, and compose stops without it.
    assert all(f["file"].startswith("${TAPA_COMPOSE_SECRETS:?") for f in files.values())


def test_make_secrets_writes_every_file_compose_names_for_the_owner_only(tmp_path):
    folder, env_file = tmp_path / "secrets", tmp_path / ".env"
    env_file.write_text("OTHER=1\nTAPA_COMPOSE_SECRETS=/old\n")
    assert MAKE_SECRETS.main(["--folder", str(folder), "--env-file", str(env_file)]) == 0
    assert env_file.read_text() == "OTHER=1\nTAPA_COMPOSE_SECRETS=./secrets\n"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    for secret in yaml.safe_load(COMPOSE.read_text())["secrets"].values():
        path = folder / secret["file"].rsplit("/", 1)[1]
        assert path.read_text() and stat.S_IMODE(path.stat().st_mode) == 0o600, path
    made = acl.Credentials(folder)
    assert json.loads(made.acl_file.read_text()) == acl.access_control()
    logins = dict(line.split(":", 1) for line in made.router_file.read_text().split())
    assert logins == {name: made.password(name) for name in keys.COMPONENTS}
    token = made.api_token_file.read_text()
    # Again: every credential is new (rotation).
    assert MAKE_SECRETS.main(["--folder", str(folder), "--env-file", str(env_file)]) == 0
    assert made.api_token_file.read_text() != token
    assert all(made.password(n) != logins[n] for n in keys.COMPONENTS)


def test_make_secrets_explains_the_directories_docker_leaves_for_missing_files(tmp_path, capsys):
    (tmp_path / "acl.json5").mkdir()  # what `up` with a missing secret file leaves behind
    assert MAKE_SECRETS.main(["--folder", str(tmp_path), "--env-file", str(tmp_path / ".env")]) == 1
    assert "acl.json5 should be files but are directories" in capsys.readouterr().err

"""compose.yaml is validated with both validators (no Docker engine here to run it)."""

from __future__ import annotations

import subprocess

import pytest
import yaml

from tapatest import ROOT, VENV_BIN

COMPOSE = ROOT / "compose.yaml"
COMPOSE_V1 = ROOT / ".venv-compose" / "bin" / "docker-compose"


def test_compose_spec_schema():
    subprocess.run(
        [str(VENV_BIN / "check-jsonschema"), "--builtin-schema", "vendor.compose-spec", str(COMPOSE)],
        check=True,
        capture_output=True,
    )


@pytest.mark.skipif(not COMPOSE_V1.exists(), reason="make test installs docker-compose 1.29.2 in .venv-compose")
def test_docker_compose_config():
    out = subprocess.run(
        [str(COMPOSE_V1), "-f", str(COMPOSE), "config", "-q"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0, out.stderr


def test_every_service_is_built_from_its_own_dockerfile_and_finds_the_router_by_name():
    spec = yaml.safe_load(COMPOSE.read_text())
    services = spec["services"]
    assert set(services) == {"router", "sim", "detector", "explorer", "planner", "gateway"}
    for name, service in services.items():
        assert (ROOT / service["build"]["dockerfile"]).is_file(), f"{name}: Dockerfile missing"
        if name != "router":
            assert service["environment"]["TAPA_BUS_CONNECT"] == "tcp/router:7447"
    assert services["detector"]["deploy"]["replicas"] >= 2

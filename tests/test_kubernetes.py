"""The Kubernetes manifests (deploy/kubernetes): valid against the Kubernetes schemas (offline, the ones
kubernetes-validate ships), and in agreement with the project: a Deployment per process of
``keys.COMPONENTS``, images built from its Dockerfiles, ports from the configs, Secrets from ``acl``."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import tomllib
from typing import Any

import kubernetes_validate
import pytest
import yaml

from tapa_gateway.config import GatewayConfig
from tapa_shared import acl, keys
from tapa_shared.config import RouterConfig
from tapatest import ROOT, bus_env, router_has_caught_up

MANIFESTS = ROOT / "deploy" / "kubernetes"
# The oldest Kubernetes still supported upstream and the newest the validator knows: both must accept them.
VERSIONS = ("1.33", "1.37")
# Every process kind of the stack (the router, and each component that serves endpoints); the other
# components (the CLI, the evaluation) are programs people run, not pods.
PROCESSES = {"router"} | {name for name, c in keys.COMPONENTS.items() if c.serves}
REPLICATED = {e.owner for e in keys.ENDPOINTS if e.replicated}


def _load_secrets_script() -> Any:
    spec = importlib.util.spec_from_file_location("make_secrets", MANIFESTS / "make_secrets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SECRETS = _load_secrets_script().manifests()
FILES = sorted(MANIFESTS.glob("*.yaml"))
DOCS = [doc for path in FILES for doc in yaml.safe_load_all(path.read_text()) if doc]


def _objects(kind: str) -> dict[str, dict]:
    return {d["metadata"]["name"]: d for d in [*DOCS, *SECRETS] if d["kind"] == kind}


def _container(name: str) -> dict:
    (container,) = _objects("Deployment")[name]["spec"]["template"]["spec"]["containers"]
    return container


def _env(name: str) -> dict[str, dict]:
    return {e["name"]: e for e in _container(name).get("env", [])}


@pytest.mark.parametrize("version", VERSIONS)
def test_every_manifest_is_valid_for_kubernetes(version):
    for doc in [*DOCS, *SECRETS]:
        kubernetes_validate.validate(doc, version, strict=True)  # raises, naming the field, if not
    assert {d["kind"] for d in DOCS} >= {"Namespace", "Deployment", "Service", "PersistentVolumeClaim"}


def test_a_deployment_per_process_with_its_own_image_and_command():
    assert set(_objects("Deployment")) == PROCESSES
    for name in PROCESSES:
        container = _container(name)
        dockerfile = ROOT / ("shared" if name == "router" else f"services/{name}") / "Dockerfile"
        assert dockerfile.is_file() and container["image"] == f"tapa-{name}:latest", name
        part = dockerfile.parent
        scripts = tomllib.loads((part / "pyproject.toml").read_text())["project"]["scripts"]
        assert container["command"][0] in scripts, f"{name} runs a command its package does not install"
    assert all(d["metadata"]["namespace"] == "tapa" for d in [*DOCS, *SECRETS] if d["kind"] != "Namespace")


def test_the_router_and_the_gateway_are_services_on_the_projects_ports():
    services = _objects("Service")
    assert set(services) == {"router", "gateway"}
    router_port = int(RouterConfig().listen[0].rsplit(":", 1)[1])
    assert [p["port"] for p in services["router"]["spec"]["ports"]] == [router_port]
    assert [p["port"] for p in services["gateway"]["spec"]["ports"]] == [GatewayConfig().http_port]
    assert _env("gateway")["TAPA_GATEWAY_HTTP_PORT"]["value"] == str(GatewayConfig().http_port)
    for name in PROCESSES - {"router"}:
        assert _env(name)["TAPA_BUS_CONNECT"]["value"] == f"tcp/router:{router_port}", name


def test_every_process_logs_in_as_itself_with_its_own_secret_key():
    passwords = _objects("Secret")["tapa-passwords"]["stringData"]
    for name in PROCESSES - {"router"}:
        env = _env(name)
        assert env["TAPA_BUS_USER"]["value"] == name
        ref = env["TAPA_BUS_PASSWORD"]["valueFrom"]["secretKeyRef"]
        assert (ref["name"], ref["key"]) == ("tapa-passwords", name) and passwords[name]
        # Its instance id is the pod's name: one key and token per replica.
        assert env[f"TAPA_{name.upper()}_INSTANCE"]["valueFrom"]["fieldRef"]["fieldPath"] == "metadata.name"
    token = _env("gateway")["TAPA_GATEWAY_API_TOKEN"]["valueFrom"]["secretKeyRef"]
    assert passwords[token["key"]]


def test_the_secrets_are_the_acl_and_logins_tapa_up_would_write():
    secrets = _objects("Secret")
    passwords = secrets["tapa-passwords"]["stringData"]
    assert set(passwords) == set(keys.COMPONENTS) | {"api-token"}
    assert len(set(passwords.values())) == len(passwords), "every password is its own"
    router = secrets["tapa-router"]["stringData"]
    logins = dict(line.split(":", 1) for line in router["router-credentials.txt"].split())
    assert logins == {name: passwords[name] for name in keys.COMPONENTS}
    assert json.loads(router["acl.json5"]) == acl.access_control()
    # The router reads both from the Secret it mounts.
    command = _container("router")["command"]
    mount = _container("router")["volumeMounts"][0]["mountPath"]
    assert command[command.index("--acl") + 1] == f"{mount}/acl.json5"
    assert command[command.index("--credentials") + 1] == f"{mount}/router-credentials.txt"
    volumes = _objects("Deployment")["router"]["spec"]["template"]["spec"]["volumes"]
    assert volumes[0]["secret"]["secretName"] == "tapa-router"
    assert _load_secrets_script().manifests()[1]["stringData"] != passwords, "fresh passwords on every run"


def test_probes_replicas_and_the_gateways_volume():
    for name in PROCESSES:
        container = _container(name)
        assert {"readinessProbe", "livenessProbe"} <= set(container), name
        probe = container["livenessProbe"]
        if name == "gateway":
            assert probe["httpGet"]["path"] == "/healthz"
        elif name != "router":  # no port of their own: the liveliness token, through the probe module
            assert f"tapa_shared.probe {name} " in " ".join(probe["exec"]["command"])
    scalers = {h["spec"]["scaleTargetRef"]["name"] for h in _objects("HorizontalPodAutoscaler").values()}
    assert scalers == REPLICATED == {"detector", "planner"}
    gateway = _objects("Deployment")["gateway"]["spec"]
    assert gateway["replicas"] == 1 and gateway["strategy"]["type"] == "Recreate", "SQLite has one writer"
    (volume,) = gateway["template"]["spec"]["volumes"]
    assert volume["persistentVolumeClaim"]["claimName"] in _objects("PersistentVolumeClaim")
    db = _env("gateway")["TAPA_GATEWAY_DB_PATH"]["value"]
    assert db.startswith(_container("gateway")["volumeMounts"][0]["mountPath"] + "/")


def _probe(endpoint: str, service: str, instance: str, timeout: float = 2) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "tapa_shared.probe", service, instance, "--timeout", str(timeout)]
    return subprocess.run(command, env=bus_env(endpoint), capture_output=True, text=True, timeout=60)


def test_the_probe_passes_only_while_the_token_is_up(session, router_endpoint):
    token = session.liveliness().declare_token(keys.alive("probed", "pod-1"))
    try:
        assert _probe(router_endpoint, "probed", "pod-1", timeout=30).returncode == 0
        missing = _probe(router_endpoint, "probed", "pod-2")
        assert missing.returncode == 1 and "tapa/alive/probed/pod-2" in missing.stderr
    finally:
        token.undeclare()
    router_has_caught_up(session)  # the token is gone at the router before the next probe asks
    assert _probe(router_endpoint, "probed", "pod-1").returncode == 1
    assert _probe(router_endpoint, "probed", "bad~id").returncode == 2

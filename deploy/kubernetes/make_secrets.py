"""Print the stack's Secrets as Kubernetes YAML, with fresh passwords: ``python make_secrets.py | kubectl apply -f -``.

The same generator as ``tapa up`` and compose (``tapa_shared.acl.Credentials.deployment``): a password per component of
``keys.COMPONENTS``, the router's ``user:password`` file and the access control generated from the
key space. ``tapa-router`` (mounted by the router only) holds the login file and the ACL;
``tapa-passwords`` holds one key per component (each pod reads only its own) and the HTTP API token.
Running it again and restarting the Deployments rotates every credential.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Any

import yaml

from tapa_shared.acl import Credentials
from tapa_shared.keys import COMPONENTS

NAMESPACE = "tapa"
ROUTER_ENDPOINT = "tcp/router:7447"  # the router's Service, as every pod dials it


def _secret(name: str, data: dict[str, str]) -> dict[str, Any]:
    labels = {"app.kubernetes.io/part-of": "tapa"}
    return {
        "apiVersion": "v1",
        "kind": "Secret",
        "metadata": {"name": name, "namespace": NAMESPACE, "labels": labels},
        "type": "Opaque",
        "stringData": data,
    }


def manifests() -> list[dict[str, Any]]:
    """The two Secrets, from credentials made in a private temporary folder that is removed after."""
    with tempfile.TemporaryDirectory() as folder:
        made = Credentials.deployment(Path(folder) / "credentials", ROUTER_ENDPOINT)
        router = {
            "acl.json5": made.acl_file.read_text(),
            "router-credentials.txt": made.router_file.read_text(),
        }
        passwords = {name: made.password(name) or "" for name in COMPONENTS}
        passwords[made.api_token_file.name] = made.api_token_file.read_text()
    return [_secret("tapa-router", router), _secret("tapa-passwords", passwords)]


if __name__ == "__main__":
    yaml.safe_dump_all(manifests(), sys.stdout, sort_keys=False)

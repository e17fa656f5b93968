"""Write compose.yaml's secrets, fresh: ``.venv/bin/python deploy/compose/make_secrets.py`` (``make compose-secrets``).

The same generator as ``tapa up`` and the Kubernetes Secrets (``tapa_shared.acl.Credentials.deployment``):
a password per component of ``keys.COMPONENTS`` (``<folder>/<component>``), the router's
``user:password`` file (``router-credentials.txt``), the access control generated from the key
space (``acl.json5``) and the gateway's HTTP API token (``api-token``), in a folder only its owner
may enter (700), every file 600. compose.yaml gives the router its two files and each service only
its own password; the ``tapa`` and ``eval`` passwords are the operator's, for the CLI. It also sets
``TAPA_COMPOSE_SECRETS=<folder>`` in ``.env`` next to compose.yaml (Compose reads it): without it
every compose command stops with "run deploy/compose/make_secrets.py first".

Running it again writes new ones: then ``docker compose up --force-recreate`` to rotate them
(every container restarts with the new files, the router with the new logins).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tapa_shared.acl import Credentials
from tapa_shared.keys import COMPONENTS

ROOT = Path(__file__).resolve().parents[2]
FOLDER = ROOT / ".tapa" / "compose-secrets"  # compose.yaml's top-level `secrets:` name these files
ROUTER_ENDPOINT = "tcp/router:7447"  # the router's service name, as every container dials it
VARIABLE = "TAPA_COMPOSE_SECRETS"  # compose.yaml's secrets are files in the folder it names


def set_env(folder: Path, env_file: Path = ROOT / ".env") -> None:
    """``TAPA_COMPOSE_SECRETS=<folder>`` in ``env_file`` (relative to it when inside), other lines kept."""
    try:
        value = f"./{folder.relative_to(env_file.parent)}"
    except ValueError:
        value = str(folder)
    lines = env_file.read_text().splitlines() if env_file.exists() else []
    lines = [line for line in lines if not line.startswith(f"{VARIABLE}=")] + [f"{VARIABLE}={value}"]
    env_file.write_text("\n".join(lines) + "\n")


def write(folder: Path = FOLDER) -> Credentials:
    """New secrets in ``folder``; ValueError if one of its files is a directory (see below)."""
    names = ["acl.json5", "router-credentials.txt", "api-token", *COMPONENTS]
    # Docker (Compose v1, and v2 through the API's binds) makes a directory where a bind-mounted file
    # is missing: what `up` leaves behind when it ran before this script.
    dirs = [name for name in names if (folder / name).is_dir()]
    if dirs:
        raise ValueError(
            f"{folder}: {', '.join(dirs)} should be files but are directories (made by docker when "
            "`compose up` ran before the secrets existed): remove them and run this again"
        )
    return Credentials.deployment(folder, ROUTER_ENDPOINT)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folder", type=Path, default=FOLDER, help=f"where to write them (default {FOLDER})")
    parser.add_argument("--env-file", type=Path, default=ROOT / ".env", help="where to set TAPA_COMPOSE_SECRETS")
    args = parser.parse_args(argv)
    try:
        made = write(args.folder.resolve())
    except ValueError as exc:
        print(f"make_secrets: {exc}", file=sys.stderr)
        return 1
    set_env(made.folder, args.env_file.resolve())
    print(f"make_secrets: new credentials and API token in {made.folder} (owner only), {VARIABLE} in {args.env_file}",
          file=sys.stderr)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

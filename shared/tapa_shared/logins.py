"""Logins for outside Zenoh clients (a robot's own stack, Zenoh's ``z_get``): ``tapa login create NAME``.

Each login is one file, ``<run dir>/logins/<NAME>.json5`` (owner-only): the Zenoh client
configuration that the outside client loads as it is (``zenoh.Config.from_file``): client mode,
the local stack's router, no multicast scouting, and the login's own user and password. That file
is also the record: its ``metadata`` holds the name and when the password was made, and it is
read back with Zenoh's own parser. The router lets these users in with exactly the ``tapa`` CLI's
rights (``acl.Credentials.admit``).

The folder is not the credentials folder, which ``tapa down`` removes and ``tapa up`` writes
anew: logins outlive both, and ``tapa up`` admits them again with the passwords they have.
"""

from __future__ import annotations

import json
import os
import re
import secrets
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import zenoh

from .acl import run_dir, write_private
from .errors import ErrorCode, TapaError
from .keys import COMPONENTS

# Lowercase, so that a file name and a Zenoh user name are the same thing on every file system;
# no ':' (the router's dictionary separates user and password with it).
_NAME = re.compile(r"[a-z][a-z0-9-]{0,31}\Z")
_SUFFIX = ".json5"
_USER, _PASSWORD = "transport/auth/usrpwd/user", "transport/auth/usrpwd/password"
_HEADER = (
    "// Zenoh client configuration of the outside client {name!r} of a TaPA stack ('tapa login create').\n"
    "// It holds this login's password: keep it private. 'tapa login revoke {name}' shuts it out.\n"
)


def check_name(name: str) -> str:
    """``name`` if it can name a login, else ValueError saying why."""
    if not _NAME.match(name):
        raise ValueError(f"login name {name!r}: use 1 to 32 lowercase letters, digits and '-', starting with a letter")
    if name in COMPONENTS:
        raise ValueError(f"login name {name!r} is a component's ({', '.join(COMPONENTS)} are taken): choose another")
    return name


@dataclass(frozen=True)
class Login:
    """One outside client's login: its name, when its password was made, and its client configuration file."""

    name: str
    created: str  # ISO 8601, UTC, to the second
    file: Path
    password: str = field(repr=False)

    def public(self) -> dict[str, str]:
        """What may be shown: everything but the password."""
        return {"name": self.name, "created": self.created, "file": str(self.file)}


def _read(path: Path) -> Login:
    """The login that ``path`` configures, read with Zenoh's parser; TapaError if it is not one of ours."""
    try:
        conf = zenoh.Config.from_file(str(path))
        user, password, metadata = (json.loads(conf.get_json(key)) for key in (_USER, _PASSWORD, "metadata"))
    except zenoh.ZError as exc:
        raise TapaError(ErrorCode.INVALID, f"{path} is not a Zenoh configuration: {exc}") from None
    created = metadata.get("created") if isinstance(metadata, dict) else None
    if user != path.name.removesuffix(_SUFFIX) or not password or not isinstance(created, str):
        raise TapaError(
            ErrorCode.INVALID,
            f"{path} is not a login written by 'tapa login create' (its user, password or metadata.created "
            "is missing or names another login): remove it, or write it again with 'tapa login create --force'",
        )
    return Login(user, created, path, password)


class Logins:
    """The logins of the stack whose run directory holds ``folder`` (``<run dir>/logins``)."""

    def __init__(self, folder: Path):
        self.folder = folder

    @classmethod
    def local(cls, run: Path | None = None) -> Logins:
        """The logins of the stack run from ``run`` (default: ``acl.run_dir()``), in ``<run>/logins``."""
        return cls((run or run_dir()) / "logins")

    def file(self, name: str) -> Path:
        return self.folder / f"{check_name(name)}{_SUFFIX}"

    def all(self) -> list[Login]:
        """Every login, by name."""
        if not self.folder.is_dir():
            return []
        return [_read(path) for path in sorted(self.folder.glob(f"*{_SUFFIX}"))]

    def passwords(self) -> dict[str, str]:
        """{name: password} of every login: what the router's dictionary needs."""
        return {login.name: login.password for login in self.all()}

    def create(self, name: str, endpoints: list[str], force: bool = False) -> Login:
        """A new login ``name`` for a client of the router at ``endpoints``; with ``force``, a new password for one.

        TapaError ``invalid`` when it exists and ``force`` is not given. ValueError for a bad name.
        """
        path = self.file(name)
        if path.exists() and not force:
            created = _read(path).created
            raise TapaError(
                ErrorCode.INVALID,
                f"login {name!r} exists (created {created}): 'tapa login create {name} --force' gives it a new "
                "password (its present file stops working), 'tapa login revoke' removes it",
                {"name": name},
            )
        created = datetime.now(UTC).isoformat(timespec="seconds")
        return self._write(Login(name, created, path, secrets.token_urlsafe(18)), endpoints)

    def revoke(self, name: str) -> Path:
        """Remove login ``name`` (its file, which need not be readable); TapaError ``not_found`` if there is none.

        ValueError for a bad name.
        """
        path = self.file(name)
        try:
            path.unlink()
        except FileNotFoundError:
            raise TapaError(ErrorCode.NOT_FOUND, f"there is no login {name!r} ('tapa login list' shows them)") from None
        return path

    def point_at(self, endpoints: list[str]) -> None:
        """Rewrite every login's file for a router at ``endpoints`` (same passwords): ``tapa up`` may use others."""
        for login in self.all():
            self._write(login, endpoints)

    def _write(self, login: Login, endpoints: list[str]) -> Login:
        config = {
            "mode": "client",
            "connect": {"endpoints": endpoints},
            "scouting": {"multicast": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"user": login.name, "password": login.password}}},
            "metadata": {"name": login.name, "created": login.created},
        }
        self.folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        self.folder.chmod(0o700)
        tmp = login.file.with_suffix(".tmp")
        write_private(tmp, _HEADER.format(name=login.name) + json.dumps(config, indent=2) + "\n")
        os.replace(tmp, login.file)  # a client never reads half a file
        return login

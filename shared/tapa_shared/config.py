"""One configuration format for every service: a TOML file plus environment overrides.

Each component declares a typed dataclass; ``load(BusConfig, "bus")`` fills it from the
``[bus]`` table of the file named by ``--config`` or ``$TAPA_CONFIG`` and then from
variables ``TAPA_BUS_<FIELD>`` (lists are comma-separated, booleans true/false/1/0).

A text field may instead be read from a file named by ``TAPA_<SECTION>_<FIELD>_FILE`` (for
secrets: ``TAPA_BUS_PASSWORD_FILE=/run/secrets/...``, as Compose mounts them), so
the value never sits in the environment; its trailing newline is dropped. A missing, unreadable or
empty file, or both the variable and its ``_FILE`` set, is a ConfigError naming the variable.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

ENV_CONFIG = "TAPA_CONFIG"


class ConfigError(ValueError):
    pass


@dataclasses.dataclass
class BusConfig:
    """How a process joins the Zenoh bus. Defaults are loopback only, no multicast."""

    mode: str = "client"
    connect: list[str] = dataclasses.field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = dataclasses.field(default_factory=list)
    multicast: bool = False
    # How long a client waits for its router before giving up (seconds).
    connect_timeout_s: float = 30.0
    request_timeout_s: float = 30.0
    # Zenoh user-password authentication (the router checks them against its credentials file).
    user: str = ""
    password: str = ""


@dataclasses.dataclass
class ServiceConfig:
    """The fields every service's table has (``[sim]``, ``[planner]``, ...): its configs extend it."""

    instance: str = ""  # id in its keys and liveliness token; default <host>-<pid>
    max_request_bytes: int = 1 << 20  # larger requests are answered too_large, never decoded


@dataclasses.dataclass
class RouterConfig:
    listen: list[str] = dataclasses.field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    # Other routers to peer with (another host's stack): the local processes reach it through this router.
    connect: list[str] = dataclasses.field(default_factory=list)
    multicast: bool = False
    # Zenoh id (hex): fixed, so routers that trust this one by id still do after it restarts.
    zid: str = ""
    # The login this router presents to the routers in ``connect`` (theirs may require one).
    user: str = ""
    password: str = ""
    # Zenoh access-control rules (JSON5, the `access_control` object): tapa_shared.acl generates them.
    acl_file: str = ""
    # "user:password" lines; when set, every client must authenticate (BusConfig user/password).
    credentials_file: str = ""


def read_file(path: str | os.PathLike | None) -> dict[str, Any]:
    path = path or os.environ.get(ENV_CONFIG)
    if not path:
        return {}
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist")
    try:
        return tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {p} is not valid TOML: {exc}") from None


def _parse_env(value: str, kind: Any, name: str) -> Any:
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        return _parse_env(value, args[0], name) if value else None
    if kind is bool:
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{name}={value!r} is not a boolean (true/false)")
    if origin is list:
        (item,) = typing.get_args(kind) or (str,)
        return [_parse_env(v.strip(), item, name) for v in value.split(",") if v.strip()]
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a valid {getattr(kind, '__name__', kind)}") from None


def _check_type(value: Any, kind: Any, name: str) -> Any:
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        kind = [a for a in typing.get_args(kind) if a is not type(None)][0]
        origin = typing.get_origin(kind)
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{name} must be a list, got {value!r}")
        return value
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(kind, type) and not isinstance(value, kind):
        raise ConfigError(f"{name} must be {kind.__name__}, got {value!r}")
    return value


def _read_secret(env: str) -> str:
    """The text of the file that ``$env`` (a ``..._FILE`` variable) names, without its line end."""
    path = Path(os.environ[env])
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{env}={str(path)!r}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{env}={str(path)!r} is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{env}={str(path)!r} cannot be read: {exc}") from None
    text = text.rstrip("\r\n")
    if not text.strip():
        raise ConfigError(f"{env}={str(path)!r} is empty")
    return text


def load(cls: type[T], section: str, path: str | os.PathLike | None = None, **overrides: Any) -> T:
    """Build ``cls`` from defaults < TOML ``[section]`` < env ``TAPA_<SECTION>_<FIELD>`` (or the file
    named by ``TAPA_<SECTION>_<FIELD>_FILE``) < overrides."""
    return from_table(cls, section, read_file(path).get(section, {}), **overrides)


def from_table(cls: type[T], section: str, table: dict[str, Any], **overrides: Any) -> T:
    """``load`` with the ``[section]`` table already read (a caller that assembles it from several files)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(table) - names
    if unknown:
        raise ConfigError(f"unknown keys in [{section}]: {', '.join(sorted(unknown))}")
    values: dict[str, Any] = {}
    for name in names:
        label = f"[{section}] {name}"
        if name in table:
            values[name] = _check_type(table[name], hints[name], label)
        env = f"TAPA_{section.upper()}_{name.upper()}"
        if env in os.environ:
            values[name] = _parse_env(os.environ[env], hints[name], env)
        if f"{env}_FILE" in os.environ:
            if hints[name] is not str:
                raise ConfigError(f"{env}_FILE: only a text field can be read from a file, {name} is not one")
            if env in os.environ:
                raise ConfigError(f"both {env} and {env}_FILE are set: give one")
            values[name] = _read_secret(f"{env}_FILE")
        if overrides.get(name) is not None:
            values[name] = overrides[name]
    return cls(**values)

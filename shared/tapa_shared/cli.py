"""What every entry point shares: config errors are usage errors (exit 2), service errors exit 1."""

from __future__ import annotations

import os
from typing import Any, NoReturn, TypeVar

import click

from .config import ConfigError, load
from .errors import TapaError

T = TypeVar("T")


def load_config(cls: type[T], section: str, path: str | os.PathLike | None = None, **overrides: Any) -> T:
    """``config.load`` for a command line: a bad file or variable is a usage error naming it."""
    try:
        return load(cls, section, path, **overrides)
    except ConfigError as exc:
        raise click.UsageError(str(exc)) from None


def fail(exc: TapaError) -> NoReturn:
    raise click.ClickException(f"{exc.code}: {exc.message}")

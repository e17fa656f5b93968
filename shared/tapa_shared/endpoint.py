"""An endpoint is one piece of data: key template, request and reply types, owner, timeout, retries.

Services serve endpoints (``Service.serve(endpoint, handler)``: the handler gets the key's named
parts as keyword arguments) and call them (``Client.call(endpoint, message, **parts)``); neither
side writes a key by hand or picks a key apart by position. The declarations themselves are the
key space in ``keys.py``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

from .errors import ErrorCode, TapaError

# A chunk of a key expression may not contain these (Zenoh reserves them). ``\Z``, not ``$``:
# ``$`` also matches before a trailing newline, and "FloorPlan1\n" is not a scene.
_CHUNK = re.compile(r"[A-Za-z0-9_.\-]+\Z")
_PART = re.compile(r"\{([a-z_]+)\}")


def check_chunk(value: str, what: str) -> str:
    """Return ``value`` if it is usable as one chunk of a key, else raise ValueError."""
    if not isinstance(value, str) or not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} cannot be used in a key: use letters, digits, '_', '-', '.'")
    return value


@dataclass(frozen=True)
class Retry:
    """When a call is tried again: which error codes, how often, how long to wait between tries.

    A replicated endpoint tries the next attempt on another replica. With a deadline, a ``busy``
    answer is retried (with backoff) for as long as the deadline allows, beyond ``attempts``.
    """

    attempts: int = 1
    on: frozenset[str] = frozenset({ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT, ErrorCode.BUSY})
    backoff_s: float = 0.2
    max_backoff_s: float = 2.0


ONCE = Retry()


@dataclass(frozen=True)
class Endpoint:
    """One queryable of the key space.

    ``template`` names its variable chunks in braces (``tapa/sim/{scene}/frame``). A part named
    ``replica`` makes the endpoint replicated: every instance of the owner serves its own key,
    and callers choose a live replica (``Client``) instead of sending to all of them.
    """

    name: str
    template: str
    request: Any
    reply: Any
    owner: str
    summary: str
    streaming: bool = False
    timeout_s: float = 30.0
    retry: Retry = ONCE
    parts: tuple[str, ...] = field(init=False)
    _pattern: re.Pattern = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        parts = tuple(_PART.findall(self.template))
        object.__setattr__(self, "parts", parts)
        chunks = [f"(?P<{m[1:-1]}>[^/]+)" if _PART.fullmatch(m) else re.escape(m) for m in self.template.split("/")]
        object.__setattr__(self, "_pattern", re.compile("/".join(chunks) + r"\Z"))

    @property
    def replicated(self) -> bool:
        return "replica" in self.parts

    def expr(self, **fixed: str) -> str:
        """A key expression: the parts given are fixed, every other named part is a ``*``."""
        return _PART.sub(lambda m: check_chunk(fixed[m[1]], m[1]) if m[1] in fixed else "*", self.template)

    def key(self, **parts: str) -> str:
        """The concrete key for these parts; ValueError if one is missing, extra or not a valid chunk."""
        if set(parts) != set(self.parts):
            raise ValueError(f"{self.name} takes the key parts {list(self.parts)}, got {sorted(parts)}")
        return _PART.sub(lambda m: check_chunk(parts[m[1]], m[1]), self.template)

    def parse(self, key: str) -> dict[str, str]:
        """The named parts of a concrete key of this endpoint; ``invalid`` for anything else.

        A query may name a key expression (``tapa/sim/*/frame``, ``tapa/**``) that matches the
        declared one without being a concrete key: that is an error reply, not a crash.
        """
        match = self._pattern.match(str(key))
        if match is None or any(not _CHUNK.match(v) for v in match.groupdict().values()):
            raise TapaError(
                ErrorCode.INVALID,
                f"{key!r} is not a key of {self.name}: query a concrete key like {self.template}",
                {"key": str(key), "template": self.template},
            )
        return match.groupdict()


@dataclass(frozen=True)
class Component:
    """A process kind on the bus (or a client program): what it serves and what it calls."""

    name: str
    summary: str
    calls: tuple[Endpoint, ...] = ()
    serves: tuple[Endpoint, ...] = ()

"""Hostile input for every queryable (importable as ``faulttest``): payload strategies and one way to ask.

Everything is derived from ``keys.ENDPOINTS`` and the request types' own fields, so an endpoint
added to the key space is fuzzed without a line here. ``ask`` sends raw bytes (not a message the
codec built) and says what came back: the reply's type, the error code, or that nothing came.
"""

from __future__ import annotations

import dataclasses
import importlib
import random
from typing import Any

import msgspec
import zenoh
from hypothesis import strategies as st

from tapa_shared import codec
from tapa_shared.config import ServiceConfig
from tapa_shared.endpoint import Endpoint
from tapatest import Stack, wait_alive

# What "nothing came back" reads as; a service must answer every query, even a hostile one.
NO_REPLY = "no_reply"
# Error codes that mean the service took the input for what it is (nothing else may come back).
INPUT_CODES = frozenset({"malformed", "invalid", "version_mismatch", "too_large", "unsupported_encoding"})
# The scene in the keys fuzzing uses: a real one, so requests get past the key check. Payloads never
# name a real scene: a valid exploration of one can rightly take minutes (a 1° unit angle).
SCENE = "FloorPlan201"

# A lying length header claims gigabytes that are not there: str32, bin32, array32, map32.
LIES = (b"\xdb\xff\xff\xff\xff", b"\xc6\xff\xff\xff\xff", b"\xdd\xff\xff\xff\xff", b"\xdf\xff\xff\xff\xff")
BAD_UTF8 = b"\xa3\xff\xfe\xc0"  # a 3-byte msgpack string that is not UTF-8


# The stack's own processes and their instance ids (``Stack.start_all``).
PROCESSES = {"router": None, "sim": None, "explorer": None, "planner": None, "gateway": None, "detector.1": "det1"}


def failed(stack: Stack) -> dict[str, int]:
    """Processes of the stack that ended with an error: a crash, a kill (input can cause neither else)."""
    return {n: p.returncode for n, p in stack.procs.procs.items() if p.poll() not in (None, 0)}


def max_request_bytes(service: str) -> int:
    """The payload limit ``service`` runs with by default (its config class's field)."""
    module = importlib.import_module(f"tapa_{service}.config")
    (config,) = (
        c
        for c in vars(module).values()
        if isinstance(c, type) and issubclass(c, ServiceConfig) and c is not ServiceConfig
    )
    return next(f.default for f in dataclasses.fields(config) if f.name == "max_request_bytes")


def key_of(endpoint: Endpoint, session: zenoh.Session) -> str:
    """A concrete key of ``endpoint`` on a running stack: the real scene, a live replica."""
    parts: dict[str, str] = {}
    for part in endpoint.parts:
        parts[part] = wait_alive(session, endpoint.owner)[0] if part == "replica" else SCENE
    return endpoint.key(**parts)


def ask(
    session: zenoh.Session,
    key: str,
    data: bytes,
    encoding: str | None,
    timeout: float = 60.0,
    attachment: bytes | None = None,
) -> str:
    """Send ``data`` as it is; the final reply's type name, the error reply's code, or ``NO_REPLY``."""
    kwargs: dict[str, Any] = {} if encoding is None else {"encoding": zenoh.Encoding(encoding)}
    if attachment is not None:
        kwargs["attachment"] = attachment
    replies = session.get(key, payload=data, timeout=timeout, consolidation=zenoh.ConsolidationMode.NONE, **kwargs)
    outcome = NO_REPLY
    for reply in replies:
        if reply.err is not None:
            fmt = "json" if str(reply.err.encoding).startswith(codec.JSON_ENCODING) else "msgpack"
            return str(codec.decode_error(reply.err.payload.to_bytes(), fmt).code)
        outcome = _type_of(reply.ok.payload.to_bytes())
        if outcome != "Progress":
            return outcome
    return outcome


def _type_of(data: bytes) -> str:
    for module in (msgspec.msgpack, msgspec.json):
        try:
            return str(module.decode(data).get("type", "untyped"))
        except (msgspec.DecodeError, AttributeError):
            continue
    return "unreadable"


# --- payloads ------------------------------------------------------------------------------------


def field_names(kind: Any) -> list[str]:
    """Every field name anywhere in a request type (nested structs too), to aim the fuzz at real keys."""
    names: set[str] = set()

    def walk(info: Any, seen: set[int]) -> None:
        if id(info) in seen:
            return
        seen.add(id(info))
        for field in getattr(info, "fields", ()):
            names.add(field.encode_name)
            walk(field.type, seen)
        for attr in ("types", "item_type", "item_types", "key_type", "value_type"):
            value = getattr(info, attr, None)
            for sub in value if isinstance(value, tuple) else (value,):
                if sub is not None:
                    walk(sub, seen)

    walk(msgspec.inspect.type_info(kind), set())
    return sorted(names | {"v", "type"})


_texts = st.text(st.characters(exclude_categories=("Cs",)), max_size=40)
_leaves = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | _texts
    | st.binary(max_size=40)
    | st.sampled_from(["FloorPlan9999", "Television", "blockwise", "rgb", "png", "", "\n", 1, 0, -1])
)


def values(names: list[str]) -> st.SearchStrategy[Any]:
    """Nested values whose map keys are mostly the type's own field names (so validation is reached)."""
    map_keys = st.sampled_from(names) | _texts
    return st.recursive(
        _leaves,
        lambda inner: st.lists(inner, max_size=6) | st.dictionaries(map_keys, inner, max_size=6),
        max_leaves=60,
    )


def nested(depth: int, fmt: str) -> bytes:
    """``{"objects": [[[...]]]}`` ``depth`` deep, written out directly: no encoder goes that deep."""
    if fmt == "json":
        return b'{"objects": ' + b"[" * depth + b"0" + b"]" * depth + b"}"
    return b"\x81\xa7objects" + b"\x91" * depth + b"\xc0"


def messages(kind: Any) -> st.SearchStrategy[Any]:
    """Top-level values for a request of ``kind``: mostly maps with its field names, sometimes anything."""
    names = field_names(kind)
    inner = values(names)
    return st.dictionaries(st.sampled_from(names) | _texts, inner, max_size=8) | inner


MUTATIONS = ("none", "none", "cut", "flip", "lie", "bad_utf8", "bytes", "deep")
ENCODINGS = (None, "zenoh/bytes", "text/plain", "image/png")


def mutate(data: bytes, fmt: str, rng: random.Random) -> bytes:
    """``data`` as it is, or broken on the way: cut, a byte flipped, a lying header or bad UTF-8 put in,
    replaced by noise or by a value nested far deeper than Python's recursion limit."""
    mutation = rng.choice(MUTATIONS)
    at = rng.randint(0, len(data))
    if mutation == "cut":
        return data[:at]
    if mutation == "flip" and data:
        at = min(at, len(data) - 1)
        return data[:at] + bytes([data[at] ^ rng.randint(1, 255)]) + data[at + 1 :]
    if mutation == "lie":
        return data[:at] + rng.choice(LIES) + data[at:]
    if mutation == "bad_utf8":
        return data[:at] + BAD_UTF8 + data[at:]
    if mutation == "bytes":
        return rng.randbytes(rng.randint(0, 400))
    if mutation == "deep":
        return nested(rng.randint(1, 100_000), fmt)
    return data


@st.composite
def payloads(draw: st.DrawFn, kind: Any, variants: int = 1) -> list[tuple[bytes, str | None]]:
    """``variants`` (bytes, declared encoding or None) from one generated value of ``kind``: each a cheap
    mutation of its encoding (generating the value is what costs; long runs send several per value)."""
    value = draw(messages(kind))
    fmt = draw(st.sampled_from(["msgpack", "json"]))
    rng = draw(st.randoms(use_true_random=False))
    try:
        data = msgspec.msgpack.encode(value) if fmt == "msgpack" else msgspec.json.encode(value)
    except (RecursionError, OverflowError, msgspec.EncodeError):
        data = rng.randbytes(200)  # not even encodable: noise instead
    return [(mutate(data, fmt, rng), rng.choice((codec.mime_of(fmt), *ENCODINGS))) for _ in range(variants)]

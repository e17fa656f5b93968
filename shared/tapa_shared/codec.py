"""Wire codecs: msgpack by default, JSON when the Zenoh encoding of a query says so.

Decoding never raises anything but ``TapaError`` with a code from ``ErrorCode``, so a
service can always turn bad input into an error reply and keep serving.
"""

from __future__ import annotations

import threading
from typing import Any, Literal, TypeVar

import msgspec

from .errors import ErrorCode, TapaError
from .schemas import SCHEMA_VERSION, ErrorReply

Format = Literal["msgpack", "json"]
T = TypeVar("T")

MSGPACK_ENCODING = "application/msgpack"
JSON_ENCODING = "application/json"

DEFAULT_MAX_BYTES = 1 << 20

_msgpack_encoder = msgspec.msgpack.Encoder()
_json_encoder = msgspec.json.Encoder()


class _Envelope(msgspec.Struct):
    v: int = SCHEMA_VERSION  # the key already names the API: a message without "v" is the current one


def format_of(encoding: str | None, payload: bytes = b"") -> Format:
    """Map a Zenoh encoding string to a wire format.

    No declared encoding (what generic Zenoh tools send) is msgpack unless the payload reads as a
    JSON object: a msgpack map never starts with ``{`` (0x7b is the integer 123 in msgpack).
    """
    text = (encoding or "").split(";")[0].strip().lower()
    if text in ("application/json", "text/json", "text/plain"):
        return "json"
    if text in ("", "zenoh/bytes"):
        return "json" if payload.lstrip()[:1] == b"{" else "msgpack"
    if text in ("application/msgpack", "application/x-msgpack"):
        return "msgpack"
    raise TapaError(
        ErrorCode.UNSUPPORTED_ENCODING,
        f"encoding {text!r} is not supported: send application/msgpack or application/json",
    )


def mime_of(fmt: Format) -> str:
    return JSON_ENCODING if fmt == "json" else MSGPACK_ENCODING


def encode(message: Any, fmt: Format = "msgpack") -> bytes:
    if fmt == "json":
        return _json_encoder.encode(message)
    return _msgpack_encoder.encode(message)


_decoders: dict[tuple[str, Any], Any] = {}
_decoders_lock = threading.Lock()


def _decoder(fmt: Format, kind: Any) -> Any:
    """One msgspec decoder per (format, type), built under a lock.

    msgspec builds a type's decoding information on its first use; four threads of the explorer doing so
    at once for the same reply type crashed the process (SIGSEGV in ``msgspec.msgpack.decode``, seen under
    load). A built decoder is safe to share between threads.
    """
    key = (fmt, kind)
    decoder = _decoders.get(key)
    if decoder is None:
        with _decoders_lock:
            decoder = _decoders.get(key)
            if decoder is None:
                module = msgspec.json if fmt == "json" else msgspec.msgpack
                decoder = _decoders[key] = module.Decoder(kind)
    return decoder


def decode(data: bytes, kind: type[T], fmt: Format = "msgpack", max_bytes: int = DEFAULT_MAX_BYTES) -> T:
    """Decode and validate ``data`` as ``kind`` (a Message class or a union of them)."""
    if len(data) > max_bytes:
        raise TapaError(
            ErrorCode.TOO_LARGE,
            f"payload of {len(data)} bytes is over the limit of {max_bytes} bytes",
            {"size": len(data), "limit": max_bytes},
        )
    try:
        envelope = _decoder(fmt, _Envelope).decode(data)
    except msgspec.ValidationError as exc:
        raise TapaError(ErrorCode.INVALID, f"message is not an object with an integer 'v': {exc}") from None
    except (msgspec.DecodeError, RecursionError, UnicodeDecodeError) as exc:
        raise TapaError(ErrorCode.MALFORMED, f"payload is not valid {fmt}: {_why(exc)}") from None
    if envelope.v != SCHEMA_VERSION:
        raise TapaError(
            ErrorCode.VERSION,
            f"schema version {envelope.v} is not supported; this service speaks v{SCHEMA_VERSION}",
            {"got": envelope.v, "want": SCHEMA_VERSION},
        )
    try:
        return _decoder(fmt, kind).decode(data)
    except msgspec.ValidationError as exc:
        raise TapaError(ErrorCode.INVALID, f"invalid message: {exc}") from None
    except (msgspec.DecodeError, RecursionError, UnicodeDecodeError) as exc:
        raise TapaError(ErrorCode.MALFORMED, f"payload is not valid {fmt}: {_why(exc)}") from None


def _why(exc: Exception) -> str:
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    if isinstance(exc, UnicodeDecodeError):
        return f"a string is not valid UTF-8 ({exc.reason} at byte {exc.start})"
    return str(exc)


def error_reply(error: TapaError) -> ErrorReply:
    return ErrorReply(code=str(error.code), message=error.message, details=error.details)


def decode_error(data: bytes, fmt: Format = "msgpack") -> TapaError:
    """Turn an error reply's payload back into a TapaError (tolerating garbage)."""
    try:
        reply = decode(data, ErrorReply, fmt, max_bytes=1 << 24)
    except TapaError as exc:
        return TapaError(ErrorCode.MALFORMED, f"unreadable error reply: {exc.message}")
    return TapaError(reply.code, reply.message, reply.details)

"""Error codes shared by every service: machine-readable code plus a human sentence."""

from __future__ import annotations

from enum import StrEnum


class ErrorCode(StrEnum):
    MALFORMED = "malformed"  # bytes are not msgpack/JSON
    INVALID = "invalid"  # decodes, but a field is missing, of the wrong type or out of range
    VERSION = "version_mismatch"  # schema version this service does not speak
    TOO_LARGE = "too_large"  # payload over the configured size limit
    UNSUPPORTED_ENCODING = "unsupported_encoding"
    UNKNOWN_SCENE = "unknown_scene"
    NOT_FOUND = "not_found"  # no such stored record (plan id, scene object list)
    UNKNOWN_ACTION = "unknown_action"
    UNREACHABLE = "unreachable"
    BAD_IMAGE = "bad_image"
    BAD_MODEL = "bad_model"
    UNAUTHORIZED = "unauthorized"  # missing or wrong credentials
    BUSY = "busy"  # bounded queue is full: retry later
    TIMEOUT = "timeout"  # a service did not answer in time
    UNAVAILABLE = "unavailable"  # no live service answers that key
    CANCELLED = "cancelled"  # the caller cancelled the request (tapa/cancel/<request id>, HTTP DELETE)
    FINISHED = "finished"  # the request already ended (done, failed): there is nothing to cancel
    INTERNAL = "internal"  # a bug: the service logged a traceback and keeps serving


class TapaError(Exception):
    """An error that travels: services raise it, the bus turns it into an error reply."""

    def __init__(self, code: ErrorCode | str, message: str, details: dict | None = None):
        super().__init__(message)
        self.code = ErrorCode(code) if code in ErrorCode._value2member_map_ else code
        self.message = message
        self.details = details or {}

    def __str__(self) -> str:
        return f"[{self.code}] {self.message}"

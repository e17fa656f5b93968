"""The codec alone under fuzzing: every request type of the key space, deep, broken and lying payloads.

``decode`` may only answer ``TapaError`` with an input code (or a message): no ``RecursionError``,
no ``UnicodeDecodeError``, nothing that a service would have to report as ``internal``.
"""

from __future__ import annotations

import msgspec
import pytest
from faulttest import INPUT_CODES, nested, payloads
from hypothesis import given, settings
from hypothesis import strategies as st

from tapa_shared import codec, keys, schemas
from tapa_shared.endpoint import Endpoint
from tapa_shared.errors import ErrorCode, TapaError


def _decode_error(data: bytes, kind=schemas.PlanRequest, **kw) -> TapaError:
    with pytest.raises(TapaError) as info:
        codec.decode(data, kind, **kw)
    return info.value


@pytest.mark.parametrize("endpoint", keys.ENDPOINTS, ids=lambda e: e.name)
def test_fuzzed_payloads_decode_or_get_an_input_code(endpoint: Endpoint):
    @settings(max_examples=50, deadline=None, derandomize=True)
    @given(batch=payloads(endpoint.request, variants=3))
    def one(batch: list[tuple[bytes, str | None]]) -> None:
        for data, encoding in batch:
            try:
                codec.decode(data, endpoint.request, codec.format_of(encoding, data))
            except TapaError as exc:
                assert str(exc.code) in INPUT_CODES, exc

    one()


@given(data=st.binary(max_size=2000))
@settings(max_examples=300)
def test_random_bytes_never_crash(data):
    try:
        codec.decode(data, schemas.GatewayPlanRequest)
    except TapaError as exc:
        assert exc.code in (ErrorCode.MALFORMED, ErrorCode.INVALID, ErrorCode.VERSION)


@given(
    value=st.recursive(
        st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.text(max_size=10),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
    )
)
def test_arbitrary_msgpack_values_are_rejected_with_a_code(value):
    data = msgspec.msgpack.encode(value)
    try:
        codec.decode(data, schemas.FrameRequest)
    except TapaError as exc:
        assert exc.code in (ErrorCode.INVALID, ErrorCode.VERSION)


@pytest.mark.parametrize("fmt", ["msgpack", "json"])
def test_deep_nesting_is_malformed_not_a_crash(fmt):
    # {"objects": [[[...]]]}: the envelope skips the field, the message decodes it.
    assert _decode_error(nested(100_000, fmt), fmt=fmt).code in (ErrorCode.MALFORMED, ErrorCode.INVALID)


def test_bad_utf8_in_a_msgpack_string_is_malformed():
    bad = b"\x82\xabinstruction\xa2\xff\xfe\xa7objects\x90"  # {"instruction": <2 bad bytes>, "objects": []}
    assert _decode_error(bad).code == ErrorCode.MALFORMED

"""Fuzzing every queryable over the bus and every HTTP operation, against a real stack.

Sized for ``make test`` by default; ``make fuzz`` runs the same tests long (``TAPA_FUZZ_EXAMPLES``
messages per queryable, ``TAPA_FUZZ_HTTP_EXAMPLES`` schemathesis examples per operation) and,
with ``TAPA_FUZZ_REPORT`` set, counts every outcome into that JSON file instead of stopping at
the first bad one.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from faulttest import NO_REPLY, ask, failed, key_of, payloads
from hypothesis import HealthCheck, Phase, given, settings

from tapa_shared import keys
from tapa_shared.endpoint import Endpoint
from tapatest import VENV_BIN

EXAMPLES = int(os.environ.get("TAPA_FUZZ_EXAMPLES", "60"))
# Messages sent per generated value (mutations of its encoding): generating is what costs, not sending.
VARIANTS = int(os.environ.get("TAPA_FUZZ_VARIANTS", "3"))
HTTP_EXAMPLES = int(os.environ.get("TAPA_FUZZ_HTTP_EXAMPLES", "5"))
# The coverage phase sends every boundary value, real work at the largest sizes: the long run only.
HTTP_PHASES = os.environ.get("TAPA_FUZZ_HTTP_PHASES", "examples,fuzzing,stateful")
REPORT = os.environ.get("TAPA_FUZZ_REPORT", "")
# Outcomes that are bugs: a handler that raised, a query nobody answered.
BAD = ("internal", NO_REPLY)
# Each message needs a round trip; a valid one (rare) starts real work, a plan at most a minute.
BUS_TIMEOUT_S = 600 + EXAMPLES * 2


@pytest.fixture(scope="module")
def report() -> Iterator[dict[str, Any]]:
    found: dict[str, Any] = {"bus": {}, "http": {}}
    yield found
    if REPORT:
        bus = found["bus"]
        found["totals"] = {
            "queryables": len(bus),
            "messages": sum(n for c in bus.values() for k, n in c.items() if k != "crashed"),
            "internal": sum(c.get("internal", 0) for c in bus.values()),
            "no_reply": sum(c.get(NO_REPLY, 0) for c in bus.values()),
            "crashes": sum(c.get("crashed", 0) for c in bus.values()),
            "http_requests": found["http"].get("requests", 0),
            "http_500": found["http"].get("status_500", 0),
            "http_failures": found["http"].get("failures", 0),
        }
        found["settings"] = {
            "messages_per_queryable": EXAMPLES,
            "messages_per_generated_value": VARIANTS,
            "http_examples_per_operation": HTTP_EXAMPLES,
        }
        Path(REPORT).parent.mkdir(parents=True, exist_ok=True)
        Path(REPORT).write_text(json.dumps(found, indent=2, sort_keys=True) + "\n")


@pytest.mark.timeout(BUS_TIMEOUT_S)
@pytest.mark.parametrize("endpoint", keys.ENDPOINTS, ids=lambda e: e.name)
def test_fuzzed_messages_are_answered_and_never_internal(fault_stack, fault_client, endpoint: Endpoint, report):
    key = key_of(endpoint, fault_client)
    outcomes: Counter[str] = Counter()

    # Long runs count (no shrinking, no stop at the first bad one); make test stops and shrinks.
    @settings(
        max_examples=-(-EXAMPLES // VARIANTS),
        deadline=None,
        database=None,
        derandomize=not REPORT,
        suppress_health_check=list(HealthCheck),
        phases=[Phase.generate] if REPORT else list(Phase),
    )
    @given(batch=payloads(endpoint.request, VARIANTS))
    def one(batch: list[tuple[bytes, str | None]]) -> None:
        for data, encoding in batch:
            outcome = ask(fault_client, key, data, encoding)
            outcomes[outcome] += 1
            assert REPORT or outcome not in BAD, f"{endpoint.name}: {outcome} for {data[:200]!r} ({encoding})"

    one()
    crashed = failed(fault_stack)
    outcomes["crashed"] += len(crashed)
    report["bus"][endpoint.name] = dict(outcomes)
    assert not crashed, f"processes died: {crashed}"
    assert not any(outcomes[b] for b in BAD), dict(outcomes)
    # The service still does its job: a well-formed query after the storm gets an answer, not silence.
    assert ask(fault_client, key, b"{}", "application/json") != NO_REPLY


@pytest.mark.timeout(900 + HTTP_EXAMPLES * 30)
def test_schemathesis_positive_and_negative_data_find_no_server_errors(fault_stack, tmp_path, report):
    har = tmp_path / "http.har"
    started = time.monotonic()
    out = subprocess.run(
        [
            str(VENV_BIN / "schemathesis"),
            "run",
            f"{fault_stack.url}/openapi.json",
            "--mode",
            "all",
            "--max-examples",
            str(HTTP_EXAMPLES),
            "--seed",
            "1",
            "--request-timeout",
            "120",
            "--phases",
            HTTP_PHASES,
            # Positive data is sent (--mode all), but a schema-valid request may rightly be a 422: rules across
            # fields or about the world (a scene or objects; a pose on free floor) are not in the schema, and
            # JSON Schema calls 3.0 an integer where msgspec reads integers strictly, so positive_data_acceptance
            # is not among the checks; nor are response times (wall clock) or the resource checks (they need
            # links the API does not declare).
            "--checks",
            "not_a_server_error,status_code_conformance,content_type_conformance,response_headers_conformance,"
            "response_schema_conformance,negative_data_rejection,missing_required_header,unsupported_method,"
            "allow_header_conformance",
            "--report",
            "har",
            "--report-har-path",
            str(har),
        ],
        capture_output=True,
        text=True,
        timeout=800 + HTTP_EXAMPLES * 30,
    )
    entries = json.loads(har.read_text())["log"]["entries"] if har.exists() else []
    statuses = Counter(e["response"]["status"] for e in entries)
    # 503 (a service busy or down) and 504 (it did not answer in time) are answers; any other 5xx is a bug.
    errors = [e for e in entries if e["response"]["status"] >= 500 and e["response"]["status"] not in (503, 504)]
    report["http"] = {
        "requests": len(entries),
        "status_500": len(errors),
        "statuses": {str(s): n for s, n in sorted(statuses.items())},
        "failures": 0 if out.returncode == 0 else 1,
        "seconds": round(time.monotonic() - started, 1),
        "summary": out.stdout[-3000:],
    }
    assert entries, out.stdout[-3000:] + out.stderr[-2000:]
    assert not errors, [(e["request"], e["response"]["content"]) for e in errors[:3]]
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]

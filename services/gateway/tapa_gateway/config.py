"""Gateway configuration (``[gateway]`` table, env ``TAPA_GATEWAY_<FIELD>``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class GatewayConfig:
    db_path: str = ".tapa/gateway.sqlite3"
    http_host: str = "127.0.0.1"
    http_port: int = 8080
    # When set, every HTTP request except /healthz and the web page needs "Authorization: Bearer <token>".
    api_token: str = ""
    workers: int = 4
    queue_size: int = 64
    # A scene's stored object list is reused for this long before exploring again (seconds; 0 = forever).
    objects_ttl_s: float = 0.0
    explore_timeout_s: float = 600.0
    plan_timeout_s: float = 120.0
    max_request_bytes: int = 256 * 1024

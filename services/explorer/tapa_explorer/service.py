"""``tapa/explorer/explore``: ExploreRequest -> Progress per view, then ExploreReply."""

from __future__ import annotations

import contextlib
import logging

from tapa_shared import keys
from tapa_shared.bus import Service
from tapa_shared.config import BusConfig
from tapa_shared.schemas import ExploreRequest

from .config import ExplorerConfig
from .engine import Explorer

log = logging.getLogger("tapa.explorer")


def serve(config: ExplorerConfig, bus: BusConfig) -> None:
    service = Service("explorer", bus, config.instance or None)
    explorer = Explorer(service.session, config)
    service.queryable(
        keys.EXPLORER_EXPLORE,
        ExploreRequest,
        lambda request, _key, emit: explorer.explore(request, emit),
        workers=config.workers,
        streaming=True,
    )
    try:
        service.run()
    finally:
        with contextlib.suppress(Exception):  # the session is already closed: nothing left to undeclare
            explorer.close()

"""``tapa/explorer/explore``: ExploreRequest -> Progress per view, then ExploreReply."""

from __future__ import annotations

from collections.abc import Callable

from tapa_shared import keys
from tapa_shared.bus import Service

from .config import ExplorerConfig
from .engine import Explorer


def build(service: Service, config: ExplorerConfig) -> Callable[[], None]:
    """Serve ``EXPLORER_EXPLORE``; the returned cleanup stops following the detectors' liveliness."""
    explorer = Explorer(service.session, config)
    service.serve(keys.EXPLORER_EXPLORE, explorer.explore, workers=config.workers)
    return explorer.close

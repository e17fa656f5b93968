"""TaPA simulator: the 120 iTHOR floor plans rendered on the CPU behind an AI2-THOR-shaped API.

``tapa_sim.Controller`` mirrors ``ai2thor.controller.Controller``; imported lazily so that the
CLI's light commands (``tapa-sim scenes``) never load the renderer.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Controller", "Event"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import controller

        return getattr(controller, name)
    raise AttributeError(f"module 'tapa_sim' has no attribute {name!r}")

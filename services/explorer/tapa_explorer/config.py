"""The explorer's typed config: TOML ``[explorer]`` plus ``TAPA_EXPLORER_<FIELD>`` overrides."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class ExplorerConfig:
    instance: str = ""  # id in the liveliness token; default <host>-<pid>
    workers: int = 2  # explorations served at once
    frame_workers: int = 4  # views in flight at once (sim render + detector) within one exploration
    encoding: str = "raw"  # RGB encoding asked of the sim: raw, png or jpeg
    fov: float = 90.0
    camera_height: float = 1.5  # eye height of the sim's agent, metres (to place detections in the room)
    depth: bool = True  # ask for depth so fusion can tell places apart (see fusion.py)
    sim_timeout_s: float = 30.0
    detect_timeout_s: float = 30.0
    wait_detectors_s: float = 30.0  # how long to wait for a live detector replica before failing
    max_attempts: int = 6  # per frame, over replicas, before the exploration fails
    max_views: int = 20000  # refuse explorations larger than this before any work starts

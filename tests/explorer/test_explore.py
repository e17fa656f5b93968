"""Explorations end to end: the explorer service and CLI against the real simulator and detector replicas."""

from __future__ import annotations

import json
import subprocess

import pytest

from tapa_shared import keys
from tapa_shared.bus import request, request_stream
from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.schemas import (
    ExploreParams,
    ExploreReply,
    ExploreRequest,
    ExploreStream,
    Progress,
    ReachableReply,
    ReachableRequest,
    TruthReply,
    TruthRequest,
)
from tapatest import VENV_BIN, bus_env


def _explore(session, scene: str, strategy: str = "blockwise", **params) -> tuple[list[Progress], ExploreReply]:
    message = ExploreRequest(scene=scene, strategy=strategy, params=ExploreParams(**params))
    items = list(request_stream(session, keys.EXPLORER_EXPLORE, message, ExploreStream, timeout=300))
    return [i for i in items if isinstance(i, Progress)], items[-1]


@pytest.mark.parametrize("scene", ["FloorPlan21", "FloorPlan223", "FloorPlan324", "FloorPlan425"])
def test_exact_blockwise_exploration_lists_only_objects_of_the_scene(stack, scene):
    progress, reply = _explore(stack, scene)
    assert isinstance(reply, ExploreReply)
    assert reply.backend == "exact"
    views = [p for p in progress if p.stage == "view"]
    assert len(views) == reply.n_images == len(reply.poses) == len(reply.views) == 6 * len(reply.points)
    assert sorted(p.done for p in views) == list(range(1, reply.n_images + 1))
    assert len({v.frame_id for v in reply.views}) == reply.n_images  # each frame once
    assert {v.replica for v in reply.views} <= {"xd1", "xd2"}
    reach = request(stack, keys.sim_reachable(scene), ReachableRequest(grid=0.75), ReachableReply).positions
    assert {(p.x, p.z) for p in reply.poses} <= {tuple(p) for p in reach}
    assert 1 <= reply.k <= 12 and len(reply.wcss) <= 12

    truth = request(stack, keys.sim_truth(scene), TruthRequest(), TruthReply)
    types = {o.object_type for o in truth.objects}
    names = [o.name for o in reply.objects]
    assert names and set(names) <= types  # exact perception: nothing that is not there
    assert set(reply.union) <= types
    assert len(names) >= 0.5 * len(types - {"Floor"})  # and a good share of what is there
    assert names == [o.name for o in sorted(reply.objects, key=lambda o: (-o.views, -o.best_score, o.name))]


def test_bad_requests_fail_before_any_work(stack):
    def code(scene="FloorPlan21", strategy="blockwise", **params) -> str:
        with pytest.raises(TapaError) as info:
            _explore(stack, scene, strategy, **params)
        return str(info.value.code)

    assert code(rotation=7) == ErrorCode.INVALID
    assert code(scene="FloorPlan999") == ErrorCode.UNKNOWN_SCENE
    for bad in ({"grid": 0.0}, {"ratio": 0.0}, {"ratio": 150.0}, {"rotation": 0}):
        with pytest.raises(TapaError) as info:  # schema bounds: the explorer rejects what the client may send
            request(stack, keys.EXPLORER_EXPLORE, _unchecked(bad), ExploreReply, timeout=30)
        assert info.value.code == ErrorCode.INVALID, bad
    # and it keeps serving
    _, reply = _explore(stack, "FloorPlan21", "centre", rotation=120)
    assert reply.n_images == 3


def _unchecked(params: dict):
    """An ExploreRequest whose params bypass the client-side constructor (msgspec does not validate on init)."""
    return ExploreRequest(scene="FloorPlan21", strategy="random", params=ExploreParams(**params))


def test_cli_explore_prints_objects_and_writes_views_and_contact_sheet(stack, router_endpoint, tmp_path):
    views, sheet = tmp_path / "views", tmp_path / "sheet.png"
    args = ["explore", "FloorPlan21", "--strategy", "random", "--ratio", "10", "--rotation", "90", "--seed", "1"]
    args += ["--json", "--save-views", str(views), "--contact-sheet", str(sheet)]
    env = bus_env(router_endpoint)
    out = subprocess.run([str(VENV_BIN / "tapa-explorer"), *args], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    reply = json.loads(out.stdout)
    assert reply["backend"] == "exact" and reply["n_images"] == 4 * len(reply["points"])
    assert len(list(views.glob("view_*.png"))) == reply["n_images"]
    assert len(json.loads((views / "views.json").read_text())) == reply["n_images"]
    assert sheet.stat().st_size > 10_000 and sheet.read_bytes()[:4] == b"\x89PNG"

    table = subprocess.run(
        [str(VENV_BIN / "tapa-explorer"), "explore", "FloorPlan21", "--strategy", "centre"],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert table.returncode == 0 and "object" in table.stdout and "views" in table.stdout
    usage = subprocess.run(
        [str(VENV_BIN / "tapa-explorer"), "explore", "FloorPlan21", "--rotation", "7"],
        capture_output=True, text=True, env=env, timeout=60,
    )  # fmt: skip
    assert usage.returncode == 2 and "divide 360" in usage.stderr

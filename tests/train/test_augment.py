"""Scene expansion: seeded, room-type-consistent, and blind to the validation and test floor plans."""

import json
import re

import pytest

from tapa_shared.ithor import split_of
from tapa_train import augment, expert, scenes
from tapatest import ROOT

# The benchmark's held-out task files: no training sample may come from their scenes or reuse their words.
HELD_OUT = (ROOT / "eval" / "tasks" / "validation.jsonl", ROOT / "eval" / "tasks" / "test.jsonl")


@pytest.fixture(scope="module")
def lists():
    return list(augment.expand(800, seed=0))


def test_training_split_is_the_papers_80_floor_plans():
    train = scenes.scenes("train")
    numbers = sorted(int(s.scene.removeprefix("FloorPlan")) for s in train)
    assert numbers == [*range(1, 21), *range(201, 221), *range(301, 321), *range(401, 421)]
    assert {split_of(s.scene) for s in train} == {"train"}
    assert split_of("FloorPlan21") == "val" and split_of("FloorPlan430") == "test"
    with pytest.raises(ValueError):
        split_of("FloorPlan31")


def test_seeded(lists):
    assert list(augment.expand(800, seed=0)) == lists
    other = list(augment.expand(800, seed=1))
    assert other != lists
    # variant 0 is the floor plan itself whatever the seed
    assert [x for x in other if x.key.endswith("/v000")] == [x for x in lists if x.key.endswith("/v000")]


def test_variants_differ_and_keys_are_unique(lists):
    assert len({x.key for x in lists}) == len(lists)
    assert len({x.objects for x in lists}) > 0.95 * len(lists)


def test_respects_room_types(lists):
    train = scenes.scenes("train")
    by_scene = {s.scene: s for s in train}
    pools = augment.room_pools(train)
    for lst in lists:
        allowed = scenes.placement_allowed(lst.room)
        base = set(by_scene[lst.scene].objects)
        assert lst.room == by_scene[lst.scene].room
        for t in set(lst.objects) - base:  # every swapped-in type is placeable in this room type
            assert allowed.get(t) and t in pools[lst.room], (lst.key, t)
    kitchens = [x for x in lists if x.room == "Kitchen"]
    assert kitchens and not any("Toilet" in x.objects or "Bed" in x.objects for x in kitchens)


def test_never_uses_validation_or_test_floor_plans(lists):
    assert {split_of(x.scene) for x in lists} == {"train"}
    train_types = {(s.room, t) for s in scenes.scenes("train") for t in s.objects}
    for lst in lists:  # nothing can come from a held-out plan: every type was seen in training plans
        assert all((lst.room, t) in train_types for t in lst.objects), lst.key


def _held_out_tasks() -> list[dict]:
    return [json.loads(line) for path in HELD_OUT for line in path.read_text().splitlines() if line.startswith("{")]


def _words(text: str) -> str:
    return re.sub(r"[^a-z ]+", "", text.lower()).strip()


def test_no_training_sample_comes_from_the_benchmark_scenes_or_phrasings(lists):
    tasks = _held_out_tasks()
    held_out_scenes = {t["scene"] for t in tasks}
    assert {split_of(s) for s in held_out_scenes} == {"val", "test"}  # the task files stay on held-out plans
    assert {t["scene"] for t in tasks if t["id"].startswith("test-")} == {
        f"FloorPlan{base + i}" for base in (0, 200, 300, 400) for i in range(26, 31)
    }
    assert not held_out_scenes & {s.scene for s in scenes.scenes("train")}
    assert not held_out_scenes & {x.scene for x in lists}
    samples = list(expert.generate(lists, per_list=3, seed=0))
    assert len(samples) > 2000 and not held_out_scenes & {s.scene for s in samples}
    test_words = {_words(t["instruction"]) for t in tasks if t["id"].startswith("test-")}
    assert not test_words & {_words(s.instruction) for s in samples}  # the test split's phrasings never train

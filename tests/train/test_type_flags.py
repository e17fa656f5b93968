"""The shared per-type flag table against procthor's metadata, where it comes from."""

from __future__ import annotations

from tapa_shared import ithor
from tapa_train import scenes


def test_the_flag_table_is_the_majority_over_every_floor_plan():
    counts: dict[str, dict[str, int]] = {}
    for group in ithor.ROOMS:
        for plan in scenes._metadata()[group.metadata_key]:
            for obj in plan:
                c = counts.setdefault(obj["objectType"], dict.fromkeys(("n", *ithor.FLAG_SETS), 0))
                c["n"] += 1
                for flag in ithor.FLAG_SETS:
                    c[flag] += bool(obj[flag])
    majority = {t: {f: 2 * c[f] >= c["n"] for f in ithor.FLAG_SETS} for t, c in counts.items()}
    assert set(majority) == set(ithor.OBJECT_TYPES)
    assert {t: ithor.type_flags(t) for t in ithor.OBJECT_TYPES} == majority


def test_the_types_that_start_open_are_those_every_floor_plan_starts_open():
    opened: dict[str, list[bool]] = {}
    for group in ithor.ROOMS:
        for plan in scenes._metadata()[group.metadata_key]:
            for obj in plan:
                if obj["openable"]:
                    opened.setdefault(obj["objectType"], []).append(bool(obj["isOpen"]))
    assert ithor.OPEN_AT_START == {t for t, states in opened.items() if 2 * sum(states) > len(states)}


def test_a_type_ithor_does_not_have_has_no_flags():
    assert ithor.type_flags("Unicorn") is None
    assert ithor.type_flags("Chair") == {
        "pickupable": False, "openable": False, "toggleable": False, "sliceable": False, "receptacle": True,
    }  # fmt: skip

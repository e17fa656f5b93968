"""The expert generator: every sample it emits is accepted by TaPA-Bench's judge for its list."""

import random
import string

import pytest

from tapa_shared import ithor
from tapa_shared.ithor import ROOM_TYPES
from tapa_shared.plans import parse_plan
from tapa_train import augment, expert, filters, judging
from tapa_train.families import CLOSABLE_FOR, FAMILIES, OPENABLE, PRESS_SWITCHES, ROTARY, SLICEABLE, SMALL, SURFACES


@pytest.fixture(scope="module")
def samples():
    lists = list(augment.expand(6400, seed=0))
    picked = random.Random(0).sample(lists, 300)  # every room type, many variants
    return list(expert.generate(picked, per_list=3, seed=0))


def test_every_sample_passes_the_judge(samples):
    assert len(samples) > 600
    for s in samples:
        ok, why = judging.accepts(s)
        assert ok, (s.key, s.instruction, s.output, why)
        assert s.goal, s.key  # expert samples are judged on their goal, not only executability


def test_plans_name_only_listed_objects(samples):
    for s in samples:
        parsed = parse_plan(s.output, s.objects)
        assert not parsed.unknown_targets and parsed.done, s.key
        assert all(t in s.objects or t == "person" for st in s.steps for t in st.targets), s.key


def test_covers_every_room_and_many_families(samples):
    assert {s.room for s in samples} == set(ROOM_TYPES)
    families = {f for s in samples for f in s.family.split("+")}
    assert len(families) >= 25
    assert any("+" in s.family for s in samples)  # compound instructions
    assert any(s.instruction.endswith("?") for s in samples)  # questions and requests, not only commands


def test_deterministic(samples):
    lists = random.Random(0).sample(list(augment.expand(6400, seed=0)), 300)
    assert list(expert.generate(lists, per_list=3, seed=0)) == samples


def test_phrasings_only_use_required_roles():
    for fam in FAMILIES:
        for text in fam.phrasings:
            fields = {f for _, f, _, _ in string.Formatter().parse(text) if f}
            assert fields <= set(fam.roles), (fam.name, text)


def test_object_classes_match_the_metadata_flags():
    flags = {t: ithor.type_flags(t) for t in ithor.OBJECT_TYPES}
    assert all(flags[t]["pickupable"] for t in SMALL)
    assert all(flags[t]["receptacle"] for t in (*SURFACES, *CLOSABLE_FOR))
    assert all(flags[t]["openable"] for t in OPENABLE)
    assert all(flags[t]["toggleable"] for t in (*PRESS_SWITCHES, *ROTARY))
    assert all(flags[t]["sliceable"] for t in SLICEABLE)


def test_filter_counts_each_rule():
    lst = next(x for x in augment.expand(80, seed=0) if x.room == "Kitchen")
    good = next(expert.generate([lst], per_list=1, seed=0))
    hallucinated = good.__copy__()
    hallucinated.key += "/h"
    hallucinated.output = "Step 1. Grasp the unicorn (Target: unicorn)\nDone"
    counterfactual = good.__copy__()
    counterfactual.key += "/c"
    counterfactual.instruction = "Something else."
    counterfactual.output = "Step 1. Grasp the counter top (Target: counter top)\nDone"
    too_long = good.__copy__()
    too_long.key += "/l"
    too_long.instruction = "A long one."
    too_long.output = "\n".join(f"Step {i}. Move to the fridge (Target: fridge)" for i in range(1, 18)) + "\nDone"
    malformed = good.__copy__()
    malformed.key += "/m"
    malformed.output = "I cannot help with that."
    report = filters.Report()
    kept = list(filters.run([good, hallucinated, counterfactual, too_long, malformed, good], report))
    assert kept == [good]
    assert report.dropped == {
        "malformed": 1,
        "too_long": 1,
        "targets_not_in_list": 1,
        "judge_rejected": 1,
        "duplicate": 1,
    }
    assert report.seen == 6 and report.kept == 1

"""The expert generator: every sample it emits is accepted by TaPA-Bench's judge for its list."""

import random
import re
import string

import pytest

from tapa_shared import ithor
from tapa_shared.ithor import ROOM_TYPES
from tapa_shared.plans import parse_plan, render_objects
from tapa_train import augment, expert, families, filters, judging
from tapa_train.families import CLOSABLE_FOR, FAMILIES, OPENABLE, PRESS_SWITCHES, ROTARY, SLICEABLE, SMALL, SURFACES
from tapa_train.scenes import scenes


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


GOOD_FAMILY = """
[[family]]
name = "switch_on"
rooms = ["Kitchen"]
roles.dev = ["PRESS_SWITCHES", "Faucet"]
plan = [["move_to", "dev"], ["switch", "dev", true], ["goal", "on", "dev"]]
phrasings = ["Turn on the {dev}."]
"""


def test_a_family_is_data_and_its_plan_is_builder_calls():
    (fam,) = families.parse(GOOD_FAMILY)
    assert fam.roles == {"dev": (*PRESS_SWITCHES, "Faucet")} and fam.rooms == ("Kitchen",) and fam.weight == 1.0
    p = families.PlanBuilder({"dev": "Faucet"}, random.Random(0))
    fam.build(p)
    assert [s.text for s in p.steps] == ["Move to the faucet", "Rotate the handle of the faucet to turn it on"]
    assert p.goals == [["on", "Faucet"]]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (('rooms = ["Kitchen"]', 'rooms = ["Kitchn"]'), 'rooms must be "all" or some of'),
        (('"Faucet"]', '"Tap"]'), "'Tap' is neither an object type nor a class"),
        (('"PRESS_SWITCHES", "Faucet"', ""), "a role with no types can never be bound"),
        (('"move_to"', '"walk_to"'), "no plan call 'walk_to'"),
        (('["goal", "on", "dev"]', '["goal", "on", "lamp"]'), "its plan does not run: KeyError"),
        (('["switch", "dev", true]', '["switch", "dev"]'), "its plan does not run: TypeError"),
        (('rooms = ["Kitchen"]', 'rooms = ["Kitchen"]\nweigth = 2.0'), "unknown keys: weigth"),
        (("phrasings = ", "phrasing = "), "missing keys: phrasings"),
        (('rooms = ["Kitchen"]', 'rooms = ["Kitchen"]\nfit_in = "dest"'), "fit_in 'dest' is not one of"),
    ],
)
def test_a_family_that_cannot_work_is_refused_by_name(change, message):
    with pytest.raises(families.FamilyError, match=f"^families.toml, family 'switch_on': .*{re.escape(message)}"):
        families.parse(GOOD_FAMILY.replace(*change))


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


# --- data that teaches generalization (#15.2) ------------------------------------------------


@pytest.fixture(scope="module")
def some_lists():
    return random.Random(7).sample(list(augment.expand(6400, seed=0)), 200)


def test_every_family_has_at_least_eight_phrasings():
    for fam in FAMILIES:
        assert len(set(fam.phrasings)) >= 8, (fam.name, len(fam.phrasings))


def test_dress_is_seeded_and_varied():
    texts = [expert.dress("Turn on the TV.", random.Random(i), share=1.0) for i in range(200)]
    assert texts == [expert.dress("Turn on the TV.", random.Random(i), share=1.0) for i in range(200)]
    assert len(set(texts)) > 60
    assert any(t.startswith(("Could you", "Would you", "Can you")) and t.endswith("?") for t in texts)
    assert any(t[-1] not in ".?!" for t in texts) and any(t == t.lower() for t in texts)
    assert all("turn on the tv" in t.casefold() for t in texts)  # the request itself is kept
    assert expert.dress("Turn on the TV.", random.Random(0), share=0.0) == "Turn on the TV."


def test_aliases_the_judge_resolves():
    from tapa_eval.aliases import ALIASES

    names = expert.colloquial()
    for typ, said in (("Faucet", "tap"), ("Sofa", "couch"), ("CellPhone", "cellphone"), ("Television", "TV")):
        assert said in names[typ]
    for typ, aliases in names.items():
        for alias in aliases:
            assert ALIASES[alias.casefold()][0] == typ


def test_three_part_compound_is_accepted_by_the_judge():
    by_name = {f.name: f for f in FAMILIES}
    lst = augment.ObjectList(
        key="FloorPlan1/v999", scene="FloorPlan1", room="Kitchen",
        objects=("Apple", "CounterTop", "Fridge", "LightSwitch", "Mug", "Sink"),
    )  # fmt: skip
    made = 0
    for seed in range(30):
        fams = [by_name["put_away"], by_name["switch_on"], by_name["bring"]]
        s = expert.compound_for(fams, lst, seed)
        assert s is not None
        assert s.family == "put_away+switch_on+bring"
        ok, why = judging.accepts(s)
        assert ok, (s.instruction, s.output, why)
        predicates = [g[0] for g in s.goal]
        # every sub-goal, in the parts' order: put away (placed, closed), switch on (on), bring (delivered)
        assert predicates[:2] == ["placed", "closed"] and predicates[2] == "on" and predicates[-1] == "delivered"
        actions = [st.action for st in s.steps]
        assert actions[-1] == "Release" and "Push" in actions[: actions.index("Release")]
        made += 1
    assert made == 30


def test_compounds_join_in_varied_ways_and_pass_the_judge(some_lists):
    mix = expert.Mix(compound_share=1.0, three_part_share=0.5, perception_share=0.0)
    compounds = [s for s in expert.generate(some_lists, per_list=1, seed=0, mix=mix) if "+" in s.family]
    assert len(compounds) > 150
    assert sum(s.family.count("+") == 2 for s in compounds) > 40
    for s in compounds:
        ok, why = judging.accepts(s)
        assert ok, (s.key, s.instruction, s.output, why)
    text = " ".join(s.instruction for s in compounds)
    for joiner in (" and ", ", then ", "First ", "After that, ", "; also ", "before you ", ". "):
        assert joiner in text, joiner


def test_perception_lists_keep_needed_objects_and_plans_ignore_false_positives(some_lists):
    mix = expert.Mix(perception_share=1.0)
    originals = {lst.key: lst for lst in some_lists}
    dropped = added = shuffled = 0
    for s in expert.generate(some_lists, per_list=3, seed=0, mix=mix):
        lst = originals[s.key.rsplit("/", 1)[0]]
        objects, original = set(s.objects), set(lst.objects)
        targets = {t for st in s.steps for t in st.targets} - {"person"}
        goal_args = {a for g in s.goal for arg in g[1:] for a in ([arg] if isinstance(arg, str) else arg)}
        assert targets <= objects and targets <= original, s.key  # nothing needed dropped, no false positive used
        assert all(any(a in objects for a in ([arg] if isinstance(arg, str) else arg)) for g in s.goal for arg in g[1:])
        assert not (objects - original) & (targets | goal_args), s.key
        assert s.input == render_objects(s.objects)
        assert len(s.objects) == len(objects)
        dropped += bool(original - objects)
        added += bool(objects - original)
        shuffled += s.objects != sorted(s.objects)
        ok, why = judging.accepts(s)
        assert ok, (s.key, why)
    assert dropped > 100 and added > 100 and shuffled > 300


def test_perception_false_positives_are_plausible_for_the_room(some_lists):
    pools = augment.room_pools(scenes("train"))
    for s in expert.generate(some_lists, per_list=3, seed=0, mix=expert.Mix(perception_share=1.0)):
        lst = next(x for x in some_lists if s.key.startswith(x.key + "/"))
        assert set(s.objects) - set(lst.objects) <= set(pools[s.room])


def test_shares_are_honoured(some_lists):
    none = list(expert.generate(some_lists, per_list=3, seed=0, mix=expert.Mix(compound_share=0, perception_share=0)))
    assert not any("+" in s.family for s in none)
    originals = {lst.key: lst.objects for lst in some_lists}
    assert all(tuple(s.objects) == originals[s.key.rsplit("/", 1)[0]] for s in none)
    plain = expert.Mix(compound_share=1.0, three_part_share=0.0, dress_share=0.0, alias_share=0.0)
    two = list(expert.generate(some_lists, per_list=3, seed=0, mix=plain))
    assert all(s.family.count("+") <= 1 for s in two) and sum("+" in s.family for s in two) > 150
    default = list(expert.generate(some_lists, per_list=3, seed=0))
    lists_with_compound = {s.key.rsplit("/", 1)[0] for s in default if "+" in s.family}
    assert 0.2 < len(lists_with_compound) / len(some_lists) < 0.5
    perceived = sum(tuple(s.objects) != originals[s.key.rsplit("/", 1)[0]] for s in default)
    assert 0.15 < perceived / len(default) < 0.45


def test_generation_with_a_mix_is_deterministic(some_lists):
    mix = expert.Mix(compound_share=0.5, three_part_share=0.5, perception_share=0.5)
    a = list(expert.generate(some_lists[:80], per_list=3, seed=4, mix=mix))
    assert a == list(expert.generate(some_lists[:80], per_list=3, seed=4, mix=mix))
    assert a != list(expert.generate(some_lists[:80], per_list=3, seed=5, mix=mix))


def test_recipe_carries_the_mix(monkeypatch):
    from tapa_train import recipe

    data = recipe.load("default").data
    assert data.mix() == expert.Mix(
        compound_share=0.6, three_part_share=0.25, perception_share=0.3, dress_share=0.6, alias_share=0.35
    )
    monkeypatch.setenv("TAPA_DATA_PERCEPTION_SHARE", "0.5")
    assert recipe.load("default").data.mix().perception_share == 0.5
    assert recipe.DataConfig().mix() == expert.DEFAULT_MIX


def test_composable_families_end_with_free_hands():
    lists = random.Random(11).sample(list(augment.expand(6400, seed=0)), 400)
    for fam in (f for f in FAMILIES if f.composable):
        for lst in lists:
            if lst.room in fam.rooms and (s := expert.sample_for(fam, lst, 0)) is not None:
                held: set[str] = set()
                for st in s.steps:
                    if st.action == "Grasp":
                        held.add(st.targets[0])
                    elif st.action in ("Place", "Release"):
                        held.discard(st.targets[0])
                assert not held, (fam.name, s.output)
                break

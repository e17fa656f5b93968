"""The detector's synonym table and the judge's alias table: independent, and different only where reviewed.

The detector's ``SYNONYMS`` names the one type a detector's word most likely is; the judge's
``ALIASES`` (TaPA-Bench) lists every type a written word may fairly mean. They must never be
merged or copied into each other (the judge would inherit the detector's mistakes), so a word
both tables know may map differently in each; every such word is listed here with why.
"""

from __future__ import annotations

import ast
import inspect

import tapa_detector.labels
import tapa_eval.aliases
from tapa_detector.labels import SYNONYMS
from tapa_eval.aliases import ALIASES

# Words on which the two tables differ, each reviewed: detector (narrow) vs judge (wide).
REVIEWED: dict[str, str] = {
    "armchair": "a seen armchair is an ArmChair; a written one may be any chair the room has",
    "bath": "the detector boxes the Bathtub; a plan puts things into its BathtubBasin",
    "bathtub": "the detector boxes the Bathtub; a plan puts things into its BathtubBasin",
    "tub": "the detector boxes the Bathtub; a plan puts things into its BathtubBasin",
    "bookshelf": "same types: a detector's bookshelf box is the whole ShelvingUnit, a plan's the Shelf",
    "burner": "a box is never a knob; a plan may 'turn on the burner' with its StoveKnob",
    "computer": "same types: a detector's computer is mostly a Desktop, a writer's mostly a Laptop",
    "curtain": "a seen curtain is Curtains; a written one may mean the Blinds",
    "glass": "a seen glass (no handle) is a Cup; a written one may be either drinking vessel",
    "wine glass": "a seen wine glass is a Cup; a written one may be either drinking vessel",
    "oven": "a box called oven is the StoveBurner; a plan may heat in the Microwave or use a knob",
    "saucepan": "a seen saucepan is a Pot; a written one may be a Pan",
    "shower": "a seen shower is the ShowerHead; a written one may be its door or curtain",
    "soap": "a seen soap is a SoapBar; a written one may be the SoapBottle",
    "stove": "a box called stove is the StoveBurner; a plan may press its StoveKnob",
    "table": "a seen table is a table; a plan's 'the table' in a kitchen may be the CounterTop",
    "wine": "a seen wine is a WineBottle; a written one may be any Bottle",
}


def test_the_tables_differ_exactly_on_the_reviewed_words():
    shared = set(SYNONYMS) & set(ALIASES)
    differ = {word for word in shared if SYNONYMS[word] != ALIASES[word]}
    new = sorted(differ - set(REVIEWED))
    gone = sorted(set(REVIEWED) - differ)
    assert not new, f"the tables now differ on {new}: fix the wrong one, or review and add it to REVIEWED"
    assert not gone, f"the tables now agree on (or no longer share) {gone}: take it out of REVIEWED"


def _imports(module) -> set[str]:
    tree = ast.parse(inspect.getsource(module))
    found = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    return found | {node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}


def test_neither_table_is_derived_from_the_other():
    assert not any(name.startswith("tapa_eval") for name in _imports(tapa_detector.labels))
    assert not any(name.startswith("tapa_detector") for name in _imports(tapa_eval.aliases))

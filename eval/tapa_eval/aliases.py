"""Which scene objects a written name may mean: the judge's alias table of TaPA-Bench.

The paper's judges counted a target as hallucinated only when nothing in the room could be
meant by it: "mug" and "cup" stand for each other (a hallucination only if neither exists),
and "trash can lid" is a part of the GarbageCan. ``resolve`` turns a written name into the
ordered AI2-THOR types it may mean; the executor then keeps the first type the scene has that
suits the action (a "stove" is a StoveBurner to place a pan on, a StoveKnob to press).

Resolution, in order (each lookup is case-, space-, article- and plural-insensitive, via
``tapa_shared.plans.resolve_name``):

1. the whole name: an alias phrase (``ALIASES``), an AI2-THOR type (``KNOWN_TYPES``) in type or
   natural words, a person word (hand-over target) or a substance ("water", "coffee": what a
   container holds); neither of the last two is ever a hallucination;
2. ``X of Y`` ("bottle of wine", "slice of bread"): ``Y X``, then ``X``, then ``Y``;
3. a part or piece (``PART_WORDS``: "trash can lid", "fridge door", "bread slice"): the rest;
4. the head noun: leading words dropped one at a time ("kitchen counter" -> "counter",
   "TV remote control" -> "remote control").

A name that resolves to no type at all, or only to types the scene does not have, is a
hallucination.

The detector has a synonym table of its own (``tapa_detector.labels.SYNONYMS``), and the two are
independent on purpose: the judge must not inherit the detector's mistakes, or a wrong mapping
there would become the benchmark's rule for what a plan may call an object. They answer
different questions: the detector's names the single type a detector's word most likely is
(narrow: a "glass" is a Cup); this one accepts every type a planner's written word may fairly
mean (wide: a "glass" is a Cup or a Mug). Neither imports the other;
``tests/detector/test_label_tables.py`` keeps the reviewed list of words on which they differ,
so a new difference is a decision, not an accident.
"""

from __future__ import annotations

import functools
import re

from tapa_shared.actions import Resolution
from tapa_shared.ithor import OBJECT_TYPES as KNOWN_TYPES
from tapa_shared.plans import PERSON, natural_name, resolve_name

# Synonym phrase -> the types it may mean, best first. An entry for a type's own natural name
# ("mug", "cup") widens that type too; every other type means only itself. Never copied from the
# detector's table (see the module docstring).
ALIASES: dict[str, tuple[str, ...]] = {
    # drinking vessels and bottles (the paper: mug ~ cup)
    "mug": ("Mug", "Cup"),
    "cup": ("Cup", "Mug"),
    "coffee mug": ("Mug", "Cup"),
    "coffee cup": ("Mug", "Cup"),
    "tea cup": ("Cup", "Mug"),
    "glass": ("Cup", "Mug"),
    "wine glass": ("Cup", "Mug"),
    "drinking glass": ("Cup", "Mug"),
    "tumbler": ("Cup", "Mug"),
    "wine": ("WineBottle", "Bottle"),
    "wine bottle": ("WineBottle", "Bottle"),
    "bottle": ("Bottle", "WineBottle"),
    "water bottle": ("Bottle", "WineBottle"),
    "coffee maker": ("CoffeeMachine",),
    "espresso machine": ("CoffeeMachine",),
    # kitchen
    "fridge": ("Fridge",),
    "refrigerator": ("Fridge",),
    "freezer": ("Fridge",),
    "microwave oven": ("Microwave",),
    "stove": ("StoveBurner", "StoveKnob"),
    "stove top": ("StoveBurner", "StoveKnob"),
    "cooker": ("StoveBurner", "StoveKnob"),
    "hob": ("StoveBurner", "StoveKnob"),
    "burner": ("StoveBurner", "StoveKnob"),
    "stove burner": ("StoveBurner", "StoveKnob"),
    "oven": ("StoveBurner", "StoveKnob", "Microwave"),
    "knob": ("StoveKnob",),
    "sink": ("SinkBasin", "Sink"),
    "kitchen sink": ("SinkBasin", "Sink"),
    "basin": ("SinkBasin", "Sink", "BathtubBasin"),
    "washbasin": ("SinkBasin", "Sink"),
    "tap": ("Faucet",),
    "counter": ("CounterTop",),
    "kitchen counter": ("CounterTop",),
    "countertop": ("CounterTop",),
    "worktop": ("CounterTop",),
    "knife": ("Knife", "ButterKnife"),
    "knives": ("Knife", "ButterKnife"),
    "kitchen knife": ("Knife", "ButterKnife"),
    "butter knife": ("ButterKnife", "Knife"),
    "frying pan": ("Pan",),
    "skillet": ("Pan",),
    "pot": ("Pot", "Kettle"),
    "saucepan": ("Pot", "Pan"),
    "cooking pot": ("Pot",),
    "kettle": ("Kettle", "Pot"),
    "teapot": ("Kettle",),
    "plate": ("Plate", "Bowl"),
    "dish": ("Plate", "Bowl"),
    "bowl": ("Bowl", "Plate"),
    "spoon": ("Spoon", "Ladle"),
    "salt": ("SaltShaker",),
    "pepper": ("PepperShaker",),
    "foil": ("AluminumFoil",),
    "paper towel": ("PaperTowelRoll",),
    "kitchen roll": ("PaperTowelRoll",),
    "loaf": ("Bread",),
    "toast": ("Bread",),
    "salad": ("Lettuce",),
    "sponge": ("DishSponge",),
    # furniture
    "table": ("DiningTable", "CoffeeTable", "SideTable", "Desk", "CounterTop"),
    "kitchen table": ("DiningTable", "CounterTop"),
    "nightstand": ("SideTable",),
    "night stand": ("SideTable",),
    "bedside table": ("SideTable",),
    "end table": ("SideTable",),
    "couch": ("Sofa",),
    "settee": ("Sofa",),
    "chair": ("Chair", "ArmChair", "Stool"),
    "armchair": ("ArmChair", "Chair"),
    "stool": ("Stool", "Footstool", "Chair"),
    "cupboard": ("Cabinet",),
    "chest of drawers": ("Dresser",),
    "shelf": ("Shelf", "ShelvingUnit"),
    "shelves": ("Shelf", "ShelvingUnit"),
    "bookshelf": ("Shelf", "ShelvingUnit"),
    "book shelf": ("Shelf", "ShelvingUnit"),
    "bookcase": ("ShelvingUnit", "Shelf"),
    "tv stand": ("TVStand",),
    "tv table": ("TVStand",),
    "cushion": ("Pillow",),
    "curtain": ("Curtains", "Blinds"),
    "curtains": ("Curtains", "Blinds"),
    "drapes": ("Curtains",),
    "blinds": ("Blinds", "Curtains"),
    # electronics and lights
    "tv": ("Television",),
    "television set": ("Television",),
    "tv set": ("Television",),
    "telly": ("Television",),
    "remote": ("RemoteControl",),
    "tv remote": ("RemoteControl",),
    "remote controller": ("RemoteControl",),
    "light": ("LightSwitch", "FloorLamp", "DeskLamp"),
    "lights": ("LightSwitch", "FloorLamp", "DeskLamp"),
    "ceiling light": ("LightSwitch",),
    "room light": ("LightSwitch",),
    "lamp": ("FloorLamp", "DeskLamp"),
    "table lamp": ("DeskLamp", "FloorLamp"),
    "reading lamp": ("DeskLamp", "FloorLamp"),
    "standing lamp": ("FloorLamp", "DeskLamp"),
    "phone": ("CellPhone",),
    "mobile phone": ("CellPhone",),
    "smartphone": ("CellPhone",),
    "cellphone": ("CellPhone",),
    "computer": ("Laptop", "Desktop"),
    "notebook computer": ("Laptop",),
    "pc": ("Desktop", "Laptop"),
    "clock": ("AlarmClock",),
    "alarm": ("AlarmClock",),
    "disc": ("CD",),
    "compact disc": ("CD",),
    "vacuum": ("VacuumCleaner",),
    "hoover": ("VacuumCleaner",),
    # small things
    "pen": ("Pen", "Pencil"),
    "pencil": ("Pencil", "Pen"),
    "key": ("KeyChain",),
    "keys": ("KeyChain",),
    "card": ("CreditCard",),
    "bank card": ("CreditCard",),
    "novel": ("Book",),
    "magazine": ("Newspaper", "Book"),
    "paper": ("Newspaper",),
    "plant": ("HousePlant",),
    "potted plant": ("HousePlant",),
    "flower": ("HousePlant", "Vase"),
    "flowers": ("HousePlant", "Vase"),
    "picture": ("Painting", "Poster"),
    "poster": ("Poster", "Painting"),
    "painting": ("Painting", "Poster"),
    "sculpture": ("Statue",),
    "figurine": ("Statue",),
    "teddy": ("TeddyBear",),
    "stuffed animal": ("TeddyBear",),
    "toy": ("TeddyBear",),
    "bat": ("BaseballBat",),
    "racket": ("TennisRacket",),
    "wristwatch": ("Watch",),
    "pet bed": ("DogBed",),
    "cardboard box": ("Box",),
    "tissue": ("TissueBox", "ToiletPaper"),
    "tissues": ("TissueBox", "ToiletPaper"),
    "box of tissues": ("TissueBox",),
    "ball": ("BasketBall",),
    "basketball": ("BasketBall",),
    "weight": ("Dumbbell",),
    "hamper": ("LaundryHamper",),
    "laundry basket": ("LaundryHamper",),
    # bathroom and cleaning
    "trash can": ("GarbageCan",),
    "trash": ("GarbageCan",),
    "trash bin": ("GarbageCan",),
    "bin": ("GarbageCan",),
    "dustbin": ("GarbageCan",),
    "garbage": ("GarbageCan",),
    "garbage bin": ("GarbageCan",),
    "rubbish bin": ("GarbageCan",),
    "waste basket": ("GarbageCan",),
    "wastebasket": ("GarbageCan",),
    "trash bag": ("GarbageBag",),
    "bin bag": ("GarbageBag",),
    "bathtub": ("BathtubBasin", "Bathtub"),
    "tub": ("BathtubBasin", "Bathtub"),
    "bath": ("BathtubBasin", "Bathtub"),
    "shower": ("ShowerHead", "ShowerDoor", "ShowerCurtain"),
    "toilet roll": ("ToiletPaper",),
    "toilet tissue": ("ToiletPaper",),
    "toilet paper holder": ("ToiletPaperHanger",),
    "toilet roll holder": ("ToiletPaperHanger",),
    "towel": ("Towel", "HandTowel"),
    "hand towel": ("HandTowel", "Towel"),
    "bath towel": ("Towel", "HandTowel"),
    "towel rack": ("TowelHolder", "HandTowelHolder"),
    "towel rail": ("TowelHolder", "HandTowelHolder"),
    "soap": ("SoapBar", "SoapBottle"),
    "bar of soap": ("SoapBar",),
    "hand soap": ("SoapBottle", "SoapBar"),
    "liquid soap": ("SoapBottle",),
    "soap dispenser": ("SoapBottle",),
    "shampoo": ("SoapBottle",),
    "brush": ("ScrubBrush",),
    "toilet brush": ("ScrubBrush",),
    "cleaning spray": ("SprayBottle",),
    "spray": ("SprayBottle",),
    "cleaner": ("SprayBottle",),
    "rag": ("Cloth",),
    "washcloth": ("Cloth",),
    "ground": ("Floor",),
}

# Words for the person the agent hands things to: a target, never a hallucination.
PERSON_NOUNS: tuple[str, ...] = (PERSON, "user", "human", "owner", "guest", "people")
# Pronouns count as the person only inside a Target clause (in prose they are too common).
PERSON_PRONOUNS: frozenset[str] = frozenset({"you", "me", "him", "her", "them", "yourself", "myself"})
# What a container holds rather than an object ("Pour water into the pot"): never a hallucination,
# never acted on; the container is what the step moves.
SUBSTANCES: tuple[str, ...] = ("water", "coffee", "tea", "milk", "juice", "liquid", "soup")

# A trailing word that names a part or a piece of the object before it.
PART_WORDS: frozenset[str] = frozenset(
    {
        "lid", "cover", "handle", "handles", "door", "doors", "button", "buttons", "switch", "screen",
        "display", "cord", "plug", "top", "surface", "seat", "tank", "base", "edge", "side", "front",
        "inside", "interior", "compartment", "tray", "rack", "shelf", "shelves", "drawer", "lever", "dial",
        "panel", "keyboard", "cap", "spout", "rim", "bottom", "corner", "slice", "slices", "piece",
        "pieces", "half", "halves", "sliced", "cracked", "set", "unit",
    }
)  # fmt: skip
# "X of Y" where X is a measure of Y ("slice of bread"): the object is Y.
MEASURE_WORDS: frozenset[str] = frozenset({"slice", "slices", "piece", "pieces", "loaf", "bit", "chunk", "half"})

_ALIAS_KEY = {re.sub(r"[\s_\-]+", "", k.casefold()): v for k, v in ALIASES.items()}
_VOCABULARY: tuple[str, ...] = (*ALIASES, *KNOWN_TYPES, *PERSON_NOUNS, *SUBSTANCES)
_WORD = re.compile(r"[a-z0-9]+")


def vocabulary() -> tuple[str, ...]:
    """Every name the judge knows (aliases, types, person nouns, substances): what it parses plans with."""
    return _VOCABULARY


def types_of(entry: str) -> tuple[str, ...]:
    """The types a vocabulary entry (alias phrase or AI2-THOR type) stands for."""
    key = re.sub(r"[\s_\-]+", "", natural_name(entry).casefold())
    if key in _ALIAS_KEY:
        return _ALIAS_KEY[key]
    return (entry,) if entry in KNOWN_TYPES else ()


def _lookup(text: str) -> Resolution | None:
    if text.casefold() in PERSON_PRONOUNS:
        return Resolution(text, person=True)
    hit = resolve_name(text, _VOCABULARY)
    if hit is None:
        return None
    if hit in PERSON_NOUNS:
        return Resolution(text, person=True)
    if hit in SUBSTANCES:
        return Resolution(text, substance=True)
    return Resolution(text, types_of(hit))


def _resolve_words(words: list[str]) -> Resolution | None:
    if not words:
        return None
    found = _lookup(" ".join(words))
    if found:
        return found
    if "of" in words[1:-1]:
        i = words.index("of", 1)
        head, tail = words[:i], words[i + 1 :]
        tries = [tail] if " ".join(head) in MEASURE_WORDS else [tail + head, head, tail]
        for attempt in tries:
            found = _resolve_words(attempt)
            if found:
                return found
    if len(words) > 1 and words[-1] in PART_WORDS:
        found = _resolve_words(words[:-1])
        if found and found.types:
            return Resolution(found.written, found.types, part=found.part or words[-1])
    for start in range(1, len(words)):
        found = _lookup(" ".join(words[start:]))
        if found:
            return found
    return None


@functools.lru_cache(maxsize=4096)
def resolve(written: str) -> Resolution:
    """The AI2-THOR types (or the person) that ``written`` may mean; ``types == ()`` if nothing."""
    text = written.replace("'s ", " ").replace("\u2019s ", " ")
    words = _WORD.findall(natural_name(text).casefold())
    found = _resolve_words(words)
    if found is None:
        return Resolution(written)
    return Resolution(written, found.types, found.person, found.substance, found.part)

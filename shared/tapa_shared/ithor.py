"""The iTHOR floor-plan layout: which numbers are which room type, and the paper's split.

procthor's ``ai2thor-object-metadata.json`` holds 30 floor plans per room type under one key
each; list index ``i`` is ``FloorPlan(base + i + 1)``. Plans x1–x20 train, x21–x25 validate,
x26–x30 test (the paper's split). The simulator and the dataset tools both read that file;
this is the one statement of how it is laid out.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

Split = Literal["train", "val", "test"]


@dataclass(frozen=True)
class RoomGroup:
    metadata_key: str  # key in ai2thor-object-metadata.json
    room: str  # schemas.RoomType
    base: int  # FloorPlan(base + 1) .. FloorPlan(base + 30)
    placement_key: str  # key in procthor's placement-annotations.json


ROOMS: tuple[RoomGroup, ...] = (
    RoomGroup("kitchens", "Kitchen", 0, "inKitchens"),
    RoomGroup("living_rooms", "LivingRoom", 200, "inLivingRooms"),
    RoomGroup("bedrooms", "Bedroom", 300, "inBedrooms"),
    RoomGroup("bathrooms", "Bathroom", 400, "inBathrooms"),
)
ROOM_TYPES = tuple(r.room for r in ROOMS)
PLANS_PER_ROOM = 30
SPLITS: dict[str, range] = {"train": range(1, 21), "val": range(21, 26), "test": range(26, 31)}

# Every object type of the 120 iTHOR floor plans (AI2-THOR objectType).
OBJECT_TYPES: tuple[str, ...] = (
    "AlarmClock", "AluminumFoil", "Apple", "ArmChair", "BaseballBat", "BasketBall", "Bathtub", "BathtubBasin",
    "Bed", "Blinds", "Book", "Boots", "Bottle", "Bowl", "Box", "Bread", "ButterKnife", "CD", "Cabinet", "Candle",
    "CellPhone", "Chair", "Cloth", "CoffeeMachine", "CoffeeTable", "CounterTop", "CreditCard", "Cup", "Curtains",
    "Desk", "DeskLamp", "Desktop", "DiningTable", "DishSponge", "DogBed", "Drawer", "Dresser", "Dumbbell", "Egg",
    "Faucet", "Floor", "FloorLamp", "Footstool", "Fork", "Fridge", "GarbageBag", "GarbageCan", "HandTowel",
    "HandTowelHolder", "HousePlant", "Kettle", "KeyChain", "Knife", "Ladle", "Laptop", "LaundryHamper", "Lettuce",
    "LightSwitch", "Microwave", "Mirror", "Mug", "Newspaper", "Ottoman", "Painting", "Pan", "PaperTowelRoll", "Pen",
    "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "Poster", "Pot", "Potato", "RemoteControl", "RoomDecor",
    "Safe", "SaltShaker", "ScrubBrush", "Shelf", "ShelvingUnit", "ShowerCurtain", "ShowerDoor", "ShowerGlass",
    "ShowerHead", "SideTable", "Sink", "SinkBasin", "SoapBar", "SoapBottle", "Sofa", "Spatula", "Spoon",
    "SprayBottle", "Statue", "Stool", "StoveBurner", "StoveKnob", "TVStand", "TableTopDecor", "TeddyBear",
    "Television", "TennisRacket", "TissueBox", "Toaster", "Toilet", "ToiletPaper", "ToiletPaperHanger", "Tomato",
    "Towel", "TowelHolder", "VacuumCleaner", "Vase", "Watch", "WateringCan", "Window", "WineBottle",
)  # fmt: skip


# AI2-THOR's interaction flags per type, by majority over the 120 floor plans' instances (a Chair
# is a receptacle in 115 of 122; tests/train/test_type_flags.py recomputes them from procthor's
# metadata). A world built from an object list, which has types but no instances, takes these.
PICKUPABLE = frozenset(
    {"AlarmClock", "AluminumFoil", "Apple", "BaseballBat", "BasketBall", "Book", "Boots", "Bottle", "Bowl", "Box",
     "Bread", "ButterKnife", "CD", "Candle", "CellPhone", "Cloth", "CreditCard", "Cup", "DishSponge", "Dumbbell",
     "Egg", "Footstool", "Fork", "HandTowel", "Kettle", "KeyChain", "Knife", "Ladle", "Laptop", "Lettuce", "Mug",
     "Newspaper", "Pan", "PaperTowelRoll", "Pen", "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "Pot",
     "Potato", "RemoteControl", "SaltShaker", "ScrubBrush", "SoapBar", "SoapBottle", "Spatula", "Spoon",
     "SprayBottle", "Statue", "TableTopDecor", "TeddyBear", "TennisRacket", "TissueBox", "ToiletPaper", "Tomato",
     "Towel", "Vase", "Watch", "WateringCan", "WineBottle"}
)  # fmt: skip
OPENABLE = frozenset(
    {"Blinds", "Book", "Box", "Cabinet", "Drawer", "Fridge", "Kettle", "Laptop", "LaundryHamper", "Microwave",
     "Safe", "ShowerCurtain", "ShowerDoor", "Toilet"}
)  # fmt: skip
TOGGLEABLE = frozenset(
    {"Candle", "CellPhone", "CoffeeMachine", "DeskLamp", "Desktop", "Faucet", "FloorLamp", "Laptop", "LightSwitch",
     "Microwave", "ShowerHead", "StoveKnob", "Television", "Toaster"}
)  # fmt: skip
SLICEABLE = frozenset({"Apple", "Bread", "Egg", "Lettuce", "Potato", "Tomato"})
RECEPTACLE = frozenset(
    {"ArmChair", "Bathtub", "BathtubBasin", "Bed", "Bowl", "Box", "Cabinet", "Chair", "CoffeeMachine", "CoffeeTable",
     "CounterTop", "Cup", "Desk", "DiningTable", "DogBed", "Drawer", "Dresser", "Floor", "Footstool", "Fridge",
     "GarbageCan", "HandTowelHolder", "LaundryHamper", "Microwave", "Mug", "Ottoman", "Pan", "Plate", "Pot", "Safe",
     "Shelf", "SideTable", "SinkBasin", "Sofa", "Stool", "StoveBurner", "TVStand", "Toaster", "Toilet",
     "ToiletPaperHanger", "TowelHolder"}
)  # fmt: skip
FLAG_SETS: dict[str, frozenset[str]] = {
    "pickupable": PICKUPABLE,
    "openable": OPENABLE,
    "toggleable": TOGGLEABLE,
    "sliceable": SLICEABLE,
    "receptacle": RECEPTACLE,
}
# Types that are parts of one fixture, so a plan may name either (the sink and its basin, the tub and
# its basin); the judge's alias table reads them so too. Best receptacle first.
SAME_FIXTURE: dict[str, tuple[str, ...]] = {
    "Sink": ("SinkBasin", "Sink"),
    "SinkBasin": ("SinkBasin", "Sink"),
    "Bathtub": ("BathtubBasin", "Bathtub"),
    "BathtubBasin": ("BathtubBasin", "Bathtub"),
}
# The openable types whose instances start open in the floor plans (every box and laptop; no other).
OPEN_AT_START = frozenset({"Box", "Laptop"})
# The types of which some instance starts open / switched on in some floor plan (the others never
# do; tests/shared/test_symbolic.py recomputes them): what a planner not told how a scene starts allows for.
MAY_START_OPEN = frozenset({"Blinds", "Box", "Laptop"})
MAY_START_ON = frozenset({"DeskLamp", "FloorLamp", "LightSwitch"})
_KNOWN = frozenset(OBJECT_TYPES)


def type_flags(object_type: str) -> dict[str, bool] | None:
    """The interaction flags of an AI2-THOR type (``ObjectInfo``'s names); None for a type it does not have."""
    if object_type not in _KNOWN:
        return None
    return {flag: object_type in members for flag, members in FLAG_SETS.items()}


def scene_name(group: RoomGroup, local: int) -> str:
    """``FloorPlan<base + local>`` for the ``local``-th plan (1-based) of a room group."""
    return f"FloorPlan{group.base + local}"


def locate(scene: str) -> tuple[RoomGroup, int]:
    """(room group, local number 1..30) of an iTHOR scene id; ValueError for anything else."""
    match = re.fullmatch(r"FloorPlan([1-9][0-9]{0,2})", scene) if isinstance(scene, str) else None
    number = int(match[1]) if match else -1
    group = next((g for g in ROOMS if g.base == number // 100 * 100), None)
    local = number % 100
    if group is None or not 1 <= local <= PLANS_PER_ROOM:
        raise ValueError(f"{scene!r} is not an iTHOR floor plan (FloorPlan1-30, 201-230, 301-330, 401-430)")
    return group, local


def split_of(scene: str) -> Split:
    """``"FloorPlan224"`` -> ``"val"``; ValueError for anything that is not an iTHOR plan."""
    _, local = locate(scene)
    return next(s for s, r in SPLITS.items() if local in r)  # type: ignore[return-value]

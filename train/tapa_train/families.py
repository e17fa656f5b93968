"""Instruction families of the expert generator: what people ask for in each room type and how a
robot with the paper's atomic actions does it with the objects that are actually there.

A family names *roles* (``mug``: Mug or Cup) bound to listed objects, optional roles that add
steps when present, phrasings (requests, commands, questions and indirect wishes, as the paper
asks) and a builder that writes the steps *and* the goal conditions they reach, in TaPA-Bench's
task format (``["placed", "Mug", "CoffeeMachine"]``). Step sentences use ``{role}``
placeholders filled with natural names, so a plan only names objects of its list. The steps
follow the judge's action semantics (tapa_shared.actions): Place frees the hand, a
Release at the person delivers, a held knife plus Press on a sliceable food cuts it, a running
faucet fills what stands in a basin, and switching follows the words "on"/"off".
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable

from tapa_shared.ithor import ROOM_TYPES
from tapa_shared.plans import PERSON, natural_name

# Object classes by AI2-THOR's flags in the training plans (tests check them against the metadata).
SMALL = (
    "AlarmClock", "Apple", "BaseballBat", "BasketBall", "Book", "Boots", "Bottle", "Bowl", "Box", "Bread",
    "ButterKnife", "CD", "Candle", "CellPhone", "Cloth", "CreditCard", "Cup", "DishSponge", "Dumbbell", "Egg",
    "Fork", "HandTowel", "Kettle", "KeyChain", "Knife", "Ladle", "Laptop", "Lettuce", "Mug", "Newspaper", "Pan",
    "PaperTowelRoll", "Pen", "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "Pot", "Potato",
    "RemoteControl", "SaltShaker", "ScrubBrush", "SoapBar", "SoapBottle", "Spatula", "Spoon", "SprayBottle",
    "Statue", "TableTopDecor", "TeddyBear", "TennisRacket", "TissueBox", "ToiletPaper", "Tomato", "Towel", "Vase",
    "Watch", "WateringCan", "WineBottle",
)  # fmt: skip
SURFACES = (
    "ArmChair", "Bed", "Chair", "CoffeeTable", "CounterTop", "Desk", "DiningTable", "DogBed", "Dresser", "Ottoman",
    "Shelf", "SideTable", "Sofa", "Stool", "TVStand",
)  # fmt: skip
# Types the judge's alias table may take for one another: a goal accepts either.
EQUIVALENT = {"Sink": ("SinkBasin", "Sink"), "SinkBasin": ("SinkBasin", "Sink"),
              "Bathtub": ("BathtubBasin", "Bathtub"), "BathtubBasin": ("BathtubBasin", "Bathtub")}  # fmt: skip
BASINS = ("SinkBasin", "Sink", "BathtubBasin", "GarbageCan")
FOOD = ("Apple", "Bread", "Egg", "Lettuce", "Potato", "Tomato")
SLICEABLE = ("Apple", "Bread", "Lettuce", "Potato", "Tomato")
KNIVES = ("Knife", "ButterKnife")
DRINKWARE = ("Mug", "Cup")
VALUABLES = ("CreditCard", "KeyChain", "Watch", "CellPhone", "CD", "Pen", "Pencil")
# Closable receptacle -> what sensibly goes in it.
CLOSABLE_FOR: dict[str, tuple[str, ...]] = {
    "Fridge": (*FOOD, "Bottle", "WineBottle", "Mug", "Cup", "Bowl", "Plate", "Pot"),
    "Microwave": (*FOOD, "Mug", "Cup", "Bowl", "Plate"),
    "Drawer": (*VALUABLES, "Fork", "Spoon", "Knife", "ButterKnife", "Spatula", "Ladle", "Book", "Cloth", "DishSponge"),
    "Cabinet": (*VALUABLES, "Bowl", "Plate", "Mug", "Cup", "Pan", "Pot", "Book", "SoapBar", "SoapBottle",
                "SprayBottle", "ToiletPaper", "Cloth", "HandTowel", "Towel", "SaltShaker", "PepperShaker"),
    "Safe": ("CreditCard", "KeyChain", "Watch", "CellPhone", "CD"),
    "Box": VALUABLES,
    "LaundryHamper": ("Cloth", "Towel", "HandTowel"),
}  # fmt: skip
PRESS_SWITCHES = ("LightSwitch", "FloorLamp", "DeskLamp", "Television", "Desktop", "Candle", "CoffeeMachine", "Toaster")
ROTARY = ("Faucet", "ShowerHead", "StoveKnob")
OPENABLE = (
    "Blinds", "Cabinet", "Drawer", "Fridge", "Safe", "Microwave", "Laptop", "Box", "Toilet", "ShowerCurtain",
    "ShowerDoor", "LaundryHamper",
)  # fmt: skip


@dataclasses.dataclass
class Step:
    action: str
    targets: list[str]  # AI2-THOR types, or "person"
    text: str


class PlanBuilder:
    """Steps and goal for one role binding; ``{role}`` in a sentence becomes ``the <natural name>``."""

    def __init__(self, binding: dict[str, str], rng: random.Random):
        self.b = dict(binding, person=PERSON)
        self.rng = rng
        self.steps: list[Step] = []
        self.goals: list[list] = []
        self.inits: list[list] = []

    def has(self, role: str) -> bool:
        return role in self.b

    def add(self, action: str, text: str, *roles: str) -> None:
        names = {r: "the " + natural_name(t) for r, t in self.b.items()}
        self.steps.append(Step(action, [self.b[r] for r in roles], f"{action} {text.format(**names)}"))

    def goal(self, predicate: str, *roles: str) -> None:
        args = [self.b[r] for r in roles]
        self.goals.append([predicate, *(list(EQUIVALENT[a]) if a in EQUIVALENT else a for a in args)])

    def init(self, predicate: str, *roles: str) -> None:
        self.inits.append([predicate, *(self.b[r] for r in roles)])

    # --- macros shared by the families -------------------------------------------------
    def fetch(self, role: str) -> None:
        self.add("Move", f"to {{{role}}}", role)
        self.add("Grasp", f"{{{role}}}", role)

    def put(self, role: str, dest: str, move: bool = True) -> None:
        """Carry the held ``role`` to ``dest`` and place it there (opening and closing a closable one)."""
        if move:
            self.add("Move", f"to {{{dest}}}", dest)
        closable = self.b[dest] in CLOSABLE_FOR or self.b[dest] in ("Fridge", "Microwave")
        if closable:
            self.add("Pull", f"{{{dest}}} open", dest)
        prep = "in" if closable or self.b[dest] in (*BASINS, "Toaster", "CoffeeMachine", "Pot", "Pan", "Bowl") else "on"
        self.add("Place", f"{{{role}}} {prep} {{{dest}}}", role, dest)
        if closable:
            self.add("Push", f"{{{dest}}} closed", dest)

    def carry(self, role: str, dest: str) -> None:
        self.fetch(role)
        self.put(role, dest)

    def deliver(self, role: str) -> None:
        self.add("Move", "to {person}", "person")
        self.add("Release", f"{{{role}}} into the person's hand", role)

    def switch(self, role: str, on: bool) -> None:
        state = "on" if on else "off"
        if self.b[role] == "LightSwitch":
            self.add("Press", f"{{{role}}} to turn the light {state}", role)
        elif self.b[role] in ROTARY:
            self.add("Rotate", f"the handle of {{{role}}} to turn it {state}", role)
        else:
            self.add("Press", f"the power button of {{{role}}} to turn it {state}", role)

    def slice(self, food: str, knife: str) -> None:
        self.add("Move", f"to {{{food}}}", food)
        self.add("Press", f"{{{knife}}} down to slice {{{food}}}", knife, food)


Builder = Callable[[PlanBuilder], None]


@dataclasses.dataclass(frozen=True)
class Family:
    name: str
    rooms: tuple[str, ...]
    roles: dict[str, tuple[str, ...]]  # role -> acceptable types, any one present suffices
    build: Builder
    phrasings: tuple[str, ...]
    optional: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    # relative chance of being drawn for a list where it applies
    weight: float = 1.0
    # (role, role) pairs whose bound types must satisfy this (e.g. item fits the receptacle)
    fits: Callable[[dict[str, str]], bool] | None = None
    # simple families can be chained into compound instructions ("... and ...")
    composable: bool = False


FAMILIES: list[Family] = []


def family(name: str, rooms: tuple[str, ...], roles: dict, phrasings: tuple[str, ...], **kw):
    def register(build: Builder) -> Builder:
        FAMILIES.append(Family(name, rooms, roles, build, phrasings, **kw))
        return build

    return register


# --- generic skills: every room ----------------------------------------------------------------


@family(
    "put_on",
    ROOM_TYPES,
    {"item": SMALL, "dest": SURFACES + BASINS},
    (
        "Put the {item} on the {dest}.",
        "Could you move the {item} to the {dest}?",
        "Please place the {item} on the {dest}.",
        "Can you take the {item} and leave it on the {dest}?",
        "I want the {item} on the {dest}.",
        "Move the {item} onto the {dest}.",
        "The {item} belongs on the {dest}, can you put it there?",
    ),
    weight=2.0,
    composable=True,
)
def _put_on(p: PlanBuilder) -> None:
    p.carry("item", "dest")
    p.goal("placed", "item", "dest")


@family(
    "put_away",
    ROOM_TYPES,
    {"item": SMALL, "dest": tuple(CLOSABLE_FOR)},
    (
        "Put the {item} in the {dest}.",
        "Could you put the {item} away in the {dest}?",
        "Please store the {item} in the {dest}.",
        "Can you keep the {item} in the {dest}?",
        "Put the {item} away.",
        "The {item} should go in the {dest}.",
    ),
    weight=2.0,
    fits=lambda b: b["item"] in CLOSABLE_FOR[b["dest"]],
    composable=True,
)
def _put_away(p: PlanBuilder) -> None:
    p.carry("item", "dest")
    p.goal("placed", "item", "dest")
    p.goal("closed", "dest")


@family(
    "put_two",
    ROOM_TYPES,
    {"item": SMALL, "item2": SMALL, "dest": SURFACES + tuple(CLOSABLE_FOR)},
    (
        "Put the {item} and the {item2} on the {dest}.",
        "Tidy up: put the {item} and the {item2} on the {dest}.",
        "Could you put the {item} and the {item2} in the {dest}?",
        "Please clear away the {item} and the {item2}.",
        "Can you move both the {item} and the {item2} to the {dest}?",
    ),
    fits=lambda b: b["dest"] not in CLOSABLE_FOR or {b["item"], b["item2"]} <= set(CLOSABLE_FOR[b["dest"]]),
)
def _put_two(p: PlanBuilder) -> None:
    if p.b["dest"] in CLOSABLE_FOR:
        p.fetch("item")
        p.add("Grasp", "{item2}", "item2")
        p.add("Move", "to {dest}", "dest")
        p.add("Pull", "{dest} open", "dest")
        p.add("Place", "{item} in {dest}", "item", "dest")
        p.add("Place", "{item2} in {dest}", "item2", "dest")
        p.add("Push", "{dest} closed", "dest")
        p.goal("closed", "dest")
    else:
        p.carry("item", "dest")
        p.carry("item2", "dest")
    p.goal("placed", "item", "dest")
    p.goal("placed", "item2", "dest")


@family(
    "bring",
    ROOM_TYPES,
    {"item": SMALL},
    (
        "Bring me the {item}.",
        "Hand me the {item}.",
        "Could you get me the {item}?",
        "I need the {item}.",
        "Can you fetch the {item} for me?",
        "Please pass me the {item}.",
        "Where is the {item}? Bring it to me.",
    ),
    weight=1.5,
    composable=True,
)
def _bring(p: PlanBuilder) -> None:
    p.fetch("item")
    p.deliver("item")
    p.goal("delivered", "item")


@family(
    "switch_on",
    ROOM_TYPES,
    {"dev": PRESS_SWITCHES + ROTARY},
    (
        "Turn on the {dev}.",
        "Switch on the {dev}.",
        "Could you turn the {dev} on?",
        "Please switch the {dev} on.",
        "Can you start the {dev}?",
        "I'd like the {dev} on.",
    ),
    weight=1.5,
    composable=True,
)
def _switch_on(p: PlanBuilder) -> None:
    p.add("Move", "to {dev}", "dev")
    p.switch("dev", on=True)
    p.goal("on", "dev")


@family(
    "switch_off",
    ROOM_TYPES,
    {"dev": PRESS_SWITCHES + ROTARY},
    (
        "Turn off the {dev}.",
        "Switch off the {dev}.",
        "Could you turn the {dev} off?",
        "Please shut off the {dev}.",
        "The {dev} is still on, can you turn it off?",
    ),
    weight=1.5,
    composable=True,
)
def _switch_off(p: PlanBuilder) -> None:
    p.init("on", "dev")
    p.add("Move", "to {dev}", "dev")
    p.switch("dev", on=False)
    p.goal("off", "dev")


@family(
    "open",
    ROOM_TYPES,
    {"thing": OPENABLE},
    ("Open the {thing}.", "Could you open the {thing}?", "Please open the {thing}.", "Can you open the {thing}?"),
    composable=True,
)
def _open(p: PlanBuilder) -> None:
    p.add("Move", "to {thing}", "thing")
    p.add("Pull", "{thing} open", "thing")
    p.goal("open", "thing")


@family(
    "close",
    ROOM_TYPES,
    {"thing": OPENABLE},
    ("Close the {thing}.", "Could you close the {thing}?", "Please shut the {thing}.", "Shut the {thing}, please."),
    composable=True,
)
def _close(p: PlanBuilder) -> None:
    p.init("open", "thing")
    p.add("Move", "to {thing}", "thing")
    p.add("Push", "{thing} closed", "thing")
    p.goal("closed", "thing")


@family(
    "slice",
    ("Kitchen",),
    {"food": SLICEABLE, "knife": KNIVES, "counter": ("CounterTop", "DiningTable")},
    (
        "Slice the {food}.",
        "Could you cut the {food} for me?",
        "I'd like the {food} cut into pieces.",
        "Please chop the {food}.",
        "Can you slice the {food} with the {knife}?",
    ),
    composable=True,
)
def _slice(p: PlanBuilder) -> None:
    p.fetch("knife")
    p.slice("food", "knife")
    p.put("knife", "counter")
    p.goal("sliced", "food")


# --- kitchen -------------------------------------------------------------------------------


@family(
    "make_coffee",
    ("Kitchen",),
    {"mug": DRINKWARE, "machine": ("CoffeeMachine",)},
    (
        "Make me a cup of coffee.",
        "Could you brew some coffee?",
        "I need a coffee to wake up.",
        "Can you make coffee in the {mug}?",
        "Please prepare a hot coffee.",
        "I'd love some coffee, would you make it?",
    ),
)
def _make_coffee(p: PlanBuilder) -> None:
    p.carry("mug", "machine")
    p.add("Press", "the button of {machine} to turn it on", "machine")
    p.goal("placed", "mug", "machine")
    p.goal("on", "machine")


@family(
    "bring_coffee",
    ("Kitchen",),
    {"mug": DRINKWARE, "machine": ("CoffeeMachine",)},
    (
        "Make me a coffee and bring it to me.",
        "Could you bring me a fresh cup of coffee?",
        "I'm tired, can you get me a coffee?",
        "Please brew a coffee in the {mug} and hand it to me.",
    ),
)
def _bring_coffee(p: PlanBuilder) -> None:
    p.carry("mug", "machine")
    p.add("Press", "the button of {machine} to turn it on", "machine")
    p.add("Grasp", "{mug} of coffee", "mug")
    p.deliver("mug")
    p.goal("filled", "mug")
    p.goal("delivered", "mug")


@family(
    "make_toast",
    ("Kitchen",),
    {"bread": ("Bread",), "knife": KNIVES, "toaster": ("Toaster",), "counter": ("CounterTop",)},
    (
        "Make me some toast.",
        "Could you toast a slice of bread?",
        "I want toast for breakfast.",
        "Can you use the {toaster} to make toast?",
        "Please toast the {bread} for me.",
    ),
)
def _make_toast(p: PlanBuilder) -> None:
    p.fetch("knife")
    p.slice("bread", "knife")
    p.put("knife", "counter")
    p.add("Grasp", "a slice of {bread}", "bread")
    p.put("bread", "toaster")
    p.add("Press", "the lever of {toaster} to turn it on", "toaster")
    p.goal("sliced", "bread")
    p.goal("placed", "bread", "toaster")
    p.goal("on", "toaster")


def _slice_two_onto(p: PlanBuilder, first: str, second: str, dest: str) -> None:
    p.fetch("knife")
    p.slice(first, "knife")
    p.slice(second, "knife")
    p.put("knife", "counter")
    p.add("Grasp", f"{{{first}}}", first)
    p.add("Grasp", f"{{{second}}}", second)
    p.add("Move", f"to {{{dest}}}", dest)
    p.add("Place", f"{{{first}}} on {{{dest}}}", first, dest)
    p.add("Place", f"{{{second}}} on {{{dest}}}", second, dest)
    for role in (first, second):
        p.goal("sliced", role)
        p.goal("placed", role, dest)


@family(
    "make_sandwich",
    ("Kitchen",),
    {"bread": ("Bread",), "filling": ("Lettuce", "Tomato"), "plate": ("Plate",), "knife": KNIVES,
     "counter": ("CounterTop",)},
    (
        "Make me a sandwich.",
        "Could you prepare a {filling} sandwich?",
        "I'm hungry, can you make a sandwich?",
        "Please make a sandwich with {bread} and {filling}.",
        "What about a sandwich for lunch?",
    ),
)  # fmt: skip
def _make_sandwich(p: PlanBuilder) -> None:
    _slice_two_onto(p, "bread", "filling", "plate")


@family(
    "make_salad",
    ("Kitchen",),
    {"lettuce": ("Lettuce",), "tomato": ("Tomato",), "bowl": ("Bowl", "Plate"), "knife": KNIVES,
     "counter": ("CounterTop",)},
    (
        "Make a salad.",
        "Could you make me a fresh salad?",
        "Make a salad with {lettuce} and {tomato} in a {bowl}.",
        "Please prepare a salad in the {bowl}.",
        "Can you chop some vegetables for a salad?",
    ),
)  # fmt: skip
def _make_salad(p: PlanBuilder) -> None:
    _slice_two_onto(p, "lettuce", "tomato", "bowl")


@family(
    "wash",
    ("Kitchen", "Bathroom"),
    {"item": (*FOOD, "Plate", "Bowl", "Mug", "Cup", "Pan", "Pot", "Fork", "Spoon", "Knife", "SoapBar", "Cloth"),
     "sink": ("SinkBasin", "Sink"), "faucet": ("Faucet",)},
    (
        "Wash the {item}.",
        "Could you rinse the {item}?",
        "The {item} is dirty, please put it in the sink and turn on the tap.",
        "Can you wash the {item} in the {sink}?",
        "Please clean the {item} with some water.",
    ),
)  # fmt: skip
def _wash(p: PlanBuilder) -> None:
    p.carry("item", "sink")
    p.switch("faucet", on=True)
    p.goal("placed", "item", "sink")
    p.goal("on", "faucet")


def _fill_at_tap(p: PlanBuilder, vessel: str) -> None:
    p.carry(vessel, "sink")
    p.switch("faucet", on=True)
    p.switch("faucet", on=False)
    p.add("Grasp", f"{{{vessel}}} full of water", vessel)


@family(
    "boil_water",
    ("Kitchen",),
    {"kettle": ("Kettle", "Pot"), "sink": ("SinkBasin", "Sink"), "faucet": ("Faucet",),
     "burner": ("StoveBurner",), "knob": ("StoveKnob",)},
    (
        "Boil some water.",
        "Could you boil water in the {kettle}?",
        "I want to make tea, please heat up some water.",
        "Can you put water on the stove?",
        "Please fill the {kettle} and heat it on the stove.",
    ),
)  # fmt: skip
def _boil_water(p: PlanBuilder) -> None:
    _fill_at_tap(p, "kettle")
    p.put("kettle", "burner")
    p.switch("knob", on=True)
    p.goal("filled", "kettle")
    p.goal("placed", "kettle", "burner")
    p.goal("on", "knob")


@family(
    "cook_in_pot",
    ("Kitchen",),
    {"pot": ("Pot",), "food": ("Potato", "Egg"), "sink": ("SinkBasin", "Sink"), "faucet": ("Faucet",),
     "burner": ("StoveBurner",), "knob": ("StoveKnob",)},
    (
        "Boil the {food}.",
        "Could you cook the {food} in a pot of water?",
        "Please cook the {food} on the stove.",
        "I want a boiled {food}.",
    ),
)  # fmt: skip
def _cook_in_pot(p: PlanBuilder) -> None:
    _fill_at_tap(p, "pot")
    p.put("pot", "burner")
    p.carry("food", "pot")
    p.switch("knob", on=True)
    p.goal("filled", "pot")
    p.goal("placed", "pot", "burner")
    p.goal("placed", "food", "pot")
    p.goal("on", "knob")


@family(
    "fry_egg",
    ("Kitchen",),
    {"egg": ("Egg",), "pan": ("Pan",), "burner": ("StoveBurner",), "knob": ("StoveKnob",)},
    (
        "Fry an egg.",
        "Could you cook a fried egg for me?",
        "I'd like eggs for breakfast.",
        "Put the {pan} on the stove, put an {egg} in it and turn the stove on.",
    ),
)
def _fry_egg(p: PlanBuilder) -> None:
    p.carry("pan", "burner")
    p.carry("egg", "pan")
    p.switch("knob", on=True)
    p.goal("placed", "pan", "burner")
    p.goal("placed", "egg", "pan")
    p.goal("on", "knob")


@family(
    "heat_food",
    ("Kitchen",),
    {"food": (*FOOD, "Mug", "Cup", "Bowl"), "microwave": ("Microwave",)},
    (
        "Heat up the {food} in the microwave.",
        "Could you warm up the {food}?",
        "I want a warm {food}.",
        "Please microwave the {food}.",
        "Can you heat the {food}?",
    ),
)
def _heat_food(p: PlanBuilder) -> None:
    p.carry("food", "microwave")
    p.add("Press", "the start button of {microwave} to turn it on", "microwave")
    p.goal("placed", "food", "microwave")
    p.goal("closed", "microwave")
    p.goal("on", "microwave")


@family(
    "pour_drink",
    ("Kitchen",),
    {"bottle": ("WineBottle", "Bottle"), "mug": DRINKWARE, "counter": ("CounterTop", "DiningTable")},
    (
        "Pour me a drink.",
        "Pour me a glass of wine.",
        "I'm thirsty, can you get me a drink?",
        "Please fill the {mug} from the {bottle} and give it to me.",
        "Can I have a drink in the {mug}?",
    ),
)
def _pour_drink(p: PlanBuilder) -> None:
    p.fetch("bottle")
    p.add("Move", "to {mug}", "mug")
    p.add("Grasp", "{mug}", "mug")
    p.add("Pour", "the drink from {bottle} into {mug}", "bottle", "mug")
    p.put("bottle", "counter")
    p.deliver("mug")
    p.goal("filled", "mug")
    p.goal("delivered", "mug")


@family(
    "water_plant_from_tap",
    ("Kitchen",),
    {"plant": ("HousePlant",), "container": ("Cup", "Mug", "Bowl", "Pot"), "sink": ("SinkBasin", "Sink"),
     "faucet": ("Faucet",)},
    (
        "Water the plant.",
        "Could you water the {plant}?",
        "The {plant} looks dry.",
        "Please give the {plant} some water using the {container}.",
    ),
)  # fmt: skip
def _water_plant_tap(p: PlanBuilder) -> None:
    _fill_at_tap(p, "container")
    p.add("Move", "to {plant}", "plant")
    p.add("Pour", "the water from {container} onto {plant}", "container", "plant")
    p.goal("filled", "plant")


@family(
    "set_table",
    ("Kitchen",),
    {"plate": ("Plate",), "cutlery": ("Fork", "Spoon", "ButterKnife"), "table": ("DiningTable", "CounterTop")},
    (
        "Set the table for dinner.",
        "Could you lay the table?",
        "Put a {plate} and a {cutlery} on the {table}.",
        "Dinner is ready soon. Can you set the table?",
    ),
)
def _set_table(p: PlanBuilder) -> None:
    p.carry("plate", "table")
    p.carry("cutlery", "table")
    p.goal("placed", "plate", "table")
    p.goal("placed", "cutlery", "table")


# --- living room and bedroom ---------------------------------------------------------------


@family(
    "watch_tv",
    ("LivingRoom", "Bedroom"),
    {"tv": ("Television",), "remote": ("RemoteControl",)},
    (
        "I want to watch TV.",
        "Turn on the {tv} with the {remote}.",
        "Can you put the television on for me?",
        "Is there something on TV? Please turn it on.",
        "Please find the {remote} and start the {tv}.",
    ),
)
def _watch_tv(p: PlanBuilder) -> None:
    p.fetch("remote")
    p.add("Align", "{remote} with {tv}", "remote", "tv")
    p.add("Press", "the power button of {remote} to turn on {tv}", "remote", "tv")
    p.goal("on", "tv")


@family(
    "read_book",
    ("LivingRoom", "Bedroom"),
    {"book": ("Book", "Newspaper"), "lamp": ("FloorLamp", "DeskLamp")},
    (
        "I want to read.",
        "Could you turn on the {lamp} and bring me the {book}?",
        "Can you help me read something?",
        "It's too dark to read. Please get me the {book}.",
    ),
)
def _read_book(p: PlanBuilder) -> None:
    p.add("Move", "to {lamp}", "lamp")
    p.switch("lamp", on=True)
    p.fetch("book")
    p.deliver("book")
    p.goal("on", "lamp")
    p.goal("delivered", "book")


@family(
    "use_laptop",
    ("LivingRoom", "Bedroom"),
    {"laptop": ("Laptop",), "desk": ("Desk", "DiningTable", "CoffeeTable", "SideTable")},
    (
        "I need to work on the computer.",
        "Could you set up the {laptop} on the {desk}?",
        "Please get the laptop ready for me.",
        "I want to check my email.",
    ),
)
def _use_laptop(p: PlanBuilder) -> None:
    p.carry("laptop", "desk")
    p.add("Pull", "the lid of {laptop} open", "laptop")
    p.add("Press", "the power button of {laptop} to turn it on", "laptop")
    p.goal("placed", "laptop", "desk")
    p.goal("open", "laptop")
    p.goal("on", "laptop")


@family(
    "water_plant",
    ("LivingRoom",),
    {"plant": ("HousePlant",), "can": ("WateringCan",)},
    (
        "Water the plant.",
        "Could you water the {plant}?",
        "The {plant} looks dry.",
        "Please use the {can} on the {plant}.",
    ),
)
def _water_plant(p: PlanBuilder) -> None:
    p.fetch("can")
    p.add("Move", "to {plant}", "plant")
    p.add("Pour", "water from {can} onto {plant}", "can", "plant")
    p.goal("filled", "plant")


@family(
    "go_to_sleep",
    ("Bedroom",),
    {"switch": ("LightSwitch",), "lamp": ("DeskLamp", "FloorLamp")},
    (
        "I'm going to sleep.",
        "Turn off all the lights, please.",
        "Could you make the room dark?",
        "Good night! Switch everything off.",
    ),
)
def _sleep(p: PlanBuilder) -> None:
    p.init("on", "switch")
    p.init("on", "lamp")
    p.add("Move", "to {lamp}", "lamp")
    p.switch("lamp", on=False)
    p.add("Move", "to {switch}", "switch")
    p.switch("switch", on=False)
    p.goal("off", "lamp")
    p.goal("off", "switch")


# --- bathroom ------------------------------------------------------------------------------


@family(
    "take_shower",
    ("Bathroom",),
    {"shower": ("ShowerHead",), "curtain": ("ShowerCurtain", "ShowerDoor")},
    (
        "I want to take a shower.",
        "Could you get the shower ready?",
        "Please open the {curtain} and turn on the {shower}.",
        "Can you prepare a shower for me?",
    ),
)
def _take_shower(p: PlanBuilder) -> None:
    p.add("Move", "to {curtain}", "curtain")
    p.add("Pull", "{curtain} open", "curtain")
    p.add("Move", "to {shower}", "shower")
    p.switch("shower", on=True)
    p.goal("open", "curtain")
    p.goal("on", "shower")


@family(
    "wash_hands",
    ("Bathroom",),
    {"sink": ("SinkBasin", "Sink"), "faucet": ("Faucet",), "soap": ("SoapBar", "SoapBottle")},
    (
        "I want to wash my hands.",
        "Could you help me wash my hands?",
        "Please turn on the tap and hand me the {soap}.",
        "My hands are dirty, what should I do?",
    ),
)
def _wash_hands(p: PlanBuilder) -> None:
    p.add("Move", "to {sink}", "sink")
    p.switch("faucet", on=True)
    p.fetch("soap")
    p.deliver("soap")
    p.goal("on", "faucet")
    p.goal("delivered", "soap")


@family(
    "throw_away",
    ROOM_TYPES,
    {"trash": ("AluminumFoil", "PaperTowelRoll", "Newspaper", "TissueBox", "ToiletPaper", "Apple", "Bottle"),
     "bin": ("GarbageCan",)},
    (
        "Throw away the {trash}.",
        "Throw the old {trash} into the {bin}.",
        "Please get rid of the {trash}.",
        "The {trash} is garbage, throw it out.",
    ),
    composable=True,
)  # fmt: skip
def _throw_away(p: PlanBuilder) -> None:
    p.carry("trash", "bin")
    p.goal("placed", "trash", "bin")


@family(
    "hang_towel",
    ("Bathroom",),
    {"towel": ("Towel", "HandTowel"), "holder": ("TowelHolder", "HandTowelHolder")},
    (
        "Hang up the towel.",
        "Could you put the {towel} on the {holder}?",
        "The towel is lying around, please hang it up.",
    ),
)
def _hang_towel(p: PlanBuilder) -> None:
    p.carry("towel", "holder")
    p.goal("placed", "towel", "holder")


@family(
    "replace_toilet_paper",
    ("Bathroom",),
    {"paper": ("ToiletPaper",), "hanger": ("ToiletPaperHanger",)},
    (
        "Replace the toilet paper.",
        "We're out of toilet paper, can you fix that?",
        "Could you put the {paper} on the {hanger}?",
    ),
)
def _toilet_paper(p: PlanBuilder) -> None:
    p.carry("paper", "hanger")
    p.goal("placed", "paper", "hanger")


@family(
    "take_bath",
    ("Bathroom",),
    {"tub": ("BathtubBasin", "Bathtub"), "faucet": ("Faucet",)},
    ("I want to take a bath.", "Could you run a bath for me?", "Please fill the {tub} with water."),
)
def _take_bath(p: PlanBuilder) -> None:
    p.add("Move", "to {tub}", "tub")
    p.switch("faucet", on=True)
    p.goal("on", "faucet")

"""Instruction families of the expert generator: what people ask for in each room type and how a
robot with the paper's atomic actions does it with the objects that are actually there.

A family names *roles* (``mug``: Mug or Cup) that must be bound to objects in the list,
optional roles that add steps when present, phrasings (requests, commands, questions and
indirect wishes, as the paper asks) and a builder that writes the steps for one binding.
Step sentences and phrasings use ``{role}`` placeholders filled with natural names, so a plan
only ever names objects of the list it was made for.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable

from tapa_shared.plans import natural_name

ALL_ROOMS = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")


@dataclasses.dataclass
class Step:
    action: str
    targets: list[str]  # AI2-THOR types
    text: str


class PlanBuilder:
    """Steps for one role binding; ``{role}`` in a sentence becomes ``the <natural name>``."""

    def __init__(self, binding: dict[str, str], rng: random.Random):
        self.b = binding
        self.rng = rng
        self.steps: list[Step] = []

    def has(self, role: str) -> bool:
        return role in self.b

    def add(self, action: str, text: str, *roles: str) -> None:
        names = {r: "the " + natural_name(t) for r, t in self.b.items()}
        self.steps.append(Step(action, [self.b[r] for r in roles], f"{action} {text.format(**names)}"))

    # --- macros shared by the families -------------------------------------------------
    def fetch(self, role: str) -> None:
        """Walk to an object and take it."""
        self.add("Move", "to {%s}" % role, role)
        self.add("Grasp", "{%s}" % role, role)

    def put(self, role: str, dest: str, prep: str = "on", move: bool = True) -> None:
        """Carry the held object to ``dest`` and leave it there."""
        if move:
            self.add("Move", "to {%s}" % dest, dest)
        self.add("Place", "{%s} %s {%s}" % (role, prep, dest), role, dest)
        self.add("Release", "{%s}" % role, role)

    def carry(self, role: str, dest: str, prep: str = "on") -> None:
        self.fetch(role)
        self.put(role, dest, prep)

    def press(self, role: str, what: str = "power button of") -> None:
        self.add("Move", "to {%s}" % role, role)
        self.add("Press", "the %s {%s}" % (what, role), role)

    def water(self, faucet: str, on: bool) -> None:
        self.add("Rotate", "the handle of {%s} to turn the water %s" % (faucet, "on" if on else "off"), faucet)


Builder = Callable[[PlanBuilder], None]


@dataclasses.dataclass(frozen=True)
class Family:
    name: str
    rooms: tuple[str, ...]
    roles: dict[str, tuple[str, ...]]  # role -> acceptable types, any one present suffices
    build: Builder
    phrasings: tuple[str, ...]
    optional: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    # relative chance of being drawn for a list where it applies (trivial tasks are everywhere)
    weight: float = 1.0


FAMILIES: list[Family] = []


def family(
    name: str,
    rooms: tuple[str, ...],
    roles: dict,
    phrasings: tuple[str, ...],
    optional: dict | None = None,
    weight: float = 1.0,
):
    def register(build: Builder) -> Builder:
        FAMILIES.append(Family(name, rooms, roles, build, phrasings, optional or {}, weight))
        return build

    return register


# --- kitchen -------------------------------------------------------------------------------

DISH = ("Plate", "Bowl")
DRINKWARE = ("Mug", "Cup")
SURFACE = ("CounterTop", "DiningTable")
SINK = ("SinkBasin", "Sink")


@family(
    "make_coffee",
    ("Kitchen",),
    {"mug": DRINKWARE, "machine": ("CoffeeMachine",), "table": SURFACE},
    (
        "Make me a cup of coffee.",
        "Could you brew some coffee for me?",
        "I need a coffee to wake up. Can you help?",
        "Can you make coffee in the {mug} with the {machine}?",
        "Please prepare a hot coffee and leave it on the {table}.",
        "I'd love some coffee, would you make it?",
        "How about making me a coffee?",
    ),
)
def _make_coffee(p: PlanBuilder) -> None:
    p.fetch("mug")
    p.put("mug", "machine", "under the spout of")
    p.add("Press", "the brew button of {machine}", "machine")
    p.add("Grasp", "{mug} filled with coffee", "mug")
    p.put("mug", "table")


@family(
    "make_toast",
    ("Kitchen",),
    {"bread": ("Bread",), "knife": ("Knife", "ButterKnife"), "toaster": ("Toaster",), "counter": ("CounterTop",)},
    (
        "Make me some toast.",
        "Could you toast a slice of bread?",
        "I want toast for breakfast.",
        "Can you use the {toaster} to make toast?",
        "Please toast the {bread} for me.",
        "Would you make toast and put it on a plate?",
    ),
    {"plate": ("Plate",)},
)
def _make_toast(p: PlanBuilder) -> None:
    p.fetch("knife")
    p.add("Move", "to {bread}", "bread")
    p.add("Press", "{knife} down to cut a slice of {bread}", "knife", "bread")
    p.put("knife", "counter", move=False)
    p.add("Grasp", "the slice of {bread}", "bread")
    p.put("bread", "toaster", "into")
    p.add("Press", "the lever of {toaster}", "toaster")
    p.add("Lift", "the toasted {bread} out of {toaster}", "bread", "toaster")
    p.put("bread", "plate" if p.has("plate") else "counter")


@family(
    "make_sandwich",
    ("Kitchen",),
    {"bread": ("Bread",), "filling": ("Lettuce", "Tomato"), "plate": ("Plate",)},
    (
        "Make me a sandwich.",
        "Could you prepare a {filling} sandwich?",
        "I'm hungry, can you make a sandwich for me?",
        "Please make a sandwich with {bread} and {filling}.",
        "Can you put together a quick sandwich on the {plate}?",
        "What about a sandwich for lunch?",
    ),
    {"filling2": ("Tomato", "Lettuce", "Egg")},
)
def _make_sandwich(p: PlanBuilder) -> None:
    p.carry("bread", "plate")
    p.carry("filling", "bread", "between the slices of")
    if p.has("filling2"):
        p.carry("filling2", "bread", "between the slices of")


@family(
    "make_salad",
    ("Kitchen",),
    {"lettuce": ("Lettuce",), "tomato": ("Tomato",), "bowl": DISH},
    (
        "Make a salad.",
        "Could you make me a fresh salad?",
        "I want a {lettuce} and {tomato} salad.",
        "Please prepare a salad in the {bowl}.",
        "Can you chop some vegetables for a salad?",
        "How would you make a salad for dinner?",
    ),
    {"knife": ("Knife", "ButterKnife")},
)
def _make_salad(p: PlanBuilder) -> None:
    p.carry("lettuce", "bowl", "into")
    p.carry("tomato", "bowl", "into")
    if p.has("knife"):
        p.fetch("knife")
        p.add("Move", "to {bowl}", "bowl")
        p.add("Press", "{knife} down to chop the vegetables in {bowl}", "knife", "bowl")
        p.put("knife", "bowl", "beside", move=False)


@family(
    "wash_dishes",
    ("Kitchen",),
    {"dish": ("Plate", "Bowl", "Mug", "Cup", "Pan", "Pot"), "sink": SINK, "faucet": ("Faucet",), "counter": ("CounterTop",)},
    (
        "Wash the dishes.",
        "Could you wash the {dish}?",
        "The {dish} is dirty, please clean it.",
        "Can you do the washing up?",
        "Please rinse the {dish} in the {sink}.",
        "Would you clean the dirty {dish} for me?",
    ),
    {"sponge": ("DishSponge",)},
)
def _wash_dishes(p: PlanBuilder) -> None:
    p.fetch("dish")
    p.put("dish", "sink", "into")
    p.water("faucet", on=True)
    if p.has("sponge"):
        p.add("Grasp", "{sponge}", "sponge")
        p.add("Push", "{sponge} across {dish} to scrub it", "sponge", "dish")
        p.add("Release", "{sponge}", "sponge")
    p.water("faucet", on=False)
    p.add("Grasp", "the clean {dish}", "dish")
    p.put("dish", "counter")


@family(
    "boil_water",
    ("Kitchen",),
    {"kettle": ("Kettle", "Pot"), "sink": SINK, "faucet": ("Faucet",), "burner": ("StoveBurner",), "knob": ("StoveKnob",)},
    (
        "Boil some water.",
        "Could you boil water in the {kettle}?",
        "I want to make tea, please heat up some water.",
        "Can you put water on the stove?",
        "Please fill the {kettle} and heat it on the {burner}.",
    ),
)
def _boil_water(p: PlanBuilder) -> None:
    p.fetch("kettle")
    p.add("Move", "to {sink}", "sink")
    p.add("Align", "{kettle} under {faucet}", "kettle", "faucet")
    p.water("faucet", on=True)
    p.water("faucet", on=False)
    p.put("kettle", "burner")
    p.add("Rotate", "{knob} to turn on {burner}", "knob", "burner")


@family(
    "fry_egg",
    ("Kitchen",),
    {"egg": ("Egg",), "pan": ("Pan",), "burner": ("StoveBurner",), "knob": ("StoveKnob",)},
    (
        "Fry an egg.",
        "Could you cook a fried egg for me?",
        "I'd like eggs for breakfast.",
        "Please fry the {egg} in the {pan}.",
        "Can you make me a fried egg?",
    ),
)
def _fry_egg(p: PlanBuilder) -> None:
    p.carry("pan", "burner")
    p.add("Rotate", "{knob} to turn on {burner}", "knob", "burner")
    p.fetch("egg")
    p.add("Move", "to {pan}", "pan")
    p.add("Press", "{egg} against the rim of {pan} to crack it", "egg", "pan")
    p.add("Release", "the shell of {egg}", "egg")
    p.add("Rotate", "{knob} to turn off {burner}", "knob", "burner")


@family(
    "heat_food",
    ("Kitchen",),
    {"food": ("Potato", "Bread", "Egg", "Apple", "Tomato"), "dish": DISH, "microwave": ("Microwave",)},
    (
        "Heat up the {food} in the microwave.",
        "Could you warm up some food for me?",
        "I want a warm {food}.",
        "Please microwave the {food} on the {dish}.",
        "Can you heat the {food}?",
    ),
)
def _heat_food(p: PlanBuilder) -> None:
    p.carry("food", "dish")
    p.add("Grasp", "{dish}", "dish")
    p.add("Lift", "{dish}", "dish")
    p.add("Move", "to {microwave}", "microwave")
    p.add("Pull", "the door of {microwave} open", "microwave")
    p.put("dish", "microwave", "inside", move=False)
    p.add("Push", "the door of {microwave} closed", "microwave")
    p.add("Press", "the start button of {microwave}", "microwave")


@family(
    "store_food",
    ("Kitchen",),
    {"food": ("Apple", "Tomato", "Lettuce", "Egg", "Potato", "Bread"), "fridge": ("Fridge",)},
    (
        "Put the {food} in the fridge.",
        "Could you store the {food} in the {fridge}?",
        "The {food} should be kept cold, please put it away.",
        "Can you keep the {food} fresh for me?",
        "Please put the {food} away in the {fridge}.",
    ),
)
def _store_food(p: PlanBuilder) -> None:
    p.fetch("food")
    p.add("Move", "to {fridge}", "fridge")
    p.add("Pull", "the door of {fridge} open", "fridge")
    p.put("food", "fridge", "inside", move=False)
    p.add("Push", "the door of {fridge} closed", "fridge")


@family(
    "pour_drink",
    ("Kitchen",),
    {"bottle": ("WineBottle", "Bottle"), "mug": DRINKWARE, "counter": ("CounterTop",)},
    (
        "Pour me a drink.",
        "Could you pour something from the {bottle} into the {mug}?",
        "I'm thirsty, can you get me a drink?",
        "Please fill the {mug} from the {bottle}.",
        "Can I have a drink in the {mug}?",
    ),
)
def _pour_drink(p: PlanBuilder) -> None:
    p.fetch("bottle")
    p.add("Move", "to {mug}", "mug")
    p.add("Align", "{bottle} above {mug}", "bottle", "mug")
    p.add("Pour", "the drink from {bottle} into {mug}", "bottle", "mug")
    p.put("bottle", "counter")


@family(
    "set_table",
    ("Kitchen",),
    {"plate": ("Plate",), "table": ("DiningTable",), "cutlery": ("Fork", "Spoon", "ButterKnife")},
    (
        "Set the table for dinner.",
        "Could you lay the table?",
        "Please put a {plate} and a {cutlery} on the {table}.",
        "Dinner is ready soon. Can you set the table?",
        "Can you get the {table} ready for a meal?",
    ),
)
def _set_table(p: PlanBuilder) -> None:
    p.carry("plate", "table")
    p.fetch("cutlery")
    p.put("cutlery", "plate", "beside")


@family(
    "season_food",
    ("Kitchen",),
    {"salt": ("SaltShaker", "PepperShaker"), "dish": ("Pan", "Pot", "Plate", "Bowl"), "counter": ("CounterTop",)},
    (
        "Season the food.",
        "Could you add some seasoning to the {dish}?",
        "The food is bland, please season it.",
        "Please sprinkle from the {salt} over the {dish}.",
    ),
)
def _season_food(p: PlanBuilder) -> None:
    p.fetch("salt")
    p.add("Move", "to {dish}", "dish")
    p.add("Align", "{salt} over {dish}", "salt", "dish")
    p.add("Rotate", "{salt} upside down to sprinkle over {dish}", "salt", "dish")
    p.put("salt", "counter")


@family(
    "slice_food",
    ("Kitchen",),
    {"food": ("Apple", "Tomato", "Potato", "Bread", "Lettuce"), "knife": ("Knife", "ButterKnife"), "counter": ("CounterTop",)},
    (
        "Slice the {food}.",
        "Could you cut the {food} for me?",
        "I'd like the {food} cut into pieces.",
        "Please chop the {food} with the {knife}.",
    ),
)
def _slice_food(p: PlanBuilder) -> None:
    p.carry("food", "counter")
    p.fetch("knife")
    p.add("Align", "{knife} with {food}", "knife", "food")
    p.add("Press", "{knife} down to slice {food}", "knife", "food")
    p.put("knife", "counter", move=False)


@family(
    "water_plant_from_tap",
    ("Kitchen",),
    {"plant": ("HousePlant",), "container": ("Cup", "Mug", "Bowl", "Pot"), "sink": SINK, "faucet": ("Faucet",)},
    (
        "Water the plant.",
        "Could you water the {plant}?",
        "The {plant} looks dry.",
        "Please give the {plant} some water using the {container}.",
        "Can you take care of the plant?",
    ),
)
def _water_plant_tap(p: PlanBuilder) -> None:
    p.fetch("container")
    p.add("Move", "to {sink}", "sink")
    p.add("Align", "{container} under {faucet}", "container", "faucet")
    p.water("faucet", on=True)
    p.water("faucet", on=False)
    p.add("Move", "to {plant}", "plant")
    p.add("Pour", "the water from {container} onto {plant}", "container", "plant")
    p.put("container", "sink", "into")


# --- any room ------------------------------------------------------------------------------


@family(
    "turn_on_light",
    ALL_ROOMS,
    {"switch": ("LightSwitch",)},
    (
        "Turn on the light.",
        "It's too dark in here.",
        "Could you switch the lights on?",
        "Can you make the room brighter?",
        "Please flip the {switch}.",
        "I can't see anything, can you help?",
    ),
    weight=0.25,
)
def _turn_on_light(p: PlanBuilder) -> None:
    p.press("switch", "toggle of")


@family(
    "throw_away",
    ALL_ROOMS,
    {"trash": ("AluminumFoil", "PaperTowelRoll", "Newspaper", "TissueBox", "ToiletPaper", "GarbageBag"), "bin": ("GarbageCan",)},
    (
        "Throw away the {trash}.",
        "Could you put the {trash} in the {bin}?",
        "Please get rid of the {trash}.",
        "Can you clean up the trash?",
        "The {trash} is garbage, throw it out.",
    ),
    weight=0.5,
)
def _throw_away(p: PlanBuilder) -> None:
    p.carry("trash", "bin", "into")


@family(
    "light_candle",
    ("LivingRoom", "Bathroom"),
    {"candle": ("Candle",)},
    (
        "Light the candle.",
        "Could you light the {candle}?",
        "Let's make it cosy in here.",
        "Can you set a relaxing mood?",
    ),
    weight=0.4,
)
def _light_candle(p: PlanBuilder) -> None:
    p.press("candle", "wick switch of")


# --- living room and bedroom ---------------------------------------------------------------

SEAT = ("Sofa", "ArmChair")
STORAGE = ("ShelvingUnit", "Shelf", "Drawer", "Dresser", "SideTable", "CoffeeTable", "TVStand", "Desk")


@family(
    "watch_tv",
    ("LivingRoom", "Bedroom"),
    {"tv": ("Television",), "remote": ("RemoteControl",)},
    (
        "Turn on the TV.",
        "I want to watch TV.",
        "Could you switch on the {tv}?",
        "Can you put the television on for me?",
        "Is there something on TV? Please turn it on.",
        "Please find the {remote} and start the {tv}.",
    ),
    {"seat": SEAT},
)
def _watch_tv(p: PlanBuilder) -> None:
    p.fetch("remote")
    if p.has("seat"):
        p.add("Move", "to {seat}", "seat")
    p.add("Align", "{remote} toward {tv}", "remote", "tv")
    p.add("Press", "the power button of {remote} to turn on {tv}", "remote", "tv")
    if p.has("seat"):
        p.put("remote", "seat", move=False)


@family(
    "read_book",
    ("LivingRoom", "Bedroom"),
    {"book": ("Book", "Newspaper"), "seat": ("Sofa", "ArmChair", "Bed", "Chair")},
    (
        "I want to read.",
        "Could you get me the {book}?",
        "Bring the {book} to the {seat} so I can read.",
        "Can you help me read something?",
        "Please get me something to read.",
    ),
    {"lamp": ("FloorLamp", "DeskLamp")},
)
def _read_book(p: PlanBuilder) -> None:
    if p.has("lamp"):
        p.press("lamp", "switch of")
    p.fetch("book")
    p.put("book", "seat")
    p.add("Rotate", "the cover of {book} open", "book")


SMALL_THINGS = (
    "Book",
    "RemoteControl",
    "KeyChain",
    "CellPhone",
    "CreditCard",
    "Pen",
    "Pencil",
    "Watch",
    "CD",
    "Newspaper",
    "AlarmClock",
    "TeddyBear",
)


@family(
    "tidy_up",
    ("LivingRoom", "Bedroom"),
    {"item": SMALL_THINGS, "item2": SMALL_THINGS, "storage": STORAGE},
    (
        "Tidy up the room.",
        "Could you put the {item} and the {item2} away?",
        "This room is messy, please clean it up.",
        "Can you put the {item} and the {item2} on the {storage}?",
        "Please put things back where they belong.",
        "How about tidying up a bit?",
    ),
    weight=0.6,
)
def _tidy_up(p: PlanBuilder) -> None:
    p.carry("item", "storage")
    p.carry("item2", "storage")


@family(
    "bring_item",
    ("LivingRoom", "Bedroom"),
    {
        "item": ("KeyChain", "CellPhone", "RemoteControl", "Watch", "CreditCard", "Laptop", "TennisRacket", "BasketBall"),
        "place": ("Sofa", "Bed", "CoffeeTable", "SideTable", "Desk", "ArmChair", "DiningTable"),
    },
    (
        "Bring me the {item}.",
        "Where is my {item}? Put it on the {place}.",
        "Could you get the {item} for me?",
        "I'm leaving soon, I need my {item}.",
        "Please fetch the {item} and leave it on the {place}.",
    ),
    weight=0.5,
)
def _bring_item(p: PlanBuilder) -> None:
    p.carry("item", "place")


@family(
    "use_laptop",
    ("LivingRoom", "Bedroom"),
    {"laptop": ("Laptop",), "desk": ("Desk", "DiningTable", "CoffeeTable")},
    (
        "I need to work on the computer.",
        "Could you set up the {laptop} on the {desk}?",
        "Please get the laptop ready for me.",
        "Can you turn on the {laptop}?",
        "I want to check my email.",
    ),
)
def _use_laptop(p: PlanBuilder) -> None:
    p.carry("laptop", "desk")
    p.add("Rotate", "the lid of {laptop} open", "laptop")
    p.add("Press", "the power button of {laptop}", "laptop")


@family(
    "arrange_pillow",
    ("LivingRoom", "Bedroom"),
    {"pillow": ("Pillow",), "seat": ("Sofa", "ArmChair", "Bed")},
    (
        "Put the {pillow} on the {seat}.",
        "Could you arrange the pillows?",
        "Please make the {seat} comfortable.",
        "Can you fluff up the {pillow}?",
    ),
)
def _arrange_pillow(p: PlanBuilder) -> None:
    p.fetch("pillow")
    p.put("pillow", "seat")
    p.add("Align", "{pillow} with the back of {seat}", "pillow", "seat")


@family(
    "water_plant",
    ("LivingRoom",),
    {"plant": ("HousePlant",), "can": ("WateringCan",)},
    (
        "Water the plant.",
        "Could you water the {plant}?",
        "The {plant} looks dry.",
        "Please use the {can} on the {plant}.",
        "Can you take care of the plant?",
    ),
)
def _water_plant(p: PlanBuilder) -> None:
    p.fetch("can")
    p.add("Move", "to {plant}", "plant")
    p.add("Align", "the spout of {can} over {plant}", "can", "plant")
    p.add("Pour", "the water from {can} onto {plant}", "can", "plant")
    p.put("can", "plant", "beside", move=False)


@family(
    "turn_on_lamp",
    ("LivingRoom", "Bedroom"),
    {"lamp": ("FloorLamp", "DeskLamp")},
    (
        "Turn on the lamp.",
        "Could you switch on the {lamp}?",
        "I need some light to read.",
        "Can you make it a bit brighter here?",
    ),
    weight=0.3,
)
def _turn_on_lamp(p: PlanBuilder) -> None:
    p.press("lamp", "switch of")


# --- bedroom -------------------------------------------------------------------------------


@family(
    "set_alarm",
    ("Bedroom",),
    {"clock": ("AlarmClock",), "place": ("SideTable", "Dresser", "Desk", "Shelf")},
    (
        "Set an alarm for tomorrow morning.",
        "Could you set the {clock}?",
        "I have to get up early, please set the alarm.",
        "Can you make sure I wake up on time?",
    ),
)
def _set_alarm(p: PlanBuilder) -> None:
    p.fetch("clock")
    p.add("Rotate", "the knob of {clock} to the wake-up time", "clock")
    p.add("Press", "the alarm button of {clock}", "clock")
    p.put("clock", "place")


@family(
    "make_bed",
    ("Bedroom",),
    {"bed": ("Bed",), "pillow": ("Pillow",)},
    (
        "Make the bed.",
        "Could you tidy the {bed}?",
        "Please straighten the {bed} and put the {pillow} back.",
        "The bed is a mess, can you fix it?",
    ),
)
def _make_bed(p: PlanBuilder) -> None:
    p.add("Move", "to {bed}", "bed")
    p.add("Pull", "the sheet of {bed} straight", "bed")
    p.add("Grasp", "{pillow}", "pillow")
    p.add("Lift", "{pillow}", "pillow")
    p.put("pillow", "bed", "at the head of", move=False)
    p.add("Align", "{pillow} with {bed}", "pillow", "bed")


@family(
    "vacuum",
    ("Bedroom", "LivingRoom"),
    {"vacuum": ("VacuumCleaner",), "floor": ("Floor",)},
    (
        "Vacuum the floor.",
        "Could you clean the {floor}?",
        "The floor is dusty, please vacuum it.",
        "Can you run the {vacuum}?",
    ),
)
def _vacuum(p: PlanBuilder) -> None:
    p.add("Move", "to {vacuum}", "vacuum")
    p.add("Grasp", "the handle of {vacuum}", "vacuum")
    p.add("Press", "the power button of {vacuum}", "vacuum")
    p.add("Push", "{vacuum} across {floor}", "vacuum", "floor")
    p.add("Press", "the power button of {vacuum} again to turn it off", "vacuum")
    p.add("Release", "{vacuum}", "vacuum")


@family(
    "laundry",
    ("Bedroom", "Bathroom"),
    {"cloth": ("Cloth", "Towel"), "hamper": ("LaundryHamper",)},
    (
        "Put the dirty clothes in the hamper.",
        "Could you put the {cloth} in the {hamper}?",
        "Please collect the laundry.",
        "Can you clean up the dirty {cloth}?",
    ),
)
def _laundry(p: PlanBuilder) -> None:
    p.carry("cloth", "hamper", "into")


@family(
    "teddy_to_bed",
    ("Bedroom",),
    {"toy": ("TeddyBear",), "bed": ("Bed",)},
    (
        "Put the {toy} on the bed.",
        "Could you bring the {toy} to the {bed}?",
        "My kid wants the teddy bear for the night.",
    ),
)
def _teddy(p: PlanBuilder) -> None:
    p.carry("toy", "bed")


# --- bathroom ------------------------------------------------------------------------------


@family(
    "take_shower",
    ("Bathroom",),
    {"shower": ("ShowerHead",), "towel": ("Towel", "HandTowel")},
    (
        "I want to take a shower.",
        "Could you get the shower ready?",
        "Please turn on the {shower} and get me a {towel}.",
        "Can you prepare a shower for me?",
        "I'm going to shower, can you help?",
    ),
    {"curtain": ("ShowerCurtain", "ShowerDoor"), "soap": ("SoapBar", "SoapBottle")},
)
def _take_shower(p: PlanBuilder) -> None:
    if p.has("curtain"):
        p.add("Move", "to {curtain}", "curtain")
        p.add("Pull", "{curtain} open", "curtain")
    p.add("Move", "to {shower}", "shower")
    p.add("Rotate", "the handle of {shower} to turn the water on", "shower")
    if p.has("soap"):
        p.carry("soap", "shower", "within reach of")
    p.fetch("towel")
    p.put("towel", "shower", "near")


@family(
    "wash_hands",
    ("Bathroom",),
    {"sink": SINK, "faucet": ("Faucet",), "soap": ("SoapBar", "SoapBottle")},
    (
        "I want to wash my hands.",
        "Could you help me wash my hands?",
        "Please get the {soap} and turn on the tap.",
        "My hands are dirty, what should I do?",
        "Can you prepare the {sink} for hand washing?",
    ),
    {"towel": ("HandTowel", "Towel")},
)
def _wash_hands(p: PlanBuilder) -> None:
    p.add("Move", "to {sink}", "sink")
    p.water("faucet", on=True)
    p.add("Grasp", "{soap}", "soap")
    p.add("Press", "{soap} to get some soap", "soap")
    p.add("Release", "{soap}", "soap")
    p.water("faucet", on=False)
    if p.has("towel"):
        p.fetch("towel")
        p.put("towel", "sink", "beside", move=False)


@family(
    "clean_toilet",
    ("Bathroom",),
    {"toilet": ("Toilet",), "brush": ("ScrubBrush",)},
    (
        "Clean the toilet.",
        "Could you scrub the {toilet}?",
        "The toilet is dirty, please clean it.",
        "Can you use the {brush} on the {toilet}?",
    ),
    {"spray": ("SprayBottle",)},
)
def _clean_toilet(p: PlanBuilder) -> None:
    if p.has("spray"):
        p.fetch("spray")
        p.add("Move", "to {toilet}", "toilet")
        p.add("Press", "the trigger of {spray} over {toilet}", "spray", "toilet")
        p.put("spray", "toilet", "beside", move=False)
    p.fetch("brush")
    p.add("Move", "to {toilet}", "toilet")
    p.add("Push", "{brush} around the bowl of {toilet}", "brush", "toilet")
    p.put("brush", "toilet", "beside", move=False)
    p.add("Press", "the flush lever of {toilet}", "toilet")


@family(
    "unclog_toilet",
    ("Bathroom",),
    {"toilet": ("Toilet",), "plunger": ("Plunger",)},
    (
        "The toilet is clogged.",
        "Could you unclog the {toilet}?",
        "Please fix the blocked toilet with the {plunger}.",
    ),
)
def _unclog(p: PlanBuilder) -> None:
    p.fetch("plunger")
    p.add("Move", "to {toilet}", "toilet")
    p.add("Align", "{plunger} with the drain of {toilet}", "plunger", "toilet")
    p.add("Push", "{plunger} down into {toilet}", "plunger", "toilet")
    p.add("Pull", "{plunger} up", "plunger")
    p.put("plunger", "toilet", "beside", move=False)
    p.add("Press", "the flush lever of {toilet}", "toilet")


@family(
    "flush_toilet",
    ("Bathroom",),
    {"toilet": ("Toilet",)},
    ("Flush the toilet.", "Could you flush the {toilet}?", "Somebody forgot to flush."),
    weight=0.4,
)
def _flush(p: PlanBuilder) -> None:
    p.press("toilet", "flush lever of")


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
    p.fetch("paper")
    p.add("Move", "to {hanger}", "hanger")
    p.add("Align", "{paper} with {hanger}", "paper", "hanger")
    p.put("paper", "hanger", "onto", move=False)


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


@family(
    "clean_mirror",
    ("Bathroom", "Bedroom", "LivingRoom", "Kitchen"),
    {"mirror": ("Mirror",), "spray": ("SprayBottle",), "cloth": ("Cloth", "DishSponge", "PaperTowelRoll")},
    (
        "Clean the mirror.",
        "Could you wipe the {mirror}?",
        "The mirror is smudged, please clean it.",
        "Can you polish the {mirror} with the {cloth}?",
    ),
)
def _clean_mirror(p: PlanBuilder) -> None:
    p.fetch("spray")
    p.add("Move", "to {mirror}", "mirror")
    p.add("Press", "the trigger of {spray} toward {mirror}", "spray", "mirror")
    p.put("spray", "mirror", "below", move=False)
    p.fetch("cloth")
    p.add("Move", "to {mirror}", "mirror")
    p.add("Push", "{cloth} across {mirror} to wipe it", "cloth", "mirror")
    p.add("Release", "{cloth}", "cloth")


@family(
    "take_bath",
    ("Bathroom",),
    {"tub": ("Bathtub", "BathtubBasin"), "faucet": ("Faucet",)},
    (
        "I want to take a bath.",
        "Could you run a bath for me?",
        "Please fill the {tub} with water.",
    ),
)
def _take_bath(p: PlanBuilder) -> None:
    p.add("Move", "to {tub}", "tub")
    p.water("faucet", on=True)
    p.water("faucet", on=False)

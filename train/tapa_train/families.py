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

from tapa_shared.ithor import ROOM_TYPES, SAME_FIXTURE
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
        self.goals.append([predicate, *(list(SAME_FIXTURE[a]) if a in SAME_FIXTURE else a for a in args)])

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
    # simple families that end with both hands free can be chained into compound instructions ("... and ...")
    composable: bool = False


# More ways people ask for each family's task (imperative, polite, indirect, everyday names); added
# to the phrasings written with the family below. Placeholders are the family's required roles.
MORE_PHRASINGS: dict[str, tuple[str, ...]] = {
    "put_on": (
        "Set the {item} down on the {dest}.",
        "Would you mind putting the {item} on the {dest}?",
        "Leave the {item} on the {dest}.",
        "Grab the {item} and put it on the {dest}.",
        "The {item} should be on the {dest}.",
        "Take the {item} over to the {dest}.",
        "I'd like the {item} moved to the {dest}.",
    ),
    "put_away": (
        "Stick the {item} in the {dest}.",
        "Would you mind putting the {item} back in the {dest}?",
        "Store the {item} in the {dest}.",
        "Keep the {item} in the {dest} for now.",
        "The {item} goes in the {dest}, please put it there.",
        "Put the {item} back in the {dest} and close it.",
    ),
    "put_two": (
        "Take the {item} and the {item2} to the {dest}.",
        "Would you mind moving the {item} and the {item2} to the {dest}?",
        "Both the {item} and the {item2} belong on the {dest}.",
        "Put the {item} on the {dest}, and the {item2} too.",
        "Grab the {item} and the {item2} and leave them on the {dest}.",
        "I want the {item} and the {item2} on the {dest}.",
    ),
    "bring": (
        "Get me the {item}.",
        "Give me the {item}.",
        "Would you mind bringing me the {item}?",
        "I'd like the {item}, please.",
        "Fetch the {item}.",
        "Can I have the {item}?",
        "I can't find the {item}, could you bring it over?",
        "Grab the {item} for me.",
    ),
    "switch_on": (
        "Power on the {dev}.",
        "Would you mind turning on the {dev}?",
        "Turn the {dev} on.",
        "Can you switch the {dev} on for me?",
        "Get the {dev} going.",
        "I need the {dev} on.",
    ),
    "switch_off": (
        "Turn the {dev} off.",
        "Would you mind switching off the {dev}?",
        "Shut the {dev} off.",
        "Power off the {dev}.",
        "Nobody needs the {dev} on, please turn it off.",
        "The {dev} doesn't need to be on, switch it off.",
    ),
    "open": (
        "Open up the {thing}.",
        "Would you mind opening the {thing}?",
        "I need the {thing} open.",
        "Get the {thing} open for me.",
        "Leave the {thing} open.",
        "Can you open up the {thing}?",
    ),
    "close": (
        "Close the {thing}, it's open.",
        "Would you mind closing the {thing}?",
        "Someone left the {thing} open, close it.",
        "Shut the {thing}.",
        "Can you shut the {thing}?",
        "The {thing} is open, please close it.",
    ),
    "slice": (
        "Cut up the {food}.",
        "Would you mind slicing the {food}?",
        "Chop up the {food} for me.",
        "I need the {food} sliced.",
        "Slice the {food} with the {knife}.",
        "Get the {knife} and cut the {food}.",
    ),
    "make_coffee": (
        "Brew a coffee in the {mug}.",
        "Would you mind making some coffee?",
        "I could really use a coffee.",
        "Put the {mug} in the {machine} and start it.",
        "Use the {machine} to make coffee.",
        "Coffee, please.",
    ),
    "bring_coffee": (
        "Bring me a coffee.",
        "Would you mind making me a coffee and bringing it over?",
        "I need caffeine, get me a cup of coffee.",
        "Make a coffee in the {machine} and give it to me.",
        "Can I get a coffee, please?",
        "I'm so sleepy, a coffee would help.",
    ),
    "make_toast": (
        "Toast some bread for me.",
        "Would you mind making toast?",
        "I'd like a slice of toast.",
        "Slice the {bread} and put it in the {toaster}.",
        "Put a slice of bread in the {toaster}.",
        "Toast, please.",
    ),
    "make_sandwich": (
        "Make a sandwich with the {filling}.",
        "Would you mind making me a sandwich?",
        "I'd like a sandwich.",
        "Can you put together a sandwich for me?",
        "Prepare a sandwich on the {plate}.",
        "I could eat a sandwich.",
    ),
    "make_salad": (
        "Make me a salad.",
        "Would you mind preparing a salad?",
        "I'd like a salad with {tomato}.",
        "Chop the {lettuce} and the {tomato} for a salad.",
        "Can you toss together a salad in the {bowl}?",
        "I feel like having a salad.",
    ),
    "wash": (
        "Rinse the {item} under the tap.",
        "Would you mind washing the {item}?",
        "Clean the {item} in the {sink}.",
        "The {item} needs washing.",
        "Put the {item} in the {sink} and run the water.",
        "Give the {item} a rinse.",
    ),
    "boil_water": (
        "Heat some water.",
        "Would you mind boiling some water?",
        "Put the {kettle} of water on the stove.",
        "I'd like a cup of tea, can you boil water?",
        "Fill the {kettle} with water and put it on the stove.",
        "Get some water boiling.",
    ),
    "cook_in_pot": (
        "Cook the {food} in the {pot}.",
        "Would you mind boiling the {food}?",
        "Boil the {food} in the {pot}.",
        "Put the {food} in a pot of water and cook it.",
        "I'd like the {food} boiled.",
        "Can you boil the {food} for dinner?",
    ),
    "fry_egg": (
        "Fry the {egg} in the {pan}.",
        "Would you mind frying an egg?",
        "Make me a fried egg.",
        "Cook the {egg} in the {pan}.",
        "I want a fried egg.",
        "Can you fry an egg for breakfast?",
    ),
    "heat_food": (
        "Warm the {food} up.",
        "Would you mind heating up the {food}?",
        "Put the {food} in the {microwave} and heat it.",
        "The {food} is cold, can you warm it up?",
        "Microwave the {food}.",
        "Heat the {food} up in the {microwave}.",
    ),
    "pour_drink": (
        "Pour a drink into the {mug}.",
        "Would you mind pouring me a drink?",
        "Get me something to drink.",
        "I'm so thirsty.",
        "Fill the {mug} from the {bottle}.",
        "Pour me a glass and bring it over.",
    ),
    "water_plant_from_tap": (
        "Give the {plant} some water.",
        "Would you mind watering the {plant}?",
        "The {plant} needs water.",
        "Fill the {container} at the tap and water the {plant}.",
        "Water the {plant}.",
        "The plant is drying out, can you water it?",
    ),
    "set_table": (
        "Lay the table.",
        "Would you mind setting the table?",
        "Put the {plate} and the {cutlery} on the {table}.",
        "Set a {plate} on the {table}.",
        "Get the table ready for dinner.",
        "We're about to eat, can you set the table?",
    ),
    "watch_tv": (
        "Turn on the telly.",
        "Would you mind putting the TV on?",
        "Switch on the {tv} with the {remote}.",
        "I'd like to watch something.",
        "Put the TV on.",
        "Use the {remote} to turn on the {tv}.",
    ),
    "read_book": (
        "I'd like to read a bit.",
        "Would you mind bringing me the {book} and turning on the {lamp}?",
        "Turn on the {lamp} and hand me the {book}.",
        "I can't see well enough to read, and I need the {book}.",
        "Switch on the {lamp} and bring the {book} over.",
        "Get me the {book} and some light.",
    ),
    "use_laptop": (
        "Set up the {laptop} for me.",
        "Would you mind getting the laptop ready?",
        "Put the {laptop} on the {desk} and turn it on.",
        "I have some work to do on the laptop.",
        "Open the {laptop} on the {desk} and start it.",
        "Get the computer ready on the {desk}.",
    ),
    "water_plant": (
        "Give the {plant} some water.",
        "Would you mind watering the {plant}?",
        "The {plant} needs water.",
        "Water the {plant} with the {can}.",
        "Water the {plant}.",
        "The plant is drying out, can you water it?",
    ),
    "go_to_sleep": (
        "Time for bed, turn off the lights.",
        "Would you mind switching off all the lights?",
        "It's too bright in here, I want to sleep.",
        "Switch off the {lamp} and the {switch}.",
        "I'm off to bed.",
        "Make it dark in here, please.",
    ),
    "take_shower": (
        "Get the shower running.",
        "Would you mind turning on the shower?",
        "I need a shower.",
        "Open the {curtain} and start the {shower}.",
        "Start the shower for me.",
        "I'm all sweaty, I want a shower.",
    ),
    "wash_hands": (
        "Turn on the tap and give me the {soap}.",
        "Would you mind helping me wash my hands?",
        "My hands are sticky.",
        "Run the tap and pass me the {soap}.",
        "I need to wash my hands.",
        "My hands are dirty.",
    ),
    "throw_away": (
        "Bin the {trash}.",
        "Would you mind throwing away the {trash}?",
        "Put the {trash} in the {bin}.",
        "The {trash} goes in the {bin}.",
        "Toss the {trash} in the {bin}.",
        "Dump the {trash} in the {bin}.",
    ),
    "hang_towel": (
        "Hang the {towel} on the {holder}.",
        "Would you mind hanging up the towel?",
        "Put the {towel} back on the {holder}.",
        "The {towel} is on the floor, hang it up.",
        "Hang up the {towel}.",
        "Can you hang the {towel} on the {holder}?",
    ),
    "replace_toilet_paper": (
        "Put a new roll of toilet paper on the {hanger}.",
        "Would you mind replacing the toilet paper?",
        "The toilet paper ran out.",
        "Put the {paper} on the {hanger}.",
        "Hang a fresh toilet roll.",
        "There's no toilet paper left, please put a new one up.",
    ),
    "take_bath": (
        "Run me a bath.",
        "Would you mind running a bath?",
        "Fill the {tub} for a bath.",
        "I'd like to have a bath.",
        "Turn on the tap of the {tub}.",
        "Start filling the {tub}.",
        "I need a long hot bath.",
    ),
}


FAMILIES: list[Family] = []


def family(name: str, rooms: tuple[str, ...], roles: dict, phrasings: tuple[str, ...], **kw):
    def register(build: Builder) -> Builder:
        FAMILIES.append(Family(name, rooms, roles, build, phrasings + MORE_PHRASINGS.get(name, ()), **kw))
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
    composable=True,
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
    composable=True,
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
    composable=True,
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
    composable=True,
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

"""Instruction families of the expert generator: what people ask for in each room type and how a
robot with the paper's atomic actions does it with the objects that are actually there.

A family names *roles* (``mug``: Mug or Cup) bound to listed objects, phrasings (requests,
commands, questions and indirect wishes, as the paper asks) and a plan that writes the steps
*and* the goal conditions they reach, in TaPA-Bench's task format (``["placed", "Mug",
"CoffeeMachine"]``). The families are data, ``families.toml`` (its header says the format); this
module has the object classes its roles name, and ``PlanBuilder``, whose methods a plan calls.
Step sentences use ``{role}`` placeholders filled with natural names, so a plan only names
objects of its list. The steps follow the judge's action semantics (tapa_shared.actions): Place
frees the hand, a Release at the person delivers, a held knife plus Press on a sliceable food
cuts it, a running faucet fills what stands in a basin, and switching follows the words "on"/"off".
"""

from __future__ import annotations

import dataclasses
import random
import tomllib
from importlib import resources

from tapa_shared.ithor import OBJECT_TYPES, ROOM_TYPES, SAME_FIXTURE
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
    """Steps and goal for one role binding; ``{role}`` in a sentence becomes ``the <natural name>``.

    A family's plan is a list of calls of the methods in ``PLAN_CALLS``, in order."""

    def __init__(self, binding: dict[str, str], rng: random.Random):
        self.b = dict(binding, person=PERSON)
        self.rng = rng
        self.steps: list[Step] = []
        self.goals: list[list] = []
        self.inits: list[list] = []

    def add(self, action: str, text: str, *roles: str) -> None:
        names = {r: "the " + natural_name(t) for r, t in self.b.items()}
        self.steps.append(Step(action, [self.b[r] for r in roles], f"{action} {text.format(**names)}"))

    def goal(self, predicate: str, *roles: str) -> None:
        args = [self.b[r] for r in roles]
        self.goals.append([predicate, *(list(SAME_FIXTURE[a]) if a in SAME_FIXTURE else a for a in args)])

    def init(self, predicate: str, *roles: str) -> None:
        self.inits.append([predicate, *(self.b[r] for r in roles)])

    # --- macros shared by the families -------------------------------------------------
    def move_to(self, role: str) -> None:
        self.add("Move", f"to {{{role}}}", role)

    def fetch(self, role: str) -> None:
        self.move_to(role)
        self.add("Grasp", f"{{{role}}}", role)

    def put(self, role: str, dest: str) -> None:
        """Carry the held ``role`` to ``dest`` and place it there (opening and closing a closable one)."""
        self.move_to(dest)
        closable = self.b[dest] in CLOSABLE_FOR
        if closable:
            self.add("Pull", f"{{{dest}}} open", dest)
        prep = "in" if closable or self.b[dest] in (*BASINS, "Toaster", "CoffeeMachine", "Pot", "Pan", "Bowl") else "on"
        self.add("Place", f"{{{role}}} {prep} {{{dest}}}", role, dest)
        if closable:
            self.add("Push", f"{{{dest}}} closed", dest)

    def carry(self, role: str, dest: str) -> None:
        self.fetch(role)
        self.put(role, dest)

    def put_both(self, role: str, role2: str, dest: str) -> None:
        """Both to ``dest``: a closable one is opened once for the two (and has to end closed), else one at a time."""
        if self.b[dest] not in CLOSABLE_FOR:
            self.carry(role, dest)
            self.carry(role2, dest)
            return
        self.fetch(role)
        self.add("Grasp", f"{{{role2}}}", role2)
        self.move_to(dest)
        self.add("Pull", f"{{{dest}}} open", dest)
        self.add("Place", f"{{{role}}} in {{{dest}}}", role, dest)
        self.add("Place", f"{{{role2}}} in {{{dest}}}", role2, dest)
        self.add("Push", f"{{{dest}}} closed", dest)
        self.goal("closed", dest)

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
        self.move_to(food)
        self.add("Press", f"{{{knife}}} down to slice {{{food}}}", knife, food)

    def slice_two_onto(self, first: str, second: str, dest: str) -> None:
        """Fetch the knife, slice both, lay the knife on the counter and both slices on ``dest``; with the goals."""
        self.fetch("knife")
        self.slice(first, "knife")
        self.slice(second, "knife")
        self.put("knife", "counter")
        self.add("Grasp", f"{{{first}}}", first)
        self.add("Grasp", f"{{{second}}}", second)
        self.move_to(dest)
        self.add("Place", f"{{{first}}} on {{{dest}}}", first, dest)
        self.add("Place", f"{{{second}}} on {{{dest}}}", second, dest)
        for role in (first, second):
            self.goal("sliced", role)
            self.goal("placed", role, dest)

    def fill_at_tap(self, vessel: str) -> None:
        """Stand ``vessel`` in the sink, run the faucet and take it back up full (roles ``sink``, ``faucet``)."""
        self.carry(vessel, "sink")
        self.switch("faucet", on=True)
        self.switch("faucet", on=False)
        self.add("Grasp", f"{{{vessel}}} full of water", vessel)


PLAN_CALLS = frozenset(
    ("add", "goal", "init", "move_to", "fetch", "put", "carry", "put_both", "deliver", "switch", "slice",
     "slice_two_onto", "fill_at_tap")
)  # fmt: skip

# The names a role's types in families.toml may use for a whole class.
CLASSES: dict[str, tuple[str, ...]] = {
    "SMALL": SMALL, "SURFACES": SURFACES, "BASINS": BASINS, "FOOD": FOOD, "SLICEABLE": SLICEABLE, "KNIVES": KNIVES,
    "DRINKWARE": DRINKWARE, "CLOSABLE": tuple(CLOSABLE_FOR), "PRESS_SWITCHES": PRESS_SWITCHES, "ROTARY": ROTARY,
    "OPENABLE": OPENABLE,
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Family:
    name: str
    rooms: tuple[str, ...]
    roles: dict[str, tuple[str, ...]]  # role -> acceptable types, any one present suffices
    plan: tuple[tuple, ...]  # (PlanBuilder method, its arguments...) in order
    phrasings: tuple[str, ...]
    # relative chance of being drawn for a list where it applies
    weight: float = 1.0
    # a role whose receptacle, when it is a closable one, must take what every other role is bound to
    fit_in: str = ""
    # simple families that end with both hands free can be chained into compound instructions ("... and ...")
    composable: bool = False

    def fits(self, binding: dict[str, str]) -> bool:
        holds = CLOSABLE_FOR.get(binding.get(self.fit_in, ""))
        return holds is None or all(t in holds for role, t in binding.items() if role != self.fit_in)

    def build(self, p: PlanBuilder) -> None:
        for method, *args in self.plan:
            getattr(p, method)(*args)


REQUIRED = ("name", "rooms", "roles", "plan", "phrasings")


class FamilyError(ValueError):
    """A family of families.toml that cannot work; the message names it and what is wrong."""


def _types(names: list[str]) -> tuple[str, ...]:
    out: list[str] = []
    for name in names:
        if name in CLASSES:
            out += CLASSES[name]
        elif name in OBJECT_TYPES:
            out.append(name)
        else:
            raise FamilyError(f"{name!r} is neither an object type nor a class ({', '.join(CLASSES)})")
    if not out:
        raise FamilyError("a role with no types can never be bound")
    return tuple(out)


def _family(spec: dict) -> Family:
    missing = [key for key in REQUIRED if key not in spec]
    if missing:
        raise FamilyError(f"missing keys: {', '.join(missing)}")
    unknown = set(spec) - {f.name for f in dataclasses.fields(Family)}
    if unknown:
        raise FamilyError(f"unknown keys: {', '.join(sorted(unknown))}")
    rooms = ROOM_TYPES if spec["rooms"] == "all" else tuple(spec["rooms"])
    if not set(rooms) <= set(ROOM_TYPES):
        raise FamilyError(f'rooms must be "all" or some of {", ".join(ROOM_TYPES)}, got {spec["rooms"]!r}')
    calls = [call[0] for call in spec["plan"] if call[0] not in PLAN_CALLS]
    if calls:
        raise FamilyError(f"no plan call {calls[0]!r} (one of {', '.join(sorted(PLAN_CALLS))})")
    fam = Family(
        name=spec["name"],
        rooms=rooms,
        roles={role: _types(types) for role, types in spec["roles"].items()},
        plan=tuple(tuple(call) for call in spec["plan"]),
        phrasings=tuple(spec["phrasings"]),
        weight=spec.get("weight", 1.0),
        fit_in=spec.get("fit_in", ""),
        composable=spec.get("composable", False),
    )
    if fam.fit_in and fam.fit_in not in fam.roles:
        raise FamilyError(f"fit_in {fam.fit_in!r} is not one of its roles")
    try:  # the plan runs, naming only the family's roles, with each role bound to its first type
        fam.build(PlanBuilder({role: types[0] for role, types in fam.roles.items()}, random.Random(0)))
    except (KeyError, TypeError) as exc:
        raise FamilyError(f"its plan does not run: {type(exc).__name__}: {exc}") from None
    return fam


def parse(text: str) -> list[Family]:
    """The families of a ``families.toml`` text, in order; a wrong one is a FamilyError naming it."""
    families = []
    for number, spec in enumerate(tomllib.loads(text)["family"], 1):
        try:
            families.append(_family(spec))
        except FamilyError as exc:
            raise FamilyError(f"families.toml, family {spec.get('name', number)!r}: {exc}") from None
    return families


FAMILIES: list[Family] = parse(resources.files("tapa_train").joinpath("families.toml").read_text(encoding="utf-8"))

"""Small hand-made scenes (lists of ObjectInfo) for executor and judge unit tests."""

from __future__ import annotations

from tapa_shared.schemas import ObjectInfo

FLAGS = {"P": "pickupable", "O": "openable", "T": "toggleable", "S": "sliceable", "R": "receptacle"}


def obj(object_type: str, flags: str = "", on: str = "", n: int = 0) -> ObjectInfo:
    """``obj("Apple", "PS", on="CounterTop|0")``: id ``Apple|<n>``, flags by letter, one parent id."""
    return ObjectInfo(
        object_id=f"{object_type}|{n}",
        object_type=object_type,
        position=(float(n), 0.0, 0.0),
        size=(0.1, 0.1, 0.1),
        parents=[on] if on else [],
        **{FLAGS[c]: True for c in flags},
    )


def kitchen() -> list[ObjectInfo]:
    return [
        obj("Floor", "R"),
        obj("CounterTop", "R"),
        obj("Fridge", "OR"),
        obj("Microwave", "OTR", on="CounterTop|0"),
        obj("CoffeeMachine", "TR", on="CounterTop|0"),
        obj("SinkBasin", "R"),
        obj("Faucet", "T"),
        obj("StoveBurner", "R"),
        obj("StoveKnob", "T"),
        obj("StoveKnob", "T", n=1),
        obj("LightSwitch", "T"),
        obj("Cabinet", "OR"),
        obj("Apple", "PS", on="CounterTop|0"),
        obj("Bread", "PS", on="CounterTop|0"),
        obj("Egg", "PS", on="Fridge|0"),
        obj("Mug", "PR", on="Cabinet|0"),
        obj("Knife", "P", on="CounterTop|0"),
        obj("Plate", "PR", on="CounterTop|0"),
        obj("Pot", "PR", on="StoveBurner|0"),
        obj("WineBottle", "P", on="CounterTop|0"),
        obj("Kettle", "PO", on="CounterTop|0"),
    ]

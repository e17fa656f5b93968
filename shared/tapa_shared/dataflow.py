"""The dataflow of the system, from the declarations in ``keys.COMPONENTS``: text and a PNG.

The text reads like a dora dataflow file: one entry per component, the endpoints it serves
(key, request and reply types) and the endpoints it calls, by name.
"""

from __future__ import annotations

from pathlib import Path

from .endpoint import Component
from .keys import COMPONENTS


def _type(kind) -> str:
    return getattr(kind, "__name__", str(kind))


def text(components: dict[str, Component] = COMPONENTS) -> str:
    lines = ["components:"]
    for c in components.values():
        lines.append(f"  - id: {c.name}  # {c.summary}")
        if c.serves:
            lines.append("    serves:")
            for e in c.serves:
                stream = "Progress* + " if e.streaming else ""
                lines.append(f"      {e.name}: {e.template}  ({_type(e.request)} -> {stream}{_type(e.reply)})")
        if c.calls:
            lines.append("    calls: [" + ", ".join(e.name for e in c.calls) + "]")
    return "\n".join(lines) + "\n"


def edges(components: dict[str, Component] = COMPONENTS) -> list[tuple[str, str, str]]:
    """(caller, callee, endpoint name) for every declared call."""
    return [(c.name, e.owner, e.name) for c in components.values() for e in c.calls]


def layers(components: dict[str, Component] = COMPONENTS) -> list[list[str]]:
    """Components by depth: callers above what they call; the router alone at the bottom."""
    depth: dict[str, int] = {}

    def level(name: str) -> int:
        if name not in depth:
            depth[name] = 0  # the graph has no cycle; this guards the recursion anyway
            callees = {e.owner for e in components[name].calls}
            depth[name] = 1 + max((level(n) for n in callees), default=-1)
        return depth[name]

    names = [n for n in components if n != "router"]
    top = max(level(n) for n in names)
    rows: list[list[str]] = [[] for _ in range(top + 1)]
    for name in names:
        rows[top - level(name)].append(name)
    return [*rows, ["router"]] if "router" in components else rows


def png(path: str | Path, components: dict[str, Component] = COMPONENTS) -> Path:
    """Draw the graph: boxes per component by layer, one arrow per (caller, callee) with its endpoints."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = layers(components)
    where: dict[str, tuple[float, float]] = {}
    for r, row in enumerate(rows):
        for i, name in enumerate(row):
            where[name] = ((i + 1) / (len(row) + 1), 1.0 - (r + 0.5) / len(rows))
    fig, ax = plt.subplots(figsize=(11, 8), dpi=100)
    ax.set_axis_off()
    pairs: dict[tuple[str, str], list[str]] = {}
    for caller, callee, name in edges(components):
        pairs.setdefault((caller, callee), []).append(name.split(".", 1)[1])
    depth = {name: r for r, row in enumerate(rows) for name in row}
    for (caller, callee), names in pairs.items():
        (x0, y0), (x1, y1) = where[caller], where[callee]
        # An arrow past a layer bows outwards, around the boxes of the layer it skips.
        bow = 0.0 if depth[callee] - depth[caller] < 2 else (0.35 if x1 >= x0 else -0.35)
        style = {"arrowstyle": "->", "color": "#555", "connectionstyle": f"arc3,rad={bow}"}
        ax.annotate("", (x1, y1 + 0.035), (x0, y0 - 0.035), arrowprops=style)
        # The middle of an arc3 curve is half its bow along the normal of the chord.
        mx, my = (x0 + x1) / 2 + bow / 2 * (y1 - y0), (y0 + y1) / 2 - bow / 2 * (x1 - x0)
        ax.text(mx, my, "\n".join(names), fontsize=7, ha="center", va="center", color="#333",
                bbox={"boxstyle": "round", "fc": "white", "ec": "none", "alpha": 0.8})  # fmt: skip
    for name, (x, y) in where.items():
        served = len(components[name].serves)
        label = f"{name}\n{served} endpoint{'s' if served != 1 else ''}" if served else name
        ax.text(x, y, label, ha="center", va="center", fontsize=10, bbox={"boxstyle": "round", "fc": "#dde8f5"})
    ax.set_title("TaPA dataflow (tapa graph): arrows are calls, labelled with the endpoints called")
    out = Path(path)
    fig.savefig(out, bbox_inches="tight")
    plt.close(fig)
    return out

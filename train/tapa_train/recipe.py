"""Recipes: one TOML file with ``[data]``, ``[tune]`` and ``[export]`` that reproduces a model.

``--recipe default`` names a recipe shipped in this package (``recipes/default.toml``); any other
value is a path. Values can be overridden by the environment (``TAPA_TUNE_MAX_STEPS=20``, see
tapa_shared.config).
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

from tapa_shared import config

from .tune import TuneConfig


@dataclasses.dataclass
class DataConfig:
    total: int = 6400
    per_list: int = 3
    seed: int = 0
    out_dir: str = "artifacts/train/data"
    # the expert generator's mix (expert.Mix): what teaches the planner words and lists it never saw
    compound_share: float = 0.35  # lists that get one compound request (two or three sub-tasks)
    three_part_share: float = 0.25  # of the compounds, those with three parts
    perception_share: float = 0.3  # samples whose list has detector-like drops, false positives, order
    dress_share: float = 0.6  # phrasings wrapped with fillers, politeness frames, case/punctuation noise
    alias_share: float = 0.35  # object mentions by an everyday name ("tap", "telly") instead of the listed one

    def mix(self):
        from .expert import Mix

        return Mix(**{f.name: getattr(self, f.name) for f in dataclasses.fields(Mix)})


@dataclasses.dataclass
class ExportConfig:
    kind: str = "lora"
    outtype: str = "f16"
    path: str = "artifacts/train/model.gguf"


@dataclasses.dataclass
class Recipe:
    path: Path
    data: DataConfig
    tune: TuneConfig
    export: ExportConfig


def recipe_path(name: str) -> Path:
    shipped = resources.files("tapa_train").joinpath("recipes", f"{name}.toml")
    if shipped.is_file():
        return Path(str(shipped))
    path = Path(name)
    if not path.is_file():
        raise config.ConfigError(f"no recipe {name!r}: neither a shipped recipe nor a file")
    return path


def load(name: str) -> Recipe:
    path = recipe_path(name)
    return Recipe(
        path=path,
        data=config.load(DataConfig, "data", path),
        tune=config.load(TuneConfig, "tune", path),
        export=config.load(ExportConfig, "export", path),
    )

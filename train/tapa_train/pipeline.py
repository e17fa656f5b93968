"""The expert dataset in one call: augmented lists -> expert candidates -> filter -> JSONL + card."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tqdm import tqdm

from . import augment, card, dataset, expert, filters
from .recipe import DataConfig


def build_expert_dataset(cfg: DataConfig, progress: bool = True) -> dict:
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lists = augment.expand(cfg.total, cfg.seed)
    lists = tqdm(lists, total=cfg.total, desc="lists", file=sys.stderr, disable=not progress)
    report = filters.Report()
    candidates = expert.generate(lists, cfg.per_list, cfg.seed, cfg.mix())
    n = dataset.write(out / "dataset.jsonl", filters.run(candidates, report))
    summary = {"config": vars(cfg), "samples": n, "filter": report.as_dict()}
    (out / "filter_report.json").write_text(json.dumps(summary, indent=2))
    card.write_card(out / "dataset.jsonl", out, report.as_dict())
    return summary

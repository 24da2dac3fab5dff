"""Seed ranges and config grids, parsed from the text a command line gives (a bad text is a
``ValueError`` that says what was expected; :func:`hpcommon.options.argument_type` turns it
into the option's error)."""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from typing import Any

from hprnnpb import FitConfig

__all__ = ["grid_configs", "parse_grid", "parse_seeds"]

#: The FitConfig fields a grid may vary.
_FIELDS = set(FitConfig.defaults())


def parse_seeds(text: str) -> list[int]:
    """``"0-9"`` -> 0..9, ``"1,4,7"`` -> [1, 4, 7], ``"3"`` -> [3]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            seeds += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise ValueError(
            f"seeds must look like 0-9 or 1,4,7 (non-negative ints), got {text!r}"
        ) from None
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["pb_lr=0.03,0.1", "closed_loop=0,0.2"]`` -> {"pb_lr": [0.03, 0.1], ...}: FitConfig
    fields, values parsed as JSON scalars (``true``, ``null``, numbers; else strings)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--grid takes KEY=V1,V2,..., got {item!r}")
        key, values = item.split("=", 1)
        key = key.strip()
        if key not in _FIELDS or key == "seed":
            raise ValueError(
                f"--grid key {key!r} is not a FitConfig field (seeds go in --seeds); known: "
                f"{sorted(_FIELDS - {'seed'})}"
            )
        parsed = []
        for v in values.split(","):
            try:
                parsed.append(json.loads(v))
            except json.JSONDecodeError:
                parsed.append(v)
        grid[key] = parsed
    return grid


def grid_configs(seeds: Sequence[int], grid: dict[str, list[Any]], **fixed: Any) -> list[dict]:
    """Every combination of the grid, for every seed (each validated as a FitConfig)."""
    keys = sorted(grid)
    configs = []
    for values in itertools.product(*(grid[k] for k in keys)):
        for seed in seeds:
            config = {**fixed, **dict(zip(keys, values, strict=True)), "seed": seed}
            FitConfig().replace(**{k: v for k, v in config.items() if k in _FIELDS})
            configs.append(config)
    return configs

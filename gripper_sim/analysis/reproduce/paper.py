"""The paper's headline numbers, read from `gripper_sim/analysis/paper_numbers.json`.

The file holds the paper's values ("Quasi-dynamic Analysis, Design Optimization, and
Evaluation of a Two-finger Underactuated Hand") as data, so the reproduction compares
against a file in the repository instead of constants in code.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

__all__ = ["PAPER_NUMBERS_FILE", "Headline", "PaperNumbers", "paper_numbers"]

PAPER_NUMBERS_FILE = "paper_numbers.json"  # in the gripper_sim.analysis package


@dataclass(frozen=True)
class Headline:
    """One headline result: its key, what it is and the paper's statement of it."""

    key: str
    result: str
    paper: str


@dataclass(frozen=True)
class PaperNumbers:
    """The paper's title, its headline results (table order) and their numbers."""

    title: str
    headlines: tuple[Headline, ...]
    values: dict[str, float]

    def value(self, key: str) -> float:
        """The paper's number `key` (KeyError names a key missing from the file)."""
        return self.values[key]


@cache
def paper_numbers() -> PaperNumbers:
    """The parsed data file (read once)."""
    text = resources.files("gripper_sim.analysis").joinpath(PAPER_NUMBERS_FILE).read_text("utf-8")
    raw = json.loads(text)
    return PaperNumbers(
        title=str(raw["paper"]),
        headlines=tuple(
            Headline(str(h["key"]), str(h["result"]), str(h["paper"])) for h in raw["headlines"]
        ),
        values={str(k): float(v) for k, v in raw["values"].items()},
    )

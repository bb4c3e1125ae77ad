"""Figures and timing shared by the benchmark suites."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

SONGS_FOLDER = Path(__file__).resolve().parents[1] / "songs"  # the bundled songs
UNITS = frozenset({"m", "cm", "mm", "s", "ms", "us", "MB", "%", "x"})


@dataclass(frozen=True)
class Figure:
    name: str
    value: float
    unit: str

    def __post_init__(self) -> None:
        if self.unit not in UNITS:
            raise ValueError(f"figure {self.name}: unit {self.unit!r} is not one of "
                             f"{sorted(UNITS)}")
        if " " in self.name or ":" in self.name:
            raise ValueError(f"figure name {self.name!r} must not contain spaces or colons")

    def line(self) -> str:
        return f"{self.name}: {self.value:.4g} {self.unit}"


def best_time_s(work: Callable[[], object], repeats: int = 7) -> float:
    """The fastest of ``repeats`` runs, after one warm-up: the least disturbed measurement."""
    work()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best

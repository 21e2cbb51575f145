"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any


def best_time(function: Callable[[], Any], repeat: int = 5, budget: float = 20.0,
              clock: Callable[[], float] = time.perf_counter) -> float:
    """The fastest of ``repeat`` runs in seconds of ``clock`` (stops early after ``budget`` wall seconds).

    ``clock=time.process_time`` times the CPU this process spends: for single-threaded work it
    barely moves when other processes load the machine, where wall time can double.
    """
    best = float("inf")
    start = time.perf_counter()
    for _ in range(repeat):
        t0 = clock()
        function()
        best = min(best, clock() - t0)
        if time.perf_counter() - start > budget:
            break
    return best


def table(rows: Sequence[tuple[str, ...]], header: tuple[str, ...]) -> None:
    """Print rows as an aligned text table."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    print("  ".join(str(h).ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)))


def verdict(ratio: float, goal: float) -> str:
    return f"{ratio:.2f}x (goal >= {goal:g}x: {'met' if ratio >= goal else 'MISSED'})"

"""Shared pieces of the benchmarks: timing, the result table, the machine's facts."""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Row:
    """One line of the benchmark table."""

    group: str
    name: str
    value: float
    unit: str
    target: str = ""
    note: str = ""

    def cells(self) -> list[str]:
        value = f"{self.value:.4g} {self.unit}" if self.value == self.value else "no result"
        return [self.group, self.name, value, self.target, self.note]


def best_of(function: Callable[[], object], repeats: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls, over ``repeats`` runs (seconds per call)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        times.append((time.perf_counter() - start) / number)
    return min(times)


def median_of(function: Callable[[], object], repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run_command(args: list[str], env: dict | None = None, cwd: Path | None = None) -> float:
    """Wall time of one subprocess run (raises if it fails)."""
    full_env = dict(os.environ, **(env or {}))
    start = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env=full_env, cwd=cwd or ROOT)
    return time.perf_counter() - start


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {sys.version.split()[0]}")


def table(rows: list[Row]) -> str:
    header = ["group", "benchmark", "result", "target", "note"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return "\n".join(lines)

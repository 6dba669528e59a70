"""Numbers and markdown tables, as the reports, the benchmark and the command line print them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def fixed(value: float, digits: int) -> str:
    """``value`` to ``digits`` decimals, as a table prints it: a small negative that rounds to 0 prints 0, not -0."""
    return f"{round(value, digits) + 0.0:.{digits}f}"


def counted(count: int, noun: str) -> str:
    """``count`` and ``noun``, plural unless the count is one: "1 run", "2 runs", "0 runs"."""
    return f"{count:,} {noun}{'s' * (count != 1)}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], numbers_right: bool = False) -> str:
    """A GitHub markdown table; ``numbers_right`` aligns every column to the right (tables of numbers)."""
    rule = "---:" if numbers_right else "---"
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(rule for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows])

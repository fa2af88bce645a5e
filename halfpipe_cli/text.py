"""Plain-text tables for the terminal summaries of the verbs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def table_row(label: str, values: Sequence[Any], label_width: int, cell_width: int) -> str:
    """One row: the label, then each value right-aligned (``-`` for None, 6 significant
    digits for numbers)."""
    cells = []
    for value in values:
        if value is None:
            cells.append(f"{'-':>{cell_width}}")
        elif isinstance(value, str):
            cells.append(f"{value:>{cell_width}}")
        else:
            cells.append(f"{value:>{cell_width}.6g}")
    return f"  {label:<{label_width}}" + "".join(cells)

"""Plain text for the terminal summaries of the verbs and the figures' titles."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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


def describe_ramp(ramp: Mapping[str, Any]) -> str:
    """One line naming a ramp from its ``[ramp]`` parameters (a result's ``ramp``)."""
    kind = ramp.get("kind")
    if kind in ("quarter-pipe", "superpipe"):
        text = (f"{kind}, R = {ramp['radius']:g} m, flat {ramp['flat']:g} m, vert "
                f"{ramp['vert']:g} m, lip at {ramp['height']:.4g} m")
        return text + (f", blend {ramp['blend']:g} m" if ramp.get("blend") else "")
    if kind == "curve":
        return f"curve x = {ramp['x']}, y = {ramp['y']}, u in {ramp['u_range']}"
    if kind == "csv":
        return (f"csv {ramp['source']} ({ramp['points']} points, smoothing "
                f"{ramp['smoothing']:g})")
    return f"{kind}, length {ramp.get('length', float('nan')):.4g} m"

"""Record the numbers of a fixed set of commands into ``pinned.json`` (a regression pin).

The pin guards a refactor: it holds the code's own output as it was when recorded, so a
change that moves code without meaning to change results can be checked against it by
``tests/regression/test_pinned_numbers.py``. It is not a physics check (the physics is
checked by the oracles of the other test files).

Run it deliberately, and only when a change of the numbers is intended and understood
(say why in the commit that updates ``pinned.json``)::

    PYTHONPATH=$PWD python tests/regression/record.py          # rewrite pinned.json
    PYTHONPATH=$PWD python tests/regression/record.py --check  # compare, write nothing

What is pinned: per case, the numeric and boolean leaves of the result's ``to_dict()``
(and the warning codes), flattened to ``path -> value``; long arrays are sampled at
fixed indices, with their length. Left out: texts (messages, descriptions, the
``parameters`` echo), wall-clock ``seconds``, and the air height of a ride that is
thrown off the ramp or does not reach the lip (its definition is about to change: it
will be measured from the lip).
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
PINNED = HERE / "pinned.json"
ROOT = HERE.parent.parent
SURVEY = ROOT / "docs" / "examples" / "survey.csv"

#: keys whose values are echoes of the input or clock readings (texts are never pinned)
SKIPPED_KEYS = {"parameters", "seconds"}
#: arrays longer than this are sampled at SAMPLES evenly spaced indices
LONG = 24
SAMPLES = 13


def _simulate(**options: Any) -> Callable[[], dict[str, Any]]:
    def run() -> dict[str, Any]:
        from halfpipe_cli import simulate
        result = simulate(**options).to_dict()
        return result if "exact" in result or "paper" in result else {"ride": result}
    return run


def _sweep(**options: Any) -> Callable[[], dict[str, Any]]:
    def run() -> dict[str, Any]:
        from halfpipe_cli.forward.sweep import sweep

        # The time-domain ride: the rows pinned are the native DOP853's.
        return {"rows": sweep(workers=1, ride_method="time", **options).records()}
    return run


def _derive(**options: Any) -> Callable[[], dict[str, Any]]:
    def run() -> dict[str, Any]:
        from halfpipe_cli import derive
        data = derive(**options).to_dict()
        return {"expansion_point": data["expansion_point"], "taylor": data["taylor"]}
    return run


def _optimise(**options: Any) -> Callable[[], dict[str, Any]]:
    def run() -> dict[str, Any]:
        from halfpipe_cli import optimise
        return optimise(**options).to_dict()
    return run


#: name -> (how to compute it, relative tolerance). Rides are pinned to 1e-10; the
#: optimisers' iterates amplify rounding, so their results are pinned more loosely. The
#: simulate cases were recorded with scipy's solve_ivp, the default then, and name it;
#: ``simulate/default/native`` pins the compiled integrator (the default since).
CASES: dict[str, tuple[Callable[[], dict[str, Any]], float]] = {
    "simulate/default/both": (_simulate(model="both", integrator="scipy"), 1e-10),
    "simulate/paper/both": (_simulate(preset="paper", model="both", integrator="scipy"),
                            1e-10),
    "simulate/superpipe/both": (_simulate(preset="superpipe", model="both",
                                          integrator="scipy"), 1e-10),
    "simulate/default/native": (_simulate(model="both", integrator="native"), 1e-10),
    "simulate/quarter-pipe/both": (_simulate(ramp="quarter-pipe", radius=4.0, vert=0.3, v0=10.0,
                                             pump="stand-up", pump_params={"y2": 3.5},
                                             model="both", integrator="scipy"), 1e-10),
    "simulate/quarter-pipe-blend/both": (_simulate(ramp="quarter-pipe", radius=3.5, vert=0.5,
                                                   blend=0.5, model="both",
                                                   integrator="scipy"), 1e-10),
    "simulate/thrown-off/both": (_simulate(h="0.7 + 0.3*tanh(y - 1.5)", model="both",
                                          integrator="scipy"), 1e-10),
    "simulate/curve/both": (_simulate(ramp="curve", x="u", y="u**2/4", u_range="0,3", v0=8.0,
                                      pump="none", origin="0,2", model="both",
                                      integrator="scipy"), 1e-10),
    "simulate/csv/both": (_simulate(ramp="csv", path=str(SURVEY), smoothing=0.01, v0=9.0,
                                    origin="0,3.5", model="both", integrator="scipy"),
                          1e-10),
    "sweep/radius-v0": (_sweep(grid_axes=["radius=3:4:3", "v0=8,10"]), 1e-10),
    "sweep/g-mass-h2": (_sweep(grid_axes=["g=3.71,9.81", "mass=50,90", "h2=0.9,1.1"]), 1e-10),
    "derive/paper": (_derive(preset="paper"), 1e-10),
    "derive/default": (_derive(preset="default"), 1e-10),
    "optimise/direct": (_optimise(method="direct", basis=6, starts=1, seed=0), 1e-7),
    "optimise/euler-lagrange": (_optimise(method="euler-lagrange", preset="paper"), 1e-7),
}


def _thrown_off(ride: dict[str, Any]) -> bool:
    left = ride.get("left_ramp")
    return bool(left) or ride.get("reached_lip") is False


def _drop_unpinned_air(data: Any) -> Any:
    """Remove the air height of every ride (or sweep row) that did not leave at the lip."""
    if isinstance(data, list):
        return [_drop_unpinned_air(item) for item in data]
    if not isinstance(data, dict):
        return data
    out = {key: _drop_unpinned_air(value) for key, value in data.items()}
    if "reached_lip" in out and _thrown_off(data):
        out.pop("air_height", None)
        if isinstance(out.get("exit"), dict):
            out["exit"].pop("air_height", None)
    rides = [value for value in data.values() if isinstance(value, dict) and "reached_lip" in value]
    if rides and any(_thrown_off(ride) for ride in rides) and isinstance(out.get("differences"),
                                                                           dict):
        out["differences"].pop("air_height", None)
    return out


def _sample(values: list[Any]) -> list[tuple[int, Any]]:
    if len(values) <= LONG:
        return list(enumerate(values))
    step = (len(values) - 1) / (SAMPLES - 1)
    return [(round(i * step), values[round(i * step)]) for i in range(SAMPLES)]


def flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """``path -> number|bool|None`` for the pinned leaves of ``data`` (and warning codes)."""
    flat: dict[str, Any] = {}
    if isinstance(data, dict):
        for key, value in data.items():
            path = f"{prefix}/{key}" if prefix else str(key)
            if key == "warnings" and isinstance(value, list):
                flat[path] = sorted(str(w.get("code")) for w in value if isinstance(w, dict))
            elif key not in SKIPPED_KEYS:
                flat.update(flatten(value, path))
    elif isinstance(data, list):
        flat[f"{prefix}#len"] = len(data)
        for index, value in _sample(data):
            flat.update(flatten(value, f"{prefix}[{index}]"))
    elif data is None or isinstance(data, (bool, int, float)):
        flat[prefix] = data
    elif isinstance(data, str) and prefix.endswith("outcome"):
        flat[prefix] = data
    return flat


def compute(name: str) -> dict[str, Any]:
    run, _ = CASES[name]
    return flatten(_drop_unpinned_air(json.loads(json.dumps(run()))))


def differences(pinned: dict[str, Any], now: dict[str, Any], rtol: float,
                atol: float = 1e-11) -> list[str]:
    """Pinned leaves that are missing or differ. Floats: |a - b| <= rtol |b| + atol (atol
    only for quantities that are rounding noise around zero, as the lip's x velocity)."""
    found = []
    for path, want in pinned.items():
        if path not in now:
            found.append(f"{path}: missing (pinned {want!r})")
            continue
        got = now[path]
        if isinstance(want, float) and isinstance(got, (int, float)) \
                and not isinstance(got, bool):
            if not (math.isfinite(want) and abs(got - want) <= rtol * abs(want) + atol):
                found.append(f"{path}: {got!r} != pinned {want!r}")
        elif got != want:
            found.append(f"{path}: {got!r} != pinned {want!r}")
    return found


def main(argv: list[str]) -> int:
    recorded = {name: compute(name) for name in CASES}
    if "--check" in argv:
        pinned = json.loads(PINNED.read_text())
        bad = [f"{name}: {line}" for name in CASES
               for line in differences(pinned[name], recorded[name], CASES[name][1])]
        print("\n".join(bad) or "all pinned numbers agree")
        return 1 if bad else 0
    tmp = PINNED.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
    tmp.replace(PINNED)
    print(f"wrote {PINNED} ({sum(len(v) for v in recorded.values())} numbers, "
          f"{len(recorded)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

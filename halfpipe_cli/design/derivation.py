"""``halfpipe derive``: (re)derive the symbolic model, compile it, and print the Taylor data.

The symbolic pipeline (:mod:`codegen`) is run only when its sources changed since the C
in the output directory was emitted (the ``source-stamp`` in the header of every file; a
missing or overwritten file counts as changed) or when ``force`` is set; the compiled
module is found in the cache by the hash of those C sources. The torque functional's
second-order Taylor data about the expansion point is then evaluated in compiled code,
for the pumping law, mass, g and origin given.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import halfpipe_cli.defaults as defaults
from halfpipe_cli.config.resolve import RideSpec, resolve_ride
from halfpipe_cli.config.scenario import Scenario, parse_numbers
from halfpipe_cli.errors import InputError
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.native.build import generated_dir, load_model

X_NAMES = ("x1", "x2", "x3", "x4", "x5", "x6")
SINGULAR_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Generation:
    """What the symbolic stage did: where the C is, and whether it was re-derived."""

    directory: str
    rederived: bool
    changed: tuple[str, ...]
    seconds: float
    source_stamp: str

    def to_dict(self) -> dict[str, Any]:
        return {"directory": self.directory, "rederived": self.rederived,
                "changed": list(self.changed), "seconds": self.seconds,
                "source_stamp": self.source_stamp}


@dataclass(frozen=True)
class DeriveResult:
    """The Taylor data of the paper's torque functional at one expansion point.

    ``polynomial`` lists the 28 coefficients of the expanded polynomial in ``x1..x6``
    (constant, ``x_i``, then ``x_i x_j`` with i ≤ j), the form the paper printed.
    """

    parameters: dict[str, Any]
    expansion_point: tuple[float, ...]
    value: float
    gradient: tuple[float, ...]
    hessian: tuple[tuple[float, ...], ...]
    polynomial: tuple[tuple[str, float], ...]
    generation: Generation = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (``halfpipe derive --json``)."""
        return {
            "model": "paper torque functional (physics.md section 4), second-order Taylor",
            "parameters": self.parameters,
            "expansion_point": list(self.expansion_point),
            "taylor": {"value": self.value, "gradient": list(self.gradient),
                       "hessian": [list(row) for row in self.hessian]},
            "polynomial": [{"monomial": m, "coefficient": c} for m, c in self.polynomial],
            "generated": self.generation.to_dict(),
        }

    def table(self) -> str:
        """A readable table of the Taylor polynomial in the paper's x1..x6 naming."""
        p = self.parameters
        lines = [
            "Second-order Taylor polynomial of the paper's torque tau(x1..x6) [N m]",
            f"  mass m = {p['mass']:g} kg, g = {p['g']:g} m/s^2, origin O = "
            f"({p['origin'][0]:g}, {p['origin'][1]:g}) m",
            f"  pumping h(y) = {p['h']}",
            "  expansion point a: " + ", ".join(
                f"{n} = {v:.6g}" for n, v in zip(X_NAMES, self.expansion_point)),
            "  (x1, x2) = alpha, (x3, x4) = alpha', (x5, x6) = alpha'' of the feet path",
            f"  tau(a) = {self.value:.10g}",
            "",
            f"  {'monomial':<10} {'coefficient':>18}",
            f"  {'-' * 10} {'-' * 18}",
        ]
        lines += [f"  {m:<10} {c:>18.10g}" for m, c in self.polynomial]
        return "\n".join(lines)


_STAMP = re.compile(r"source-stamp: sha256:([0-9a-f]{64})")


def _is_current(directory: Path, stamp: str) -> bool:
    """Whether every file the codegen writes is in ``directory`` with ``stamp`` in its
    header and a body that matches its ``body-sha256`` (a missing, truncated, edited or
    overwritten file makes the directory stale)."""
    from codegen import GENERATED_FILES, is_sealed

    for name in GENERATED_FILES:
        try:
            text = (directory / name).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return False
        match = _STAMP.search(text[:2048])
        if match is None or match.group(1) != stamp or not is_sealed(text):
            return False
    return True


def ensure_generated(out: str | Path | None = None, force: bool = False) -> Generation:
    """Re-derive the C into ``out`` if the codegen sources changed (or ``force``)."""
    import codegen

    directory = Path(out) if out is not None else generated_dir()
    stamp = codegen.source_stamp()
    start = time.perf_counter()
    if not force and _is_current(directory, stamp):
        return Generation(str(directory), False, (), time.perf_counter() - start, stamp)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {directory}: {exc.strerror or exc}",
                         parameter="out") from None
    from codegen import model

    files = model.build()
    try:
        changed = model.write(directory, files)
    except OSError as exc:
        raise InputError(f"cannot write {directory}: {exc.strerror or exc}",
                         parameter="out") from None
    return Generation(str(directory), True, tuple(changed), time.perf_counter() - start, stamp)


def default_origin(scenario: Scenario) -> tuple[float, float]:
    """The paper model's torque origin of a scenario, as every verb resolves it
    (:meth:`halfpipe_cli.config.resolve.RideSpec.paper_origin`)."""
    return resolve_ride(scenario=scenario, partial=True).paper_origin()


def baseline_expansion_point(scenario: Scenario, pumping: Pumping) -> tuple[float, ...]:
    """The rider's start on the baseline quarter pipe: feet at (0, 0), heading +x.

    Feet speed ``v0/(1 − h/R)`` (``v0`` is the CoM speed) and feet acceleration
    ``(0, v_feet²/R)`` (the circle's centripetal acceleration): the emitted
    ``baseline_circle`` at θ = 0 (:func:`halfpipe_cli.design.variational.circle_ride`).
    """
    from halfpipe_cli.design.variational import circle_ride

    radius = scenario.get("ramp", "radius")
    v0 = scenario.get("rider", "v0")
    if radius is None or v0 is None:
        raise InputError("no expansion point: give expand_at X1,...,X6 (the scenario has "
                         "no transition radius and v0 to build the default from)",
                         mentions=("expand_at",))
    h0 = float(pumping.height_derivatives(0.0)[0])
    if not 0 < h0 < radius:
        raise InputError(f"the CoM height at the start, h = {h0:g} m, must be between 0 "
                         f"and the radius {radius:g} m")
    start = circle_ride(0.0, scenario.get("model", "g") or defaults.G, radius, h0, v0,
                        (0.0, radius))
    # + 0.0: no signed zeros (sin 0 times a negative number) in the stated point.
    return tuple(float(start[k][0]) + 0.0 for k in ("feet_x", "feet_y", "feet_vx", "feet_vy",
                                                    "feet_ax", "feet_ay"))


def derive(
    spec: RideSpec | None = None,
    *,
    preset: str | None = None,
    scenario: str | Path | None = None,
    mass: float | None = None,
    g: float | None = None,
    origin: str | Sequence[float] | None = None,
    h: str | None = None,
    expand_at: str | Sequence[float] | None = None,
    out: str | Path | None = None,
    force: bool = False,
) -> DeriveResult:
    """Derive (if needed) and compile the model; return the torque's Taylor data.

    Parameters
    ----------
    spec
        A :class:`~halfpipe_cli.config.resolve.RideSpec` (its pumping law, mass, g and torque
        origin are used); the keyword options below override it.
    preset, scenario
        Where the parameters come from, without ``spec`` (default: the ``paper`` preset).
    mass, g
        Rider mass (kg) and gravity (m/s²), overriding the scenario.
    origin
        Torque origin O as ``"X,Y"`` or a pair (m).
    h
        CoM height as an expression in the feet height ``y`` (m).
    expand_at
        The expansion point ``x1..x6`` (default: the baseline start state).
    out
        Directory for the emitted C (default: ``generated/``).
    force
        Re-derive even if the codegen sources did not change.
    """
    spec = _derive_spec(spec, preset, scenario,
                        {"mass": mass, "g": g, "origin": origin, "h": h})
    base, pumping = spec.scenario, spec.pumping
    if pumping.depends_on_arc_length:
        raise InputError("the torque functional takes h as a function of the feet height "
                         "y only; this expression uses s", parameter="h")
    point = None if expand_at is None else parse_numbers(expand_at, 6, "expand_at",
                                                         "expand_at")
    generation = ensure_generated(out, force)
    model = load_model(Path(generation.directory) if out is not None else None)
    if point is None:
        point = base.get("variational", "expand_at") or baseline_expansion_point(base, pumping)
    a = np.array(point, dtype=float)
    h_derivs = _height_derivatives_at(a, pumping)
    params = np.array([spec.mass, spec.g, *spec.paper_origin()], dtype=float)
    data, coefficients, names = _taylor_data(model, a, h_derivs, params)
    return DeriveResult(
        parameters={"mass": spec.mass, "g": spec.g, "origin": list(spec.paper_origin()),
                    "h": pumping.formula(), "pumping": pumping.to_dict(),
                    "source": base.source},
        expansion_point=tuple(float(v) for v in a),
        value=float(data[0]),
        gradient=tuple(float(v) for v in data[1:7]),
        hessian=tuple(tuple(float(v) for v in row) for row in data[7:].reshape(6, 6)),
        polynomial=tuple(zip(names, (float(c) for c in coefficients))),
        generation=generation,
    )


def _derive_spec(spec: RideSpec | None, preset: str | None, scenario: str | Path | None,
                 options: dict[str, Any]) -> RideSpec:
    """The ride specification derive works on: ``spec`` with the keyword overrides, or
    one resolved from the preset/scenario (default: the ``paper`` preset)."""
    if spec is None:
        return resolve_ride(preset if preset or scenario else defaults.DERIVE_PRESET,
                            scenario, partial=True, **options)
    if preset is not None or scenario is not None:
        raise InputError("give either a ride specification or preset/scenario, not both",
                         mentions=("preset", "scenario"))
    return spec.replace(**options)


def _height_derivatives_at(a: np.ndarray, pumping: Pumping) -> np.ndarray:
    """h and its derivatives at the expansion point's feet height; the point must have
    a moving feet (τ is singular where |α'| = 0)."""
    if math.hypot(a[2], a[3]) < SINGULAR_TOLERANCE:
        raise InputError("the feet velocity (x3, x4) is zero there; tau is singular where "
                         "|alpha'| = 0", parameter="expand_at")
    h_derivs = pumping.height_derivatives(float(a[1]))
    if not np.all(np.isfinite(h_derivs)):
        raise InputError(f"h and its derivatives are not finite at y = {a[1]:g}",
                         parameter="h")
    return h_derivs


def _taylor_data(model: Any, a: np.ndarray, h_derivs: np.ndarray, params: np.ndarray,
                 ) -> tuple[np.ndarray, np.ndarray, Sequence[str]]:
    """The emitted Taylor data (value, gradient, Hessian) and polynomial coefficients of
    the torque about ``a``, after checking that τ is regular there."""
    torque_fn = model.function("torque")
    torque = torque_fn(np.concatenate([a, h_derivs[:2]]), params)
    denominator = torque[torque_fn.outputs.index("curvature_denominator")]
    if abs(denominator) < SINGULAR_TOLERANCE:
        raise InputError("tau is singular there: the curvature denominator "
                         f"1 - h kappa - h_sigma^2/2 = {denominator:.3g} vanishes",
                         parameter="expand_at")
    taylor_inputs = np.concatenate([a, h_derivs[:4]])
    data = model.function("taylor_data")(taylor_inputs, params)
    coefficients_fn = model.function("taylor_polynomial")
    coefficients = coefficients_fn(taylor_inputs, params)
    if not (np.all(np.isfinite(data)) and np.all(np.isfinite(coefficients))):
        raise InputError("the Taylor data are not finite at this point",
                         parameter="expand_at")
    return data, coefficients, coefficients_fn.outputs


"""The drag-free flight of the CoM after it leaves the ramp, and the energy book of a ride.

Without drag the CoM flies in the cross-section plane under the gravity
``g_c = g cos β`` there (β the pipe's incline; physics.md §5)::

    x(t) = x0 + vx t,    y(t) = y0 + vy t − ½ g_c t²

(:func:`ballistic_path`, integrated from ``p'' = (0, −g_c)``). Its apex above a height H
is ``y0 − H + vy²/(2 g_c)`` and it is back at its starting height after ``2 vy/g_c``
(:func:`closed_flight`); a CoM that does not rise (vy ≤ 0) has its apex where it starts
and flies for 0 s, so vy enters as max(vy, 0).

The energy book (:func:`apex_from_energy`): the frictionless exact model keeps
``E/m − W/m`` constant, ``E/m = ½|p'|² + g p_y`` (``geometry.com_energy_per_mass``, as
``com_state``'s), so a ride
that starts with CoM speed v0 at CoM height p_y(0) and leaves with horizontal speed vx
reaches the apex ``v0²/(2g) + p_y(0) − H + W/(mg) − vx²/(2g)`` above H; and the pumping
work ``W = ∫λ h_σ σ' dt = ∫λ dh`` is at most ``λ_max Σ dh⁺``, ``λ_max`` the load limit
(in g) times m g.
"""

from __future__ import annotations

import sympy as sp

from codegen import notation as n
from codegen.emit import CFunction, make_function
from codegen.geometry import com_energy_per_mass

#: The flight's symbols: time, start point and velocity, the height H the apex is
#: measured from.
TIME = n.real("t")
START_X, START_Y = n.real("x0"), n.real("y0")
LIP_HEIGHT = n.real("lip_height")


def section_gravity(g: sp.Expr = n.g, incline: sp.Expr = n.incline) -> sp.Expr:
    """``g_c = g cos β``: gravity in the cross-section plane of a pipe inclined by β."""
    return g * sp.cos(incline)


def ballistic_path(x0, y0, vx, vy, gravity) -> dict[str, sp.Expr]:
    """Position and velocity at time t of the drag-free flight from (x0, y0) with
    velocity (vx, vy) under ``(0, −gravity)``, by integrating p'' twice."""
    tau = sp.Dummy("tau", real=True)
    velocity_x = vx + sp.integrate(sp.S.Zero, (tau, 0, TIME))
    velocity_y = vy + sp.integrate(-gravity, (tau, 0, TIME))
    x = x0 + sp.integrate(velocity_x.subs(TIME, tau), (tau, 0, TIME))
    y = y0 + sp.integrate(velocity_y.subs(TIME, tau), (tau, 0, TIME))
    return {"x": x, "y": y, "vx": velocity_x, "vy": velocity_y}


def closed_flight(y0, vy, gravity, lip_height) -> dict[str, sp.Expr]:
    """The drag-free flight's apex above ``lip_height`` and its time back to ``y0``.

    Solved for a rising CoM (vy > 0): the apex where the vertical velocity vanishes, the
    time at the nonzero root of y(t) = y0; then vy → max(vy, 0) (no rise, no flight).
    """
    rising = n.real("vy_rising")
    path = ballistic_path(sp.S.Zero, y0, sp.S.Zero, rising, gravity)
    (apex_time,) = sp.solve(sp.Eq(path["vy"], 0), TIME)
    back = [t for t in sp.solve(sp.Eq(path["y"], y0), TIME) if t != 0]
    if len(back) != 1:
        raise ArithmeticError(f"the flight returns to its height at {back}")
    apex = sp.expand(path["y"].subs(TIME, apex_time) - lip_height)
    flies = sp.Max(vy, 0)
    return {"apex": apex.subs(rising, flies), "time": back[0].subs(rising, flies)}


def apex_from_energy(v0, com_y_start, lip_height, work_per_mass, exit_vx) -> sp.Expr:
    """The apex above ``lip_height`` that the energy book predicts (the module docstring):
    the exit's vertical speed from ``E_end = E_start + W``, put into the flight's apex."""
    exit_y, vertical_squared = n.real("exit_y"), sp.Symbol("vy_squared", positive=True)
    balance = sp.Eq(com_energy_per_mass(exit_vx**2 + vertical_squared, exit_y, n.g),
                    com_energy_per_mass(v0**2, com_y_start, n.g) + work_per_mass)
    (solved,) = sp.solve(balance, vertical_squared)
    apex = closed_flight(exit_y, sp.sqrt(vertical_squared), n.g, lip_height)["apex"]
    predicted = sp.expand(apex.subs(vertical_squared, solved))
    if exit_y in predicted.free_symbols:
        raise ArithmeticError("the predicted apex depends on the exit height")
    return predicted


def energy_drift(energy_end, energy_start, work, losses, v0, axial_speed) -> dict[str, sp.Expr]:
    """A ride's energy book, relative: ``(E_end − E_start − W − W_losses)/K0`` per mass, K0
    the start's kinetic energy ½(v0² + w0²) (CoM speed v0 in the cross-section, w0 along
    the pipe); 0 for an exact integration of the exact model (physics.md §3, §5)."""
    kinetic = (v0**2 + axial_speed**2) / 2
    change = energy_end - energy_start - work - losses
    return {"drift": change / kinetic, "kinetic": kinetic, "change": change}


def functions() -> list[CFunction]:
    """The flight and energy-book functions emitted to ``generated/flight.c``."""
    com_y, vy = n.real("com_y"), n.velocity_y
    flight = closed_flight(com_y, vy, section_gravity(), LIP_HEIGHT)
    path = ballistic_path(START_X, START_Y, n.velocity_x, n.velocity_y, section_gravity())
    v0, com_y_start = n.real("v0"), n.real("com_y_start")
    work, exit_vx = n.real("work_per_mass"), n.real("exit_vx")
    rise, max_load = n.real("h_rise"), n.real("max_load")
    ends = n.real("energy_end"), n.real("energy_start")
    losses, axial_start = n.real("losses_per_mass"), n.real("axial_speed_start")
    book = energy_drift(*ends, work, losses, v0, axial_start)
    return [
        make_function(
            "flight_closed",
            "drag-free flight from the CoM's exit state: apex above the lip, time back to "
            "the exit height (g cos beta in the cross-section)",
            [(com_y, "CoM height at the exit (m)"), (vy, "CoM vertical speed at the exit (m/s)"),
             (LIP_HEIGHT, "height the apex is measured from (m)"),
             (n.g, "gravitational acceleration (m/s^2)"),
             (n.incline, "incline of the pipe's axis beta (rad)")],
            [],
            [("apex_above", flight["apex"],
              "com_y + max(vy, 0)^2/(2 g cos beta) - lip_height (m)"),
             ("air_time", flight["time"], "2 max(vy, 0)/(g cos beta) (s)")],
        ),
        make_function(
            "flight_position",
            "drag-free flight: CoM position and velocity at time t after the exit",
            [(TIME, "time since the exit (s)")],
            [(START_X, "CoM x at the exit (m)"), (START_Y, "CoM y at the exit (m)"),
             (n.velocity_x, "CoM vx at the exit (m/s)"),
             (n.velocity_y, "CoM vy at the exit (m/s)"),
             (n.g, "gravitational acceleration (m/s^2)"),
             (n.incline, "incline of the pipe's axis beta (rad)")],
            [("x", path["x"], "CoM x (m)"), ("y", path["y"], "CoM y (m)"),
             ("vx", path["vx"], "CoM vx (m/s)"), ("vy", path["vy"], "CoM vy (m/s)")],
        ),
        make_function(
            "energy_book",
            "frictionless ride: the apex the energy book E_end - E_start = W predicts, the "
            "height W/(m g) the pumping work buys and its bound lambda_max sum(dh+)",
            [(v0, "CoM speed at the start (m/s)"), (com_y_start, "CoM height at the start (m)"),
             (LIP_HEIGHT, "height the apex is measured from (m)"),
             (work, "pumping work per mass W/m (J/kg)"),
             (exit_vx, "CoM horizontal speed at the exit (m/s)"),
             (rise, "the rises of h along the ride, sum(dh+) (m)"),
             (max_load, "the normal load limit (g)")],
            [(n.g, "gravitational acceleration (m/s^2)")],
            [("air_height_from_energy",
              apex_from_energy(v0, com_y_start, LIP_HEIGHT, work, exit_vx),
              "v0^2/(2g) + p_y(0) - H + W/(m g) - vx^2/(2g) (m)"),
             ("work_height", work / n.g, "W/(m g) (m)"),
             ("work_bound_per_mass", max_load * n.g * rise,
              "lambda_max/m sum(dh+) >= W/m (J/kg)")],
        ),
        make_function(
            "energy_drift",
            "a ride's energy book relative to its start's kinetic energy: "
            "(E_end - E_start - W - W_friction - W_drag)/K0",
            [(ends[0], "energy per mass at the end (J/kg)"),
             (ends[1], "energy per mass at the start (J/kg)"),
             (work, "pumping work per mass (J/kg)"),
             (losses, "work of friction and drag per mass (J/kg, <= 0)"),
             (v0, "CoM speed in the cross-section at the start (m/s)"),
             (axial_start, "speed along the pipe at the start (m/s)")],
            [],
            [("energy_drift", book["drift"], "(E_end - E_start - W - losses)/K0"),
             ("kinetic_start", book["kinetic"], "K0 = (v0^2 + w0^2)/2 (J/kg)"),
             ("energy_change", book["change"],
              "E_end - E_start - W - losses: what the book leaves over (J/kg)")],
        ),
    ]

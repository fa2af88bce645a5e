"""The figure of ``halfpipe simulate --plot``: geometry, speed, normal load, h and energy.

Left: the ramp (feet path) with the CoM path coloured by speed and the flight after the
lip (or after the rider is thrown off; :func:`halfpipe_cli.forward.flight.flight_path`),
in true proportions; ``--model both``
draws each model in its own panel, side by side at the same scale, with the CoM marked
at the same times in both. Right, against time: CoM speed, normal load λ/(mg), the CoM
height h, and the CoM energy E with E − W (pumping work removed, which the exact model
keeps constant); on real snow (physics.md §5) the energy budget instead: the work of the
pumping, of friction and of drag, and E − E0 less all three.

Rendering only: the results know nothing of this module (the CLI, or a user, calls
:func:`plot_simulation` with a :class:`~halfpipe_cli.forward.simulation.Simulation`).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.errors import Parameter, about
from halfpipe_cli.forward.flight import flight_path
from halfpipe_cli.report.text import describe_ramp

FORMATS = ("png", "svg", "pdf")
_STYLE = {"exact": {"color": "#1f77b4", "linestyle": "-"},
          "paper": {"color": "#d62728", "linestyle": "--"}}
#: Characters per line of a figure's title before it wraps.
TITLE_WIDTH = 110
#: Behind notes written over curves: keeps them readable.
NOTE_BOX = {"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": "none",
            "alpha": 0.85}
_RC = {"font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 9.5,
       "axes.grid": True, "grid.alpha": 0.3}


def plot_format(path: str | Path, what: str = Parameter("plot")) -> str:
    """The figure format of ``path`` from its extension; InputError if unsupported
    (``what`` names where the path came from)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise about(what, f"{path}: unknown figure format {suffix or '(none)'!r}; use a "
                    f"file name ending in {', '.join('.' + f for f in FORMATS)}")
    return suffix


def wrap_title(*lines: str, width: int = TITLE_WIDTH) -> str:
    """Each line of a title wrapped at ``width`` characters (never cut)."""
    return "\n".join(part for line in lines for part in
                     textwrap.wrap(line, width, break_on_hyphens=False) or [""])


def save_figure(fig: Any, path: str | Path, dpi: int) -> None:
    """Save ``fig`` to ``path`` (format by extension), atomically, and close it."""
    import matplotlib.pyplot as plt

    from halfpipe_cli.report.io import atomic_output

    fmt = plot_format(path)
    try:
        with atomic_output(path, "wb", what=Parameter("plot")) as handle:
            fig.savefig(handle, format=fmt, dpi=dpi)
    finally:
        plt.close(fig)


def pyplot() -> Any:
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_simulation(simulation: Any, path: str | Path) -> None:
    """Draw a :class:`~halfpipe_cli.forward.simulation.Simulation` and save it to ``path`` (png,
    svg or pdf), atomically."""
    plot_format(path)
    plt = pyplot()
    with plt.rc_context(_RC):
        save_figure(simulation_figure(simulation), path, dpi=130)


def simulation_figure(simulation: Any) -> Any:
    """The figure of a simulation (a matplotlib Figure; the caller saves and closes it)."""
    plt = pyplot()
    rides = simulation.rides
    g = rides[0].parameters["model"]["g"]
    fig = plt.figure(figsize=(14.5, 9.0), layout="constrained")
    grid = fig.add_gridspec(4, 1 + len(rides), width_ratios=[0.65] * len(rides) + [1.0])
    geometry = [fig.add_subplot(grid[:, 0])]
    geometry += [fig.add_subplot(grid[:, i], sharex=geometry[0], sharey=geometry[0])
                 for i in range(1, len(rides))]
    series = [fig.add_subplot(grid[0, -1])]
    series += [fig.add_subplot(grid[i, -1], sharex=series[0]) for i in range(1, 4)]
    norm = _speed_norm(rides)
    outline = _ramp_outline(simulation)
    step = _time_step(max(float(r.trajectory.t[-1]) for r in rides))
    for ax, ride in zip(geometry, rides):
        _draw_ride_geometry(ax, ride, outline, norm, step)
    _fit_geometry(geometry, rides, outline)
    for ax in geometry[1:]:
        ax.tick_params(labelleft=False)
        ax.set_ylabel("")
    import matplotlib

    colorbar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap="viridis"),
                            ax=geometry, location="bottom", shrink=0.8, pad=0.02, aspect=40)
    colorbar.set_label("CoM speed (m/s)")
    # Below the panels: inside, it covered the apex labels of tall flights.
    fig.legend(handles=_geometry_legend(rides, step), loc="outside lower left", ncol=3)
    _draw_series(series, rides, g)
    fig.suptitle(_simulation_title(rides), fontsize=12)
    return fig


def _speed_norm(rides: Sequence[Any]) -> Any:
    from matplotlib.colors import Normalize

    speeds = np.concatenate([r.trajectory.speed for r in rides])
    return Normalize(vmin=float(np.min(speeds)), vmax=float(np.max(speeds)))


def _simulation_title(rides: Sequence[Any]) -> str:
    first = rides[0].parameters
    models = " and ".join(r.model for r in rides)
    lines = [f"{models} model{'s' if len(rides) > 1 else ''}: {describe_ramp(first['ramp'])}",
             f"v0 = {first['rider']['v0']:g} m/s, m = {first['rider']['mass']:g} kg, "
             f"h = {first['pumping']['h']}"]
    snow = first.get("model", {}).get("snow")
    if snow:
        lines.append(f"friction {snow['friction']:g}, drag area {snow['drag_area']:g} m^2, "
                     f"air {snow['air_density']:g} kg/m^3, incline {snow['incline']:g} deg, "
                     f"{snow['axial_speed']:g} m/s along the pipe")
    return wrap_title(*lines)


def _draw_ride_geometry(ax: Any, ride: Any, outline: tuple[np.ndarray, np.ndarray],
                        norm: Any, step: float) -> None:
    """One model's panel: the ramp, the CoM path coloured by speed, the CoM every
    ``step`` seconds, and how the ride ended (flight and air height, thrown off, stalled)."""
    from matplotlib.collections import LineCollection

    color = _STYLE[ride.model]["color"]
    ramp_x, ramp_y = outline
    ax.fill_between(ramp_x, ramp_y, np.min(ramp_y) - 0.3, color="#e8eef5", zorder=0)
    ax.plot(ramp_x, ramp_y, color="#333333", linewidth=3, zorder=2, solid_capstyle="round")
    lip = getattr(ride.exit, "lip_height", None)
    if lip is not None:  # the air height is the apex above this line
        ax.axhline(lip, color="#888888", linestyle="--", linewidth=0.9, zorder=1)
        ax.annotate(f"lip height {lip:.3g} m", (0.02, lip), xycoords=("axes fraction", "data"),
                    textcoords="offset points", xytext=(0, 2), va="bottom", fontsize=8,
                    color="#666666")
    tr = ride.trajectory
    points = np.column_stack([tr.com_x, tr.com_y]).reshape(-1, 1, 2)
    line = LineCollection(np.concatenate([points[:-1], points[1:]], axis=1), cmap="viridis",
                          norm=norm, linewidths=4.0, capstyle="butt", zorder=3)
    line.set_array((tr.speed[:-1] + tr.speed[1:]) / 2)
    ax.add_collection(line)
    times = np.arange(step, float(tr.t[-1]), step)
    ax.plot(np.interp(times, tr.t, tr.com_x), np.interp(times, tr.t, tr.com_y),
            linestyle="none", marker="o", markersize=7, color=color,
            markeredgecolor="white", zorder=6)
    _draw_ending(ax, ride, color, middle=0.5 * (np.min(ramp_x) + np.max(ramp_x)))
    ax.set_title(f"{ride.model} model", color=color)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw_ending(ax: Any, ride: Any, color: str, middle: float) -> None:
    """The flight and its apex (air height) after the lip or the throw-off, a cross where
    the rider was thrown off, or a dot where the ride stalled or ran out of time (notes
    on the side of the cross towards ``middle``, the ramp's middle x)."""
    thrown = ride.left_ramp
    if ride.exit.air_height is not None and (ride.reached_lip or thrown is not None):
        fx, fy = flight_path(ride)
        ax.plot(fx, fy, color=color, linestyle=":", linewidth=2, zorder=3)
        apex = int(np.argmax(fy))
        ax.plot(fx[apex], fy[apex], marker="^", color=color, markersize=8, zorder=4)
        ax.annotate(f"air {ride.exit.air_height:.2f} m", (fx[apex], fy[apex]),
                    textcoords="offset points", xytext=(0, 7), ha="center", va="bottom",
                    color=color, fontsize=10, fontweight="bold")
    else:
        ending = "stalled" if ride.stalled else "time limit"
        ax.plot(*ride.exit.position, marker="o", color=color, markersize=9, zorder=5)
        ax.annotate(ending, ride.exit.position, textcoords="offset points", xytext=(8, 0),
                    ha="left", va="center", color=color, fontsize=10, fontweight="bold")
    if thrown is not None:
        ax.plot(*thrown.position, marker="X", color=color, markersize=11,
                markeredgecolor="black", zorder=7)
        # Below the cross, towards the ramp's middle: over the ramp, clear of the CoM
        # path and the flight.
        left = thrown.position[0] > middle
        ax.annotate(f"thrown off\nat s = {thrown.s:.3g} m", thrown.position,
                    textcoords="offset points", xytext=(-6 if left else 6, -10),
                    ha="right" if left else "left", va="top",
                    color=color, fontsize=10, fontweight="bold", bbox=NOTE_BOX, zorder=8)


def _fit_geometry(axes: Sequence[Any], rides: Sequence[Any],
                  outline: tuple[np.ndarray, np.ndarray]) -> None:
    """Limits that fit the ramp, the CoM paths and the flights (room above an apex for
    its label), at equal scale in x and y."""
    xs, ys = [outline[0]], [outline[1]]
    for ride in rides:
        xs.append(ride.trajectory.com_x)
        ys.append(ride.trajectory.com_y)
        if ride.reached_lip or ride.left_ramp is not None:
            fx, fy = flight_path(ride)
            xs.append(fx)
            ys.append(fy)
    x, y = np.concatenate(xs), np.concatenate(ys)
    pad = 0.06 * max(float(np.ptp(x)), float(np.ptp(y)), 1e-9)
    for ax in axes:
        ax.set_xlim(float(np.min(x)) - pad, float(np.max(x)) + pad)
        ax.set_ylim(float(np.min(y)) - pad - 0.3, float(np.max(y)) + 2.5 * pad)
        ax.set_aspect("equal", adjustable="box")


def _geometry_legend(rides: Sequence[Any], step: float) -> list[Any]:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="#333333", linewidth=3, label="ramp (feet path)"),
               Line2D([], [], color="#777777", linewidth=4, label="CoM path (colour: speed)"),
               Line2D([], [], linestyle="none", marker="o", color="#777777",
                      markeredgecolor="white", markersize=7, label=f"CoM every {step:g} s")]
    if any(r.reached_lip or r.left_ramp is not None for r in rides):
        handles.append(Line2D([], [], color="#777777", linestyle=":", linewidth=2, marker="^",
                              label=("flight (with drag from the lip, without after a "
                                     "throw-off); apex: air height"
                                     if any(_has_snow(r) for r in rides)
                                     else "flight (no drag); apex: air height")))
    if any(r.left_ramp is not None for r in rides):
        handles.append(Line2D([], [], color="#777777", marker="X", markeredgecolor="black",
                              linestyle="none", markersize=9,
                              label="thrown off (lambda < 0)"))
    return handles


def _draw_series(axes: Sequence[Any], rides: Sequence[Any], g: float) -> None:
    """Speed, normal load, h and energy against time, a line per model; thin vertical
    lines where the lip was reached, dashed ones where the rider was thrown off."""
    speed_ax, load_ax, h_ax, energy_ax = axes
    for r in rides:
        style, tr = _STYLE[r.model], r.trajectory
        speed_ax.plot(tr.t, tr.speed, label=r.model, **style)
        load_ax.plot(tr.t, tr.normal_force / (r.parameters["rider"]["mass"] * g),
                     label=r.model, **style)
        h_ax.plot(tr.t, tr.h, label=r.model, **style)
        # Energy changes since the start, in J: E - E0 grows by the pumping work W;
        # E - W - E0 is the drift (zero in exact physics).
        start = tr.energy[0]
        if _has_snow(r):
            _draw_budget(energy_ax, r, style)
        else:
            energy_ax.plot(tr.t, tr.energy - start, label=f"E - E0, {r.model}", **style)
            energy_ax.plot(tr.t, tr.energy - tr.pumping_work - start,
                           label=f"E - W - E0, {r.model}", color=style["color"],
                           linestyle=":", linewidth=1.8)
        for ax in axes:
            if r.reached_lip:
                ax.axvline(r.time_to_lip, color=style["color"], alpha=0.35, linewidth=1)
            if r.left_ramp is not None:
                ax.axvline(r.left_ramp.time, color=style["color"], alpha=0.6, linewidth=1,
                           linestyle="--")
    load_ax.axhline(0.0, color="black", linewidth=0.8)
    speed_ax.set_ylabel("CoM speed (m/s)")
    load_ax.set_ylabel("normal load (g)")
    h_ax.set_ylabel("CoM height h (m)")
    energy_ax.set_ylabel("CoM energy change (J)")
    _fit_energy_axis(energy_ax, len(rides))
    energy_ax.set_xlabel("time t (s)")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    marks = [text for flag, text in (
        (any(r.reached_lip for r in rides), "thin lines: lip reached"),
        (any(r.left_ramp is not None for r in rides), "dashed: thrown off")) if flag]
    speed_ax.set_title("against time" + (f" ({'; '.join(marks)})" if marks else ""))
    for ax in (speed_ax, load_ax, h_ax):
        ax.legend(loc="best")
    energy_ax.legend(loc="upper left", ncol=2)
    # A little room after the last time, so that a line at the end (thrown off) shows.
    end = max(float(r.trajectory.t[-1]) for r in rides)
    if end > 0:
        speed_ax.set_xlim(0.0, 1.02 * end)


def _has_snow(ride: Any) -> bool:
    """Whether a ride had friction, drag, an incline or speed along the pipe."""
    return bool(ride.parameters.get("model", {}).get("snow"))


def _draw_budget(ax: Any, ride: Any, style: dict[str, Any]) -> None:
    """The energy budget of a real-snow ride against time (J): pumping, friction and drag
    work, and the drift E − E0 − W_pump − W_friction − W_drag."""
    tr = ride.trajectory
    ax.plot(tr.t, tr.pumping_work, label=f"pumping, {ride.model}", color="tab:green",
            linewidth=2)
    ax.plot(tr.t, tr.friction_work, label=f"friction, {ride.model}", color="tab:red",
            linewidth=2)
    ax.plot(tr.t, tr.drag_work, label=f"drag, {ride.model}", color="tab:purple", linewidth=2)
    drift = tr.energy - tr.energy[0] - tr.pumping_work - tr.friction_work - tr.drag_work
    ax.plot(tr.t, drift, label=f"E - E0 - W, {ride.model}", color=style["color"],
            linestyle=":", linewidth=1.8)


def _fit_energy_axis(ax: Any, rides: int) -> None:
    """Rounding noise only (under 2 J) is shown at the scale of 1 J; headroom above the
    curves for the legend (two entries a ride, two columns)."""
    ax.ticklabel_format(axis="y", useOffset=False)
    low, high = ax.get_ylim()
    if high - low < 2.0:
        middle = 0.5 * (low + high)
        low, high = middle - 1.0, middle + 1.0
    ax.set_ylim(low, high + (0.2 + 0.12 * rides) * (high - low))


def _time_step(duration: float) -> float:
    """A round time step (1, 2 or 5 times a power of ten) giving about 4 to 10 marks."""
    raw = duration / 6.0 if duration > 0 else 1.0
    power = 10.0 ** np.floor(np.log10(raw))
    return float(min((m * power for m in (1.0, 2.0, 5.0, 10.0)),
                     key=lambda step: abs(np.log(step / raw))))


def _ramp_outline(simulation: Any) -> tuple[np.ndarray, np.ndarray]:
    """The whole ramp as drawn: from the simulation's ramp object where kept, else the
    ridden feet points."""
    ramp = simulation.ramp
    if ramp is not None:
        u = ramp.check_grid_all()
        points = ramp.evaluate(u)
        return points.x, points.y
    tr = simulation.rides[0].trajectory
    return tr.feet_x, tr.feet_y

"""The figure of ``halfpipe simulate --plot``: geometry, speed, normal load and energy.

Left: the ramp (feet path) with each model's CoM path coloured by speed and the flight
parabola after the lip (or take-off), in true proportions. Right, against time: CoM
speed, normal load λ/(mg) and the CoM energy E with E − W (pumping work removed, which
the exact model keeps constant). ``--model both`` overlays both models.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from halfpipe_cli.errors import InputError

if TYPE_CHECKING:
    from halfpipe_cli.simulation import RideResult, Simulation

FORMATS = ("png", "svg", "pdf")
_STYLE = {"exact": {"color": "#1f77b4", "linestyle": "-"},
          "paper": {"color": "#d62728", "linestyle": "--"}}


def plot_format(path: str | Path, what: str = "--plot") -> str:
    """The figure format of ``path`` from its extension; InputError if unsupported
    (``what`` names where the path came from)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise InputError(f"{what} {path}: unknown figure format {suffix or '(none)'!r}; use a "
                         f"file name ending in {', '.join('.' + f for f in FORMATS)}")
    return suffix


def flight_path(ride: RideResult, g: float, samples: int = 100
                ) -> tuple[np.ndarray, np.ndarray]:
    """The CoM's ballistic flight from the lip, up to its apex and back to lip height."""
    (x0, y0), (vx, vy) = ride.exit.position, ride.exit.velocity
    duration = max(2 * vy / g, 0.0)
    t = np.linspace(0.0, duration, samples)
    return x0 + vx * t, y0 + vy * t - 0.5 * g * t**2


def plot_simulation(simulation: Simulation, path: str | Path) -> None:
    """Draw ``simulation`` and save it to ``path`` (png, svg or pdf), atomically."""
    fmt = plot_format(path)
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    from halfpipe_cli.io import atomic_output
    from halfpipe_cli.simulation import describe_ramp

    rides = simulation.rides
    first = rides[0]
    g = first.parameters["model"]["g"]
    with plt.rc_context({"font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11,
                         "legend.fontsize": 9.5, "axes.grid": True, "grid.alpha": 0.3}):
        fig = plt.figure(figsize=(13.5, 7.6), layout="constrained")
        grid = fig.add_gridspec(3, 2, width_ratios=[1.25, 1.0])
        geometry = fig.add_subplot(grid[:, 0])
        speed_ax = fig.add_subplot(grid[0, 1])
        load_ax = fig.add_subplot(grid[1, 1], sharex=speed_ax)
        energy_ax = fig.add_subplot(grid[2, 1], sharex=speed_ax)

        speeds = np.concatenate([r.trajectory.speed for r in rides])
        norm = Normalize(vmin=float(np.min(speeds)), vmax=float(np.max(speeds)))
        handles = []
        # The ramp: the trajectory's feet points cover the ridden part; draw the whole
        # ramp from its parameters where the result knows them.
        ramp_x, ramp_y = _ramp_outline(simulation)
        geometry.fill_between(ramp_x, ramp_y, np.min(ramp_y) - 0.3, color="#e8eef5",
                              zorder=0)
        geometry.plot(ramp_x, ramp_y, color="#333333", linewidth=3, zorder=2,
                      solid_capstyle="round")
        handles.append(Line2D([], [], color="#333333", linewidth=3, label="ramp (feet path)"))
        # The CoM path is the same curve under both models (it depends only on the ramp
        # and h); the exact model's is drawn wide, the paper model's thin on top of it, so
        # both colourings (speed) show, and time marks show where each rider is when.
        widths = {"exact": 6.0, "paper": 2.4} if len(rides) > 1 else {r.model: 4.0
                                                                       for r in rides}
        for index, r in enumerate(rides):
            style = _STYLE[r.model]
            tr = r.trajectory
            points = np.column_stack([tr.com_x, tr.com_y]).reshape(-1, 1, 2)
            segments = np.concatenate([points[:-1], points[1:]], axis=1)
            line = LineCollection(segments, cmap="viridis", norm=norm,
                                  linewidths=widths[r.model], capstyle="butt",
                                  zorder=3 if r.model == "exact" else 4)
            line.set_array((tr.speed[:-1] + tr.speed[1:]) / 2)
            geometry.add_collection(line)
            # An invisible copy, so that the legend's "best" place avoids the path too.
            geometry.plot(tr.com_x, tr.com_y, alpha=0.0)
            # One label per model, stacked so that two models' labels do not overlap.
            label_offset = (8, 6 + 15 * index)  # above and right of the apex
            if r.exit.air_height is not None and (r.reached_lip or r.left_ramp is not None):
                fx, fy = flight_path(r, g)
                geometry.plot(fx, fy, color=style["color"], linestyle=":", linewidth=2,
                              zorder=3)
                apex = int(np.argmax(fy))
                geometry.plot(fx[apex], fy[apex], marker="^", color=style["color"],
                              markersize=8, zorder=4)
                geometry.annotate(f"{r.model}: air {r.exit.air_height:.2f} m",
                                  (fx[apex], fy[apex]), textcoords="offset points",
                                  xytext=label_offset, ha="left", va="bottom",
                                  color=style["color"], fontsize=10)
            else:  # stalled or out of time: no flight; say where the ride ended
                ending = "stalled" if r.stalled else "time limit"
                geometry.plot(*r.exit.position, marker="o", color=style["color"],
                              markersize=8, zorder=5)
                geometry.annotate(f"{r.model}: {ending}", r.exit.position,
                                  textcoords="offset points", xytext=label_offset,
                                  ha="left", va="center", color=style["color"], fontsize=10)
            if r.left_ramp is not None:
                geometry.plot(*r.left_ramp.position, marker="X", color=style["color"],
                              markersize=10, zorder=5)
            handles.append(Line2D([], [], color="#777777", linewidth=widths[r.model],
                                  label=f"CoM path, {r.model} model (colour: speed)"))
        if len(rides) > 1:
            # The models share the CoM path and differ in how fast they ride it: mark where
            # each rider is at the same times.
            step = _time_step(max(float(r.trajectory.t[-1]) for r in rides))
            for r in rides:
                tr = r.trajectory
                times = np.arange(step, float(tr.t[-1]), step)
                marker = _TIME_MARKER[r.model]
                geometry.plot(np.interp(times, tr.t, tr.com_x), np.interp(times, tr.t, tr.com_y),
                              linestyle="none", color=_STYLE[r.model]["color"],
                              markeredgecolor="white", zorder=6, **marker)
                handles.append(Line2D([], [], linestyle="none", color=_STYLE[r.model]["color"],
                                      markeredgecolor="white", **marker,
                                      label=f"CoM every {step:g} s, {r.model}"))
        for r in rides:
            if r.reached_lip or r.left_ramp is not None:
                handles.append(Line2D([], [], color=_STYLE[r.model]["color"], linestyle=":",
                                      linewidth=2, marker="^",
                                      label=f"flight after the ramp, {r.model} (no drag)"))
        if any(r.left_ramp for r in rides):
            handles.append(Line2D([], [], color="#555555", marker="X", linestyle="none",
                                  markersize=9, label="left the ramp (lambda < 0)"))
        colorbar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap="viridis"),
                                ax=geometry, location="bottom", shrink=0.7, pad=0.02)
        colorbar.set_label("CoM speed (m/s)")
        geometry.set_aspect("equal", adjustable="datalim")
        geometry.margins(x=0.05, y=0.1)  # room for the labels above the flight apexes
        geometry.autoscale_view()
        geometry.set_xlabel("x (m)")
        geometry.set_ylabel("y (m)")
        geometry.legend(handles=handles, loc="best")
        models = " vs ".join(r.model for r in rides)
        # A long line (a CSV survey's full path) is cut in the middle: the figure clipped it.
        ramp_line = _short_middle(f"{models} model: {describe_ramp(first.parameters['ramp'])}")
        geometry.set_title(f"{ramp_line}\n"
                           f"v0 = {first.parameters['rider']['v0']:g} m/s, m = "
                           f"{first.parameters['rider']['mass']:g} kg, h = "
                           f"{_short(first.parameters['pumping']['h'])}")

        for r in rides:
            style = _STYLE[r.model]
            tr = r.trajectory
            label = r.model
            speed_ax.plot(tr.t, tr.speed, label=label, **style)
            load_ax.plot(tr.t, tr.normal_force / (r.parameters["rider"]["mass"] * g),
                         label=label, **style)
            # Energy changes since the start, in J: E - E0 grows by the pumping work W;
            # E - W - E0 is the drift (zero in exact physics).
            start = tr.energy[0]
            energy_ax.plot(tr.t, tr.energy - start, label=f"E - E0, {label}", **style)
            energy_ax.plot(tr.t, tr.energy - tr.pumping_work - start,
                           label=f"E - W - E0, {label}", color=style["color"], linestyle=":",
                           linewidth=1.8)
            if r.reached_lip:
                for ax in (speed_ax, load_ax, energy_ax):
                    ax.axvline(r.time_to_lip, color=style["color"], alpha=0.35, linewidth=1)
            if r.left_ramp is not None:
                for ax in (speed_ax, load_ax, energy_ax):
                    ax.axvline(r.left_ramp.time, color=style["color"], alpha=0.5,
                               linewidth=1, linestyle="--")
        load_ax.axhline(0.0, color="black", linewidth=0.8)
        speed_ax.set_ylabel("CoM speed (m/s)")
        load_ax.set_ylabel("normal load (g)")
        energy_ax.set_ylabel("CoM energy change (J)")
        energy_ax.ticklabel_format(axis="y", useOffset=False)
        low, high = energy_ax.get_ylim()
        if high - low < 2.0:  # rounding noise only: show it at the scale of 1 J
            middle = 0.5 * (low + high)
            low, high = middle - 1.0, middle + 1.0
        # Headroom above the curves for the legend: with two models its four entries
        # covered part of a curve wherever "best" put them.
        rows = len(rides)  # two entries a ride, two columns
        energy_ax.set_ylim(low, high + (0.2 + 0.12 * rows) * (high - low))
        energy_ax.set_xlabel("time t (s)")
        marks = [text for flag, text in (
            (any(r.reached_lip for r in rides), "thin lines: lip reached"),
            (any(r.left_ramp is not None for r in rides), "dashed: left the ramp")) if flag]
        speed_ax.set_title("against time" + (f" ({'; '.join(marks)})" if marks else ""))
        speed_ax.legend(loc="best")
        load_ax.legend(loc="best")
        energy_ax.legend(loc="upper left", ncol=2)
        for ax in (speed_ax, load_ax):
            ax.tick_params(labelbottom=False)
        with atomic_output(path, "wb", what="--plot") as handle:
            fig.savefig(handle, format=fmt, dpi=130)
        plt.close(fig)


_TIME_MARKER = {"exact": {"marker": "o", "markersize": 10},
                "paper": {"marker": "s", "markersize": 5}}


def _time_step(duration: float) -> float:
    """A round time step (1, 2 or 5 times a power of ten) giving about 4 to 10 marks."""
    raw = duration / 6.0 if duration > 0 else 1.0
    power = 10.0 ** np.floor(np.log10(raw))
    return float(min((m * power for m in (1.0, 2.0, 5.0, 10.0)),
                     key=lambda step: abs(np.log(step / raw))))


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short_middle(text: str, limit: int = 87) -> str:
    """``text`` of at most ``limit`` characters, its middle replaced by "..." if need be."""
    if len(text) <= limit:
        return text
    head = (limit - 3) // 3
    return text[:head] + "..." + text[len(text) - (limit - 3 - head):]


def _ramp_outline(simulation: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """The whole ramp as drawn: from the simulation's ramp object where kept, else the
    ridden feet points."""
    ramp = simulation.ramp
    if ramp is not None:
        u = ramp.check_grid_all()
        points = ramp.evaluate(u)
        return points.x, points.y
    tr = simulation.rides[0].trajectory
    return tr.feet_x, tr.feet_y

"""The figure of ``halfpipe optimise --plot``: the designed ramps beside the baseline.

Left, in true proportions: the feet path of the baseline quarter pipe, the
Euler–Lagrange candidate (when computed) and the direct optimum, each with its CoM
path and the flight after the lip (exact model, no drag), apex marked with the air
height. An Euler–Lagrange candidate that exact physics cannot ride is drawn all the same,
fainter, with a cross where it stops being rideable ("NOT RIDDEN" in the legend) and,
if the rider stalls or leaves it before that place, the part they ride. Right: the feet
path against time α(t) = (α_x, α_y); the CoM speed and the
normal load (g, with the limit) along each ramp under the exact model, against time; and
the curvature κ against arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.forward.flight import flight_path
from halfpipe_cli.model.ramps import ramp_samples
from halfpipe_cli.report.plots import (
    NOTE_BOX,
    plot_format,
    pyplot,
    save_figure,
    wrap_title,
)

STYLE = {"baseline": {"color": "#555555", "linestyle": "-", "label": "baseline quarter pipe"},
         "euler-lagrange": {"color": "#d62728", "linestyle": "--",
                            "label": "Euler-Lagrange candidate"},
         "direct": {"color": "#1f77b4", "linestyle": "-", "label": "direct optimum"}}


_RC = {"font.size": 10.5, "axes.titlesize": 11.5, "axes.labelsize": 10.5,
       "legend.fontsize": 9, "axes.grid": True, "grid.alpha": 0.3}
#: A load at t = 0 this far (g) above the flat ground's 1 g is noted on the load panel.
ENTRY_JUMP = 0.5


@dataclass(frozen=True)
class _Entry:
    """One ramp of the figure: its name (a key of :data:`STYLE`), its check, the candidate
    (None for the baseline), its feet path samples and the exact ride drawn (the whole
    ride, or the part ridden before an unrideable place; None if not ridden at all)."""

    name: str
    check: Any
    candidate: Any
    samples: dict[str, list[float]]
    ride: Any


@dataclass(frozen=True)
class _Axes:
    geometry: Any
    feet: Any
    speed: Any
    load: Any
    kappa: Any
    h: Any


def plot_optimisation(result: Any, path: str | Path) -> None:
    """Draw an :class:`~halfpipe_cli.design.optimisation.Optimisation` and save it to ``path``
    (png, svg or pdf), atomically."""
    plot_format(path)
    plt = pyplot()
    with plt.rc_context(_RC):
        save_figure(optimisation_figure(result), path, dpi=120)


def optimisation_figure(result: Any) -> Any:
    """The figure of an optimisation (a matplotlib Figure; the caller saves and closes
    it)."""
    problem = result.problem
    axes = _layout()
    entries = _entries(result)
    airs = [e.ride.exit.air_height for e in entries
            if e.check.exact is not None and e.ride.reached_lip]
    # Two decimals on the apex labels, three where two would read the same.
    digits = 2 if len({f"{a:.2f}" for a in airs}) == len(airs) else 3
    handles, drawn, kappa_tops = [], {}, []
    for entry in entries:
        first_line = len(axes.geometry.lines)
        handles.append(_draw_design(axes.geometry, entry, problem, digits))
        drawn[entry.name] = list(axes.geometry.lines[first_line:])
        kappa_tops.append(_draw_entry_series(axes, entry, problem))
    _finish_geometry(axes.geometry, result, entries, handles, drawn)
    _finish_feet_axes(axes.feet, result)
    axes.speed.set_ylabel("CoM speed (m/s)")
    axes.speed.set_title("exact model along each ramp")
    _finish_load_axes(axes.load, problem, entries)
    _finish_kappa_axes(axes.kappa, axes.h, kappa_tops)
    return axes.geometry.figure


def _layout() -> _Axes:
    plt = pyplot()
    fig = plt.figure(figsize=(14.5, 9.5), layout="constrained")
    grid = fig.add_gridspec(4, 2, width_ratios=[1.15, 1.0])
    feet = fig.add_subplot(grid[0, 1])
    kappa = fig.add_subplot(grid[3, 1])
    return _Axes(geometry=fig.add_subplot(grid[:, 0]), feet=feet,
                 speed=fig.add_subplot(grid[1, 1], sharex=feet),
                 load=fig.add_subplot(grid[2, 1], sharex=feet), kappa=kappa,
                 h=kappa.twinx())


def _entries(result: Any) -> list[_Entry]:
    out = []
    for name, check, candidate in [("baseline", result.baseline, None)] + [
            (c.method, c.check, c) for c in result.candidates]:
        samples = (ramp_samples(check.ramp, 1601) if check.ramp is not None
                   else candidate.samples())
        ride = check.exact if check.exact is not None else check.partial
        out.append(_Entry(name, check, candidate, samples, ride))
    return out


def _draw_design(ax: Any, entry: _Entry, problem: Any, digits: int) -> Any:
    """One ramp in the geometry panel: its feet path, CoM path and how the exact ride
    went (flight and air height, or where it cannot be ridden); returns its legend
    entry."""
    from matplotlib.lines import Line2D

    style, check, ride = STYLE[entry.name], entry.check, entry.ride
    color, ls = style["color"], style["linestyle"]
    x, y = np.array(entry.samples["x"]), np.array(entry.samples["y"])
    ax.plot(x, y, color=color, linestyle=ls, linewidth=3.0, zorder=3,
            solid_capstyle="round", alpha=1.0 if check.rideable else 0.75)
    ax.plot(x[-1], y[-1], marker="o", color=color, markersize=6, zorder=4)
    label = style["label"]
    if check.pumping is not problem.pumping:
        label += " (pumping optimised)"
    if ride is not None:
        ax.plot(ride.trajectory.com_x, ride.trajectory.com_y, color=color, linestyle=":",
                linewidth=1.4, alpha=0.8, zorder=2)
    if not check.rideable:
        label += _draw_unrideable(ax, entry, color)
    elif ride.reached_lip:
        label += _draw_flight(ax, entry, digits, color)
    else:
        outcome = "thrown off" if ride.left_ramp else ride.outcome.value
        label += f": {outcome} (exact model), peak {ride.max_normal_load_g:.2f} g"
    if ride is not None and ride.left_ramp is not None:
        ax.plot(*ride.left_ramp.position, marker="X", color=color, markersize=10, zorder=5)
        ax.annotate(f"thrown off at s = {ride.left_ramp.s:.3g} m", ride.left_ramp.position,
                    textcoords="offset points", xytext=(8, -12), color=color, fontsize=9,
                    fontweight="bold", bbox=NOTE_BOX, zorder=8)
    return Line2D([], [], color=color, linestyle=ls, linewidth=3, label=_wrap(label, 95))


def _draw_unrideable(ax: Any, entry: _Entry, color: str) -> str:
    """A cross where the exact model cannot ride the ramp, and where the rider stopped
    before it; returns the legend's words for it."""
    failure, ride = entry.check.exact_failure, entry.ride
    label = f": NOT RIDDEN (exact model): {_failure_text(failure)}"
    if failure.where is not None and failure.where.get("x") is not None:
        ax.plot(failure.where["x"], failure.where["y"], marker="X", color=color,
                markersize=12, markeredgecolor="black", zorder=6)
        ax.annotate("not rideable", (failure.where["x"], failure.where["y"]),
                    textcoords="offset points", xytext=(8, -14), color=color, fontsize=9,
                    fontweight="bold")
    if ride is not None:
        tr = ride.trajectory
        label += (f"; the rider {ride.outcome.value} first, at s = {float(tr.s[-1]):.3g} m "
                  f"(peak {ride.max_normal_load_g:.3g} g)")
        if ride.left_ramp is None:
            end_x, end_y = float(tr.feet_x[-1]), float(tr.feet_y[-1])
            ax.plot(end_x, end_y, marker="s", color=color, markersize=8,
                    markeredgecolor="black", zorder=6)
            ax.annotate(ride.outcome.value, (end_x, end_y), textcoords="offset points",
                        xytext=(8, 4), color=color, fontsize=9)
    return label


def _draw_flight(ax: Any, entry: _Entry, digits: int, color: str) -> str:
    """The flight after the lip and its apex, labelled with the air height; returns the
    legend's words for the ride."""
    ride = entry.ride
    fx, fy = flight_path(ride, samples=120)
    ax.plot(fx, fy, color=color, linestyle=(0, (1, 2)), linewidth=1.6, zorder=2)
    apex = int(np.argmax(fy))
    ax.plot(fx[apex], fy[apex], marker="^", color=color, markersize=8, zorder=4)
    left = entry.name == "baseline"  # the baseline's label to the left of its apex
    ax.annotate(f"{ride.exit.air_height:.{digits}f} m", (fx[apex], fy[apex]),
                textcoords="offset points", xytext=(-7 if left else 7, 4),
                ha="right" if left else "left", color=color, fontsize=10, fontweight="bold")
    return (f": air {ride.exit.air_height:.3f} m, peak {ride.max_normal_load_g:.2f} g, "
            f"W {ride.pumping_work:.0f} J")


def _draw_entry_series(axes: _Axes, entry: _Entry, problem: Any) -> tuple[str, bool, float]:
    """The feet position, speed and load against time, and curvature and h along the
    ramp, of one entry; returns (name, rideable, largest |kappa|) for the curvature's
    scale."""
    style, ride, candidate = STYLE[entry.name], entry.ride, entry.candidate
    color, ls = style["color"], style["linestyle"]
    solver_path = candidate is not None and candidate.method == "euler-lagrange"
    if solver_path:  # the solver's alpha(t), and the extremal's own curvature at its
        # samples (a narrow peak of the spline between plot points would be missed)
        t_path, px, py = (np.asarray(candidate.path[k], float) for k in "txy")
        axes.feet.plot(t_path, px, color=color, linestyle="-", linewidth=1.8)
        axes.feet.plot(t_path, py, color=color, linestyle="-.", linewidth=1.8)
        kappa_s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(px), np.diff(py)))])
        kappa = np.asarray(candidate.path["kappa"], float)
    else:
        kappa_s, kappa = np.asarray(entry.samples["s"]), np.asarray(entry.samples["kappa"])
        if ride is not None:
            axes.feet.plot(ride.trajectory.t, ride.trajectory.feet_x, color=color,
                           linestyle="-", linewidth=1.8)
            axes.feet.plot(ride.trajectory.t, ride.trajectory.feet_y, color=color,
                           linestyle="-.", linewidth=1.8)
    axes.kappa.plot(kappa_s, kappa, color=color, linestyle=ls, linewidth=1.8)
    if ride is not None:
        tr = ride.trajectory
        axes.speed.plot(tr.t, tr.speed, color=color, linestyle=ls, linewidth=1.8)
        axes.load.plot(tr.t, tr.normal_force / (problem.mass * problem.g), color=color,
                       linestyle=ls, linewidth=1.8)
        axes.h.plot(tr.s, tr.h, color=color, linestyle=":", linewidth=1.5)
        end = ride.time_to_lip if ride.reached_lip else tr.t[-1]
        for ax in (axes.feet, axes.speed, axes.load):
            ax.axvline(end, color=color, alpha=0.3, linewidth=1)
    else:  # h along the path, as the pumping law gives it
        h = entry.check.pumping.evaluate(np.asarray(entry.samples["y"]),
                                         np.asarray(entry.samples["s"]))[:, 0]
        axes.h.plot(entry.samples["s"], h, color=color, linestyle=":", linewidth=1.5)
    return entry.name, entry.check.rideable, float(np.max(np.abs(kappa)))


def _finish_geometry(ax: Any, result: Any, entries: list[_Entry], handles: list[Any],
                     drawn: dict[str, list]) -> None:
    """Lip (and width) lines, the legend below, the zoom inset, the title."""
    from matplotlib.lines import Line2D

    problem = result.problem
    ax.axhline(problem.height, color="#999999", linewidth=0.8, linestyle="--")
    if problem.width is not None:
        ax.axvline(problem.width, color="#999999", linewidth=0.8, linestyle="--")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    handles.append(Line2D([], [], color="#777777", linestyle=":", linewidth=1.4,
                          label="CoM paths"))
    if any(e.check.exact is not None and e.ride.reached_lip for e in entries):
        handles.append(Line2D([], [], color="#777777", linestyle=(0, (1, 2)), marker="^",
                              label="flight after the lip (exact, no drag)"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=1,
              fontsize=9, frameon=False)
    boxes = _zoom_inset(ax, drawn)
    # The lip height's label at the left, or at the right if the inset or the zoomed
    # region it marks crosses the lip line on the left.
    (_, y0), (_, y1) = ax.get_xlim(), ax.get_ylim()
    level = (problem.height - y0) / (y1 - y0)
    right = any(x_low < 0.4 and y_low - 0.03 <= level <= y_high + 0.03
                for x_low, y_low, _, y_high in boxes)
    ax.annotate(f"lip height H = {problem.height:g} m", (0.99 if right else 0.01,
                                                          problem.height),
                xycoords=("axes fraction", "data"), textcoords="offset points",
                xytext=(0, 4), ha="right" if right else "left", color="#666666",
                fontsize=9, bbox=NOTE_BOX, zorder=10)
    own = [c.method for c in result.candidates if c.check.pumping is not problem.pumping]
    pumping = (f"h = {problem.pumping.formula()}" if not own else
               f"h: {problem.pumping.formula()} (baseline); optimised h(s) "
               f"({', '.join(own)})")
    ax.set_title(wrap_title(
        f"Ramps of lip height {problem.height:g} m for v0 = {problem.v0:g} m/s, m = "
        f"{problem.mass:g} kg, load limit {problem.max_load:g} g",
        f"{pumping}; exact model", width=75))


def _finish_feet_axes(ax: Any, result: Any) -> None:
    """Plain words and a legend for the feet position against time."""
    from matplotlib.lines import Line2D

    ax.set_ylabel("feet position (m)")
    solver = any(c.method == "euler-lagrange" for c in result.candidates)
    ax.set_title("where the feet are, against time" + (
        "\n(Euler-Lagrange: the solver's path; others: the exact ride)" if solver else ""))
    ax.legend(handles=[
        Line2D([], [], color="#555555", linestyle="-", linewidth=1.8,
               label="horizontal position x"),
        Line2D([], [], color="#555555", linestyle="-.", linewidth=1.8, label="height y")],
        loc="upper left", title="colour: ramp, as on the left", title_fontsize=8.5,
        fontsize=8.5)
    ax.tick_params(labelbottom=False)


def _finish_load_axes(ax: Any, problem: Any, entries: list[_Entry]) -> None:
    """The load limit, a scale that keeps it readable, and what the load at t = 0 is."""
    ax.axhline(problem.max_load, color="black", linewidth=0.9, linestyle="--")
    # At the right end, where the rides are over or past their peak load.
    ax.annotate(f"limit {problem.max_load:g} g", (1.0, problem.max_load),
                xycoords=("axes fraction", "data"), textcoords="offset points",
                xytext=(-4, 3), ha="right", fontsize=8.5)
    ax.axhline(0.0, color="black", linewidth=0.6)
    # Keep the limit readable: a ride far above it (a baseline that needs 45 g) is
    # clipped, and its peak is written on the axes instead.
    rides = [(e.name, e.ride) for e in entries if e.ride is not None]
    peaks = {name: r.max_normal_load_g for name, r in rides}
    top = max([1.6 * problem.max_load, 1.0] + [1.1 * v for n, v in peaks.items()
                                               if n == "direct"])
    off = [f"{n} peaks at {v:.3g} g" for n, v in peaks.items() if 1.1 * v > top]
    if off:
        ax.annotate("; ".join(off) + " (off scale)", (0.99, 0.95), xycoords="axes fraction",
                    ha="right", va="top", fontsize=8.5, color="#444444", bbox=NOTE_BOX,
                    zorder=10)
    lows = [float(np.min(r.trajectory.normal_force)) / (problem.mass * problem.g)
            for _, r in rides]
    ax.set_ylim(min(-0.5, 1.1 * min(lows)) if min(lows) > -top else -top, top)
    ax.set_title(entry_load_note(entries, problem) or "normal load, exact model",
                 fontsize=10)
    ax.set_ylabel("normal load (g)")
    ax.set_xlabel("time t (s)")
    ax.tick_params(labelbottom=True)


def entry_load_note(entries: list[_Entry], problem: Any) -> str:
    """Why the load is high at t = 0, where it is: the ramp starts curved (κ(0) > 0)
    while the rider comes off flat ground at 1 g, so the load jumps on entry to
    v²κ_CoM/g + cos θ: physics of the design, not of the integration ("" if no ramp's
    load at t = 0 is :data:`ENTRY_JUMP` above the ground's)."""
    jumps = []
    for entry in entries:
        ride = entry.ride
        if ride is None:
            continue
        load = float(ride.trajectory.normal_force[0]) / (problem.mass * problem.g)
        if load - math.cos(float(entry.samples["theta"][0])) > ENTRY_JUMP:
            jumps.append(f"{entry.name} {load:.1f} g (kappa(0) = "
                         f"{float(entry.samples['kappa'][0]):.2g} 1/m)")
    if not jumps:
        return ""
    return _wrap("normal load; at t = 0 it jumps from flat ground's 1 g, as the ramp "
                 "starts curved: " + ", ".join(jumps), 95, indent="")


def _finish_kappa_axes(kappa_ax: Any, h_ax: Any,
                       kappa_tops: list[tuple[str, bool, float]]) -> None:
    """Labels, and a curvature scale that keeps the rideable ramps readable."""
    kappa_ax.set_xlabel("feet arc length s (m)")
    kappa_ax.set_ylabel("curvature (1/m)")
    kappa_ax.set_title("curvature (lines) and CoM height h (dotted) along each ramp")
    h_ax.set_ylabel("h (m), dotted")
    h_ax.grid(False)
    # An Euler-Lagrange extremal may bend far harder than any ramp (the paper's reach
    # hundreds of 1/m, often in a narrow spike at the lip): keep the baseline and the
    # direct optimum readable, and the extremal too when it is of their size.
    low, high = kappa_ax.get_ylim()
    readable = [v for name, rideable, v in kappa_tops
                if rideable and name != "euler-lagrange"] or [
                    v for _, rideable, v in kappa_tops if rideable]
    limit = 1.5 * max(readable) if readable else max(v for _, _, v in kappa_tops)
    clipped = [(n, v) for n, _, v in kappa_tops if v > limit]
    if clipped:
        kappa_ax.set_ylim(max(low, -limit), limit)
        # On the twin axes of h, which are drawn over the curvature's.
        h_ax.annotate("; ".join(f"{n} |kappa| up to {v:.3g} 1/m" for n, v in clipped)
                      + " (off scale)", (0.99, 0.95), xycoords="axes fraction", ha="right",
                      va="top", fontsize=8.5, color="#444444", bbox=NOTE_BOX, zorder=10)
    else:
        kappa_ax.set_ylim(min(low, 0.0), max(high, limit))


def _failure_text(failure) -> str:
    """A short form of an :class:`~halfpipe_cli.design.optimisation.Unrideable` for a legend."""
    where = failure.where or {}
    if failure.condition == "h-below-radius":
        return (f"h = {where['h']:.3g} m > 1/kappa = {where['radius']:.3g} m at s = "
                f"{where['s']:.3g} m")
    if failure.condition == "path-is-a-ramp":
        return "the path is not a ramp" + (f" (sample {where['point']})" if where else "")
    if "s" in where:
        return f"{failure.condition} at s = {where['s']:.3g} m"
    return failure.condition


def _wrap(text: str, width: int, indent: str = "    ") -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width, subsequent_indent=indent))


def _zoom_inset(ax, drawn: dict[str, list]) -> list[tuple[float, float, float, float]]:
    """When an Euler-Lagrange path dwarfs the other ramps (tens of metres against a few),
    redraw the others, zoomed, in an inset in the corner the long path leaves free.
    Returns the inset and the zoomed region as (x0, y0, x1, y1) in axes fractions (none
    without an inset)."""
    names = [name for name in drawn if name != "euler-lagrange"]
    near = [line for name in names for line in drawn[name]]
    far = drawn.get("euler-lagrange", [])
    if not near or not far:
        return []

    def points(lines: list) -> np.ndarray:
        return np.column_stack([np.concatenate([np.atleast_1d(line.get_xdata())
                                                for line in lines]).astype(float),
                                np.concatenate([np.atleast_1d(line.get_ydata())
                                                for line in lines]).astype(float)])

    inner, outer = points(near), points(far)
    size = float(np.max(np.ptp(inner, axis=0)))
    if float(np.max(np.ptp(np.vstack([inner, outer]), axis=0))) < 3.0 * size:
        return []
    ax.figure.canvas.draw()  # the final limits: the layout and the equal aspect settle them
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # The corner whose box hides the fewest drawn points (of any ramp or path).
    fractions = (np.vstack([inner, outer]) - [x0, y0]) / [x1 - x0, y1 - y0]
    side = 0.34  # axes fraction; the corners leave room for the inset's own tick labels
    title = 0.07  # the band above the inset its title takes, and the labels of points there

    def hidden(place: tuple[float, float]) -> int:
        inside = (fractions >= np.subtract(place, 0.01)) & (
            fractions <= np.add(place, (side + 0.01, side + title)))
        return int(np.sum(np.all(inside, axis=1)))

    places = [(0.09, 0.07), (0.63, 0.07), (0.09, 0.58), (0.63, 0.58)]
    place = min(places, key=hidden)
    inset = ax.inset_axes([*place, side, side])
    for line in near + far:
        inset.plot(line.get_xdata(), line.get_ydata(), color=line.get_color(),
                   linestyle=line.get_linestyle(), linewidth=line.get_linewidth(),
                   marker=line.get_marker(), markersize=line.get_markersize(),
                   alpha=line.get_alpha(), zorder=line.get_zorder())
    margin = 0.08 * size
    low, high = inner.min(axis=0) - margin, inner.max(axis=0) + margin
    inset.set_xlim(low[0], high[0])
    inset.set_ylim(low[1], high[1])
    inset.set_aspect("equal", adjustable="box")  # the limits stay; the box takes the shape
    inset.tick_params(labelsize=8)
    labels = {"baseline": "the baseline", "direct": "the direct optimum"}
    inset.set_title("zoom: " + " and ".join(labels.get(n, n) for n in names), fontsize=8.5)
    ax.indicate_inset_zoom(inset, edgecolor="#777777")
    region = (np.array([low, high]) - [x0, y0]) / [x1 - x0, y1 - y0]
    return [(place[0], place[1], place[0] + side, place[1] + side),
            (region[0, 0], region[0, 1], region[1, 0], region[1, 1])]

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

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from halfpipe_cli.optimisation import Optimisation

STYLE = {"baseline": {"color": "#555555", "linestyle": "-", "label": "baseline quarter pipe"},
         "euler-lagrange": {"color": "#d62728", "linestyle": "--",
                            "label": "Euler-Lagrange candidate"},
         "direct": {"color": "#1f77b4", "linestyle": "-", "label": "direct optimum"}}


def plot_optimisation(result: Optimisation, path: str | Path) -> None:
    """Draw ``result`` and save it to ``path`` (png, svg or pdf), atomically."""
    from halfpipe_cli.plots import flight_path, plot_format

    fmt = plot_format(path)
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from halfpipe_cli.io import atomic_output
    from halfpipe_cli.optimisation import ramp_samples

    problem = result.problem
    g, mass = problem.g, problem.mass
    entries = [("baseline", result.baseline, None)] + [
        (c.method, c.check, c) for c in result.candidates]
    with plt.rc_context({"font.size": 10.5, "axes.titlesize": 11.5, "axes.labelsize": 10.5,
                         "legend.fontsize": 9, "axes.grid": True, "grid.alpha": 0.3}):
        fig = plt.figure(figsize=(14.5, 9.0), layout="constrained")
        grid = fig.add_gridspec(4, 2, width_ratios=[1.15, 1.0])
        geometry = fig.add_subplot(grid[:, 0])
        alpha_ax = fig.add_subplot(grid[0, 1])
        speed_ax = fig.add_subplot(grid[1, 1], sharex=alpha_ax)
        load_ax = fig.add_subplot(grid[2, 1], sharex=alpha_ax)
        kappa_ax = fig.add_subplot(grid[3, 1])
        h_ax = kappa_ax.twinx()

        handles = []
        kappa_tops = []
        drawn: dict[str, list] = {}  # the geometry lines of each entry, for the zoom
        airs = [check.exact.exit.air_height for _, check, _ in entries
                if check.exact is not None and check.exact.reached_lip]
        # Two decimals on the apex labels, three where two would read the same.
        digits = 2 if len({f"{a:.2f}" for a in airs}) == len(airs) else 3
        for name, check, candidate in entries:
            first_line = len(geometry.lines)
            style = STYLE[name]
            color, ls = style["color"], style["linestyle"]
            if check.ramp is not None:
                samples = ramp_samples(check.ramp, 1601)
            else:
                samples = candidate.samples()
            x, y = np.array(samples["x"]), np.array(samples["y"])
            # What the exact model rode: the whole ramp, or (unrideable) the part before
            # the place where it stops being rideable, if the rider stops before it.
            ride = check.exact if check.exact is not None else check.partial
            geometry.plot(x, y, color=color, linestyle=ls, linewidth=3.0, zorder=3,
                          solid_capstyle="round", alpha=1.0 if check.rideable else 0.75)
            geometry.plot(x[-1], y[-1], marker="o", color=color, markersize=6, zorder=4)
            label = style["label"]
            if check.pumping is not problem.pumping:
                label += " (pumping optimised)"
            if ride is not None:
                tr = ride.trajectory
                geometry.plot(tr.com_x, tr.com_y, color=color, linestyle=":", linewidth=1.4,
                              alpha=0.8, zorder=2)
            if not check.rideable:
                failure = check.exact_failure
                label += f": NOT RIDDEN (exact model): {_failure_text(failure)}"
                if failure.where is not None and failure.where.get("x") is not None:
                    geometry.plot(failure.where["x"], failure.where["y"], marker="X",
                                  color=color, markersize=12, markeredgecolor="black",
                                  zorder=6)
                    geometry.annotate("not rideable", (failure.where["x"], failure.where["y"]),
                                      textcoords="offset points", xytext=(8, -14),
                                      color=color, fontsize=9, fontweight="bold")
                if ride is not None:
                    label += (f"; the rider {ride.outcome.value} first, at s = "
                              f"{float(ride.trajectory.s[-1]):.3g} m (peak "
                              f"{ride.max_normal_load_g:.3g} g)")
                    if ride.left_ramp is None:
                        end_x, end_y = float(tr.feet_x[-1]), float(tr.feet_y[-1])
                        geometry.plot(end_x, end_y, marker="s", color=color, markersize=8,
                                      markeredgecolor="black", zorder=6)
                        geometry.annotate(ride.outcome.value, (end_x, end_y),
                                          textcoords="offset points", xytext=(8, 4),
                                          color=color, fontsize=9)
            elif ride.reached_lip:
                fx, fy = flight_path(ride, g, samples=120)
                geometry.plot(fx, fy, color=color, linestyle=(0, (1, 2)), linewidth=1.6,
                              zorder=2)
                apex = int(np.argmax(fy))
                geometry.plot(fx[apex], fy[apex], marker="^", color=color, markersize=8,
                              zorder=4)
                left = name == "baseline"  # the baseline's label to the left of its apex
                geometry.annotate(f"{ride.exit.air_height:.{digits}f} m", (fx[apex], fy[apex]),
                                  textcoords="offset points", xytext=(-7 if left else 7, 4),
                                  ha="right" if left else "left", color=color,
                                  fontsize=10, fontweight="bold")
                label += (f": air {ride.exit.air_height:.3f} m, peak "
                          f"{ride.max_normal_load_g:.2f} g, W {ride.pumping_work:.0f} J")
            else:
                outcome = "left the ramp" if ride.left_ramp else ride.outcome.value
                label += f": {outcome} (exact model), peak {ride.max_normal_load_g:.2f} g"
            if ride is not None and ride.left_ramp is not None:
                geometry.plot(*ride.left_ramp.position, marker="X", color=color,
                              markersize=10, zorder=5)
            handles.append(Line2D([], [], color=color, linestyle=ls, linewidth=3,
                                  label=_wrap(label, 95)))
            drawn[name] = list(geometry.lines[first_line:])

            # alpha(t): the solver's path for Euler-Lagrange, the exact ride's otherwise.
            if candidate is not None and candidate.method == "euler-lagrange":
                t_path, x_path, y_path = (np.asarray(candidate.path[k]) for k in "txy")
                alpha_ax.plot(t_path, x_path, color=color, linestyle="--", linewidth=1.8)
                alpha_ax.plot(t_path, y_path, color=color, linestyle="-.", linewidth=1.8)
            elif ride is not None:
                alpha_ax.plot(tr.t, tr.feet_x, color=color, linestyle="-", linewidth=1.8)
                alpha_ax.plot(tr.t, tr.feet_y, color=color, linestyle="-.", linewidth=1.8)
            if candidate is not None and candidate.method == "euler-lagrange":
                # The extremal's own curvature at its samples (a narrow peak of the
                # spline between plot points would be missed).
                px, py = (np.asarray(candidate.path[k], float) for k in "xy")
                kappa_s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(px),
                                                                    np.diff(py)))])
                kappa = np.asarray(candidate.path["kappa"], float)
            else:
                kappa_s, kappa = np.asarray(samples["s"]), np.asarray(samples["kappa"])
            kappa_ax.plot(kappa_s, kappa, color=color, linestyle=ls, linewidth=1.8)
            kappa_tops.append((name, check.rideable, float(np.max(np.abs(kappa)))))
            if ride is not None:
                speed_ax.plot(tr.t, tr.speed, color=color, linestyle=ls, linewidth=1.8)
                load_ax.plot(tr.t, tr.normal_force / (mass * g), color=color, linestyle=ls,
                             linewidth=1.8)
                h_ax.plot(tr.s, tr.h, color=color, linestyle=":", linewidth=1.5)
                end = ride.time_to_lip if ride.reached_lip else tr.t[-1]
                for ax in (alpha_ax, speed_ax, load_ax):
                    ax.axvline(end, color=color, alpha=0.3, linewidth=1)
            else:  # h along the path, as the pumping law gives it
                h = check.pumping.evaluate(np.asarray(samples["y"]),
                                           np.asarray(samples["s"]))[:, 0]
                h_ax.plot(samples["s"], h, color=color, linestyle=":", linewidth=1.5)

        geometry.axhline(problem.height, color="#999999", linewidth=0.8, linestyle="--")
        if problem.width is not None:
            geometry.axvline(problem.width, color="#999999", linewidth=0.8, linestyle="--")
        geometry.set_aspect("equal", adjustable="datalim")
        geometry.set_xlabel("x (m)")
        geometry.set_ylabel("y (m)")
        handles.append(Line2D([], [], color="#777777", linestyle=":", linewidth=1.4,
                              label="CoM paths"))
        if any(check.exact is not None and check.exact.reached_lip
               for _, check, _ in entries):
            handles.append(Line2D([], [], color="#777777", linestyle=(0, (1, 2)), marker="^",
                                  label="flight after the lip (exact, no drag)"))
        geometry.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07),
                        ncol=1, fontsize=9, frameon=False)
        boxes = _zoom_inset(geometry, drawn)
        # The lip height's label at the left, or at the right if the inset or the zoomed
        # region it marks crosses the lip line on the left.
        (_, y0), (_, y1) = geometry.get_xlim(), geometry.get_ylim()
        level = (problem.height - y0) / (y1 - y0)
        right = any(x_low < 0.4 and y_low - 0.03 <= level <= y_high + 0.03
                    for x_low, y_low, _, y_high in boxes)
        geometry.annotate(f"lip height H = {problem.height:g} m",
                          (0.99 if right else 0.01, problem.height),
                          xycoords=("axes fraction", "data"), textcoords="offset points",
                          xytext=(0, 4), ha="right" if right else "left",
                          color="#666666", fontsize=9, bbox=_NOTE_BOX, zorder=10)
        own = [c.method for c in result.candidates if c.check.pumping is not problem.pumping]
        pumping_title = (f"h = {_short(problem.pumping.formula(), 58)}" if not own else
                         f"h: {_short(problem.pumping.formula(), 40)} (baseline); "
                         f"optimised h(s) ({', '.join(own)})")
        geometry.set_title(
            f"Ramps of lip height {problem.height:g} m for v0 = {problem.v0:g} m/s, m = "
            f"{mass:g} kg, load limit {problem.max_load:g} g\n{pumping_title}; exact model")

        alpha_ax.set_ylabel("feet position (m)")
        alpha_ax.set_title("feet path against time: alpha_x (solid/dashed), alpha_y (dash-dot)"
                           + ("\n(Euler-Lagrange: the solver's alpha(t); others: the exact ride)"
                              if any(c.method == "euler-lagrange" for c in result.candidates)
                              else ""))
        speed_ax.set_ylabel("CoM speed (m/s)")
        speed_ax.set_title("exact model along each ramp")
        load_ax.axhline(problem.max_load, color="black", linewidth=0.9, linestyle="--")
        # At the right end, where the rides are over or past their peak load.
        load_ax.annotate(f"limit {problem.max_load:g} g", (1.0, problem.max_load),
                         xycoords=("axes fraction", "data"), textcoords="offset points",
                         xytext=(-4, 3), ha="right", fontsize=8.5)
        load_ax.axhline(0.0, color="black", linewidth=0.6)
        # Keep the limit readable: a ride far above it (a baseline that needs 45 g) is
        # clipped, and its peak is written on the axes instead.
        rides = [(name, check.exact if check.exact is not None else check.partial)
                 for name, check, _ in entries]
        rides = [(name, r) for name, r in rides if r is not None]
        peaks = {name: r.max_normal_load_g for name, r in rides}
        top = max([1.6 * problem.max_load, 1.0] + [1.1 * v for n, v in peaks.items()
                                                   if n == "direct"])
        off = [f"{n} peaks at {v:.3g} g" for n, v in peaks.items() if 1.1 * v > top]
        if off:
            load_ax.annotate("; ".join(off) + " (off scale)", (0.99, 0.95),
                             xycoords="axes fraction", ha="right", va="top", fontsize=8.5,
                             color="#444444", bbox=_NOTE_BOX, zorder=10)
        lows = [float(np.min(r.trajectory.normal_force)) / (mass * g) for _, r in rides]
        load_ax.set_ylim(min(-0.5, 1.1 * min(lows)) if min(lows) > -top else -top, top)
        load_ax.set_ylabel("normal load (g)")
        load_ax.set_xlabel("time t (s)")
        for ax in (alpha_ax, speed_ax):
            ax.tick_params(labelbottom=False)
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
        clipped = [(n, v) for n, rideable, v in kappa_tops if v > limit]
        if clipped:
            kappa_ax.set_ylim(max(low, -limit), limit)
            # On the twin axes of h, which are drawn over the curvature's.
            h_ax.annotate("; ".join(f"{n} |kappa| up to {v:.3g} 1/m" for n, v in clipped)
                              + " (off scale)", (0.99, 0.95), xycoords="axes fraction",
                              ha="right", va="top", fontsize=8.5, color="#444444",
                              bbox=_NOTE_BOX, zorder=10)
        else:
            kappa_ax.set_ylim(min(low, 0.0), max(high, limit))
        with atomic_output(path, "wb", what="--plot") as handle:
            fig.savefig(handle, format=fmt, dpi=120)
        plt.close(fig)


def _failure_text(failure) -> str:
    """A short form of an :class:`~halfpipe_cli.optimisation.Unrideable` for a legend."""
    where = failure.where or {}
    if failure.condition == "h-below-radius":
        return (f"h = {where['h']:.3g} m > 1/kappa = {where['radius']:.3g} m at s = "
                f"{where['s']:.3g} m")
    if failure.condition == "path-is-a-ramp":
        return "the path is not a ramp" + (f" (sample {where['point']})" if where else "")
    if "s" in where:
        return f"{failure.condition} at s = {where['s']:.3g} m"
    return failure.condition


#: Behind notes written over curves: keeps them readable.
_NOTE_BOX = {"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": "none",
             "alpha": 0.85}


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width, subsequent_indent="    "))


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

    def hidden(place: tuple[float, float]) -> int:
        inside = (fractions >= np.subtract(place, 0.01)) & (
            fractions <= np.add(place, side + 0.01))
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


def _short(text: str, limit: int = 70) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."

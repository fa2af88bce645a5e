"""The figure of ``halfpipe optimise --plot``: the designed ramps beside the baseline.

Left, in true proportions: the feet path of the baseline quarter pipe, the
Euler–Lagrange candidate (when computed) and the direct optimum, each with its CoM
path and the flight after the lip (exact model, no drag), apex marked with the air
height. Right: the feet path against time α(t) = (α_x, α_y); the CoM speed and the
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


def _flight(ride, g: float) -> tuple[np.ndarray, np.ndarray]:
    (x0, y0), (vx, vy) = ride.exit.position, ride.exit.velocity
    duration = max(2 * vy / g, 0.0)
    t = np.linspace(0.0, duration, 120)
    return x0 + vx * t, y0 + vy * t - 0.5 * g * t**2


def plot_optimisation(result: Optimisation, path: str | Path) -> None:
    """Draw ``result`` and save it to ``path`` (png, svg or pdf), atomically."""
    from halfpipe_cli.plots import plot_format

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
        for name, check, candidate in entries:
            style = STYLE[name]
            color, ls = style["color"], style["linestyle"]
            samples = ramp_samples(check.ramp, 401)
            x, y = np.array(samples["x"]), np.array(samples["y"])
            ride = check.exact
            tr = ride.trajectory
            geometry.plot(x, y, color=color, linestyle=ls, linewidth=3.0, zorder=3,
                          solid_capstyle="round")
            geometry.plot(tr.com_x, tr.com_y, color=color, linestyle=":", linewidth=1.4,
                          alpha=0.8, zorder=2)
            geometry.plot(x[-1], y[-1], marker="o", color=color, markersize=6, zorder=4)
            label = style["label"]
            if check.pumping is not problem.pumping:
                label += " (pumping optimised)"
            if ride.reached_lip:
                fx, fy = _flight(ride, g)
                geometry.plot(fx, fy, color=color, linestyle=(0, (1, 2)), linewidth=1.6,
                              zorder=2)
                apex = int(np.argmax(fy))
                geometry.plot(fx[apex], fy[apex], marker="^", color=color, markersize=8,
                              zorder=4)
                geometry.annotate(f"{ride.exit.air_height:.2f} m", (fx[apex], fy[apex]),
                                  textcoords="offset points", xytext=(7, 4), color=color,
                                  fontsize=10, fontweight="bold")
                label += (f": air {ride.exit.air_height:.3f} m, peak "
                          f"{ride.max_normal_load_g:.2f} g, W {ride.pumping_work:.0f} J")
            else:
                outcome = "left the ramp" if ride.left_ramp else ride.outcome.value
                label += f": {outcome} (exact model), peak {ride.max_normal_load_g:.2f} g"
                if ride.left_ramp is not None:
                    geometry.plot(*ride.left_ramp.position, marker="X", color=color,
                                  markersize=10, zorder=5)
            handles.append(Line2D([], [], color=color, linestyle=ls, linewidth=3, label=label))

            # alpha(t): the solver's path for Euler-Lagrange, the exact ride's otherwise.
            if candidate is not None and candidate.method == "euler-lagrange":
                t_path, x_path, y_path = (np.asarray(candidate.path[k]) for k in "txy")
                alpha_ax.plot(t_path, x_path, color=color, linestyle="--", linewidth=1.8)
                alpha_ax.plot(t_path, y_path, color=color, linestyle="-.", linewidth=1.8)
            else:
                alpha_ax.plot(tr.t, tr.feet_x, color=color, linestyle="-", linewidth=1.8)
                alpha_ax.plot(tr.t, tr.feet_y, color=color, linestyle="-.", linewidth=1.8)
            speed_ax.plot(tr.t, tr.speed, color=color, linestyle=ls, linewidth=1.8)
            load_ax.plot(tr.t, tr.normal_force / (mass * g), color=color, linestyle=ls,
                         linewidth=1.8)
            kappa_ax.plot(samples["s"], samples["kappa"], color=color, linestyle=ls,
                          linewidth=1.8)
            h_ax.plot(tr.s, tr.h, color=color, linestyle=":", linewidth=1.5)
            end = ride.time_to_lip if ride.reached_lip else tr.t[-1]
            for ax in (alpha_ax, speed_ax, load_ax):
                ax.axvline(end, color=color, alpha=0.3, linewidth=1)

        geometry.axhline(problem.height, color="#999999", linewidth=0.8, linestyle="--")
        geometry.annotate(f"lip height H = {problem.height:g} m", (0.0, problem.height),
                          textcoords="offset points", xytext=(2, 4), color="#666666",
                          fontsize=9)
        if problem.width is not None:
            geometry.axvline(problem.width, color="#999999", linewidth=0.8, linestyle="--")
        geometry.set_aspect("equal", adjustable="datalim")
        geometry.set_xlabel("x (m)")
        geometry.set_ylabel("y (m)")
        handles += [Line2D([], [], color="#777777", linestyle=":", linewidth=1.4,
                           label="CoM paths"),
                    Line2D([], [], color="#777777", linestyle=(0, (1, 2)), marker="^",
                           label="flight after the lip (exact, no drag)")]
        geometry.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07),
                        ncol=1, fontsize=9, frameon=False)
        geometry.set_title(
            f"Ramps of lip height {problem.height:g} m for v0 = {problem.v0:g} m/s, m = "
            f"{mass:g} kg, load limit {problem.max_load:g} g\nh = "
            f"{_short(problem.pumping.formula(), 58)}; exact model")

        alpha_ax.set_ylabel("feet position (m)")
        alpha_ax.set_title("feet path against time: alpha_x (solid/dashed), alpha_y (dash-dot)")
        speed_ax.set_ylabel("CoM speed (m/s)")
        speed_ax.set_title("exact model along each ramp")
        load_ax.axhline(problem.max_load, color="black", linewidth=0.9, linestyle="--")
        load_ax.annotate(f"limit {problem.max_load:g} g", (0, problem.max_load),
                         xycoords=("axes fraction", "data"), textcoords="offset points",
                         xytext=(4, 3), fontsize=8.5)
        load_ax.axhline(0.0, color="black", linewidth=0.6)
        # Keep the limit readable: a ride far above it (a baseline that needs 45 g) is
        # clipped, and its peak is written on the axes instead.
        peaks = {name: check.exact.max_normal_load_g for name, check, _ in entries}
        top = max([1.6 * problem.max_load, 1.0] + [1.1 * v for n, v in peaks.items()
                                                   if n != "baseline"])
        if peaks["baseline"] > top:
            load_ax.annotate(f"baseline peaks at {peaks['baseline']:.3g} g (off scale)",
                             (0.99, 0.95), xycoords="axes fraction", ha="right", va="top",
                             fontsize=8.5, color=STYLE["baseline"]["color"])
        else:
            top = max(top, 1.1 * peaks["baseline"])
        lows = [float(np.min(check.exact.trajectory.normal_force)) / (mass * g)
                for _, check, _ in entries]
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
        low, high = kappa_ax.get_ylim()
        kappa_ax.set_ylim(min(low, 0.0), max(high, 1.5 * max(
            float(np.max(ramp_samples(check.ramp)["kappa"])) for _, check, _ in entries)))
        with atomic_output(path, "wb", what="--plot") as handle:
            fig.savefig(handle, format=fmt, dpi=120)
        plt.close(fig)


def _short(text: str, limit: int = 70) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."

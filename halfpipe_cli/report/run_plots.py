"""The terminal summary and the figure of ``halfpipe run`` (rendering only).

The figure: the run from above (z down the pipe against x across it) and from the side
(the CoM's height in the cross-section against z), the amplitude and the air time of each
hit as bars, and the CoM's speed and the normal load against time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from halfpipe_cli.report.text import table_row

_PHASE_STYLE = {"climb": {"color": "#1f77b4"}, "descent": {"color": "#2ca02c"},
                "flight": {"color": "#d62728", "linestyle": "--"}}


def _end_sentence(result: Any) -> str:
    end = result.end
    where = (f"on hit {end.get('hit')}'s {end.get('phase')} at t = {end.get('time', 0):.4g} s, "
             f"z = {end.get('z', 0):.4g} m")
    return {"end-of-pipe": f"the run reached the pipe's end ({where})",
            "hits": f"the run stopped after its last hit ({where})",
            "stalled": f"the rider stalled below the lip and turned back ({where})",
            "left-ramp": f"the rider lost contact below the lip ({where})",
            "time-limit": f"a ride reached the time limit ({where})"}.get(
        result.outcome, f"the run ended: {result.outcome} ({where})")


def run_table(result: Any) -> str:
    """One line per hit (wall, time, exit speeds, amplitude, air time, where it landed,
    load), then how the run ended and its warnings."""
    model = result.parameters["model"]
    snow = model.get("snow", {})
    lines = [f"halfpipe run: {len(result.hits)} hits in {result.total_time:.4g} s over "
             f"{result.distance_along_pipe:.4g} m of pipe ({model.get('line', 'free')} line; "
             f"mu {snow.get('friction', 0):g}, C_dA {snow.get('drag_area', 0):g} m^2, "
             f"incline {snow.get('incline', 0):g} deg)"]
    header = ["wall", "t (s)", "v (m/s)", "v_y (m/s)", "w (m/s)", "air (m)", "air t (s)",
              "land z (m)", "load (g)"]
    lines.append(table_row("hit", header, 5, 11))
    for hit in result.hits:
        lines.append(table_row(str(hit.index), [
            hit.wall, hit.time, hit.speed, hit.vertical_speed, hit.axial_speed,
            hit.air_height, hit.air_time, hit.landing_position[2], hit.max_normal_load_g],
            5, 11))
    lines.append(_end_sentence(result))
    lines += [f"warning: {w}" for w in result.warnings()]
    return "\n".join(lines)


def plot_run(result: Any, path: str | Path) -> None:
    """Write the figure of a run to ``path`` (png, svg or pdf by extension), atomically."""
    from halfpipe_cli.report.plots import _RC, plot_format, pyplot, save_figure

    plot_format(path)
    plt = pyplot()
    with plt.rc_context(_RC):
        save_figure(run_figure(result), path, dpi=130)


def _by_phase(ax: Any, tr: Any, horizontal: np.ndarray, vertical: np.ndarray) -> None:
    """Draw each phase's stretch of the trajectory in its colour (one legend entry each)."""
    seen: set[str] = set()
    change = np.flatnonzero((tr.phase[1:] != tr.phase[:-1]) | (tr.hit[1:] != tr.hit[:-1]))
    starts = np.concatenate([[0], change + 1])
    ends = np.concatenate([change + 1, [len(tr.t)]])
    for a, b in zip(starts, ends):
        phase = str(tr.phase[a])
        ax.plot(horizontal[a:b], vertical[a:b], lw=1.3, label=None if phase in seen else phase,
                **_PHASE_STYLE.get(phase, {}))
        seen.add(phase)


def run_figure(result: Any) -> Any:
    """The figure of a run (a matplotlib Figure; the caller saves and closes it)."""
    from halfpipe_cli.report.plots import pyplot, wrap_title

    plt = pyplot()
    tr = result.trajectory
    fig, axes = plt.subplot_mosaic([["above", "above", "side", "side"],
                                    ["amplitude", "airtime", "speed", "load"]],
                                   figsize=(15.0, 9.0), layout="constrained")
    _by_phase(axes["above"], tr, tr.z, tr.x)
    axes["above"].set(xlabel="z along the pipe (m)", ylabel="x across the pipe (m)",
                      title="from above (CoM)")
    axes["above"].legend(loc="upper right")
    _by_phase(axes["side"], tr, tr.z, tr.y)
    lip = result.parameters["pipe"]["lip_height"]
    axes["side"].axhline(lip, color="0.5", lw=0.8, ls=":")
    axes["side"].set(xlabel="z along the pipe (m)", ylabel="CoM height y (m)",
                     title="from the side (cross-section height)")
    index = [hit.index for hit in result.hits]
    axes["amplitude"].bar(index, [hit.air_height for hit in result.hits], color="#9467bd")
    axes["amplitude"].set(xlabel="hit", ylabel="air above the lip (m)", title="amplitude")
    axes["airtime"].bar(index, [hit.air_time for hit in result.hits], color="#8c564b")
    axes["airtime"].set(xlabel="hit", ylabel="air time (s)", title="air time")
    axes["speed"].plot(tr.t, tr.speed, color="#1f77b4", lw=1.2)
    axes["speed"].set(xlabel="t (s)", ylabel="CoM speed (m/s)", title="speed (3-D)")
    axes["load"].plot(tr.t, tr.normal_load_g, color="#ff7f0e", lw=1.2)
    axes["load"].set(xlabel="t (s)", ylabel="normal load (g)", title="normal load")
    fig.suptitle(wrap_title(run_table(result).splitlines()[0],
                            f"model: {result.parameters['model']['description']}"))
    return fig


__all__ = ["plot_run", "run_figure", "run_table"]

"""The ``halfpipe`` command line: thin click wrappers over the Python API.

Exit codes: 0 success; 1 a solver or physics outcome that is not a result (or a native
build failure); 2 a usage or input error; 130 interrupted (SIGINT, Ctrl-C). User errors
never print a traceback; ``halfpipe --debug VERB …`` shows them (the exit code stays the
same).
"""

from __future__ import annotations

import os
import sys
import traceback
import warnings
from collections.abc import Callable
from typing import Any

import click
from click.core import ParameterSource

from halfpipe_cli import __version__
from halfpipe_cli.cli.help import GroupedCommand, HalfpipeGroup
from halfpipe_cli.cli.options import FiniteNumber, scenario_number
from halfpipe_cli.config.scenario import Field
from halfpipe_cli.errors import HalfpipeError

#: m: the default largest distance between the points of ``optimise --ramp-csv``.
RAMP_CSV_SPACING = 0.05

_state = {"debug": False}


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    click.echo(f"halfpipe: warning: {message}", err=True)


def emit_json(target: str, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``target`` (``-`` for stdout), atomically for files."""
    from halfpipe_cli.report.io import write_json

    write_json(target, payload)


def write_outputs(result: Any, json_target: str | None, csv_target: str | None,
                  plot_target: str | None = None,
                  draw: Callable[[Any, str], None] | None = None) -> bool:
    """Write the outputs asked for (``-``: stdout), the figure by ``draw(result, path)``;
    return whether stdout is still free for the summary table."""
    if json_target:
        emit_json(json_target, result.to_dict())
    if csv_target:
        result.write_csv(csv_target)
    if plot_target and draw is not None:
        draw(result, plot_target)
    return "-" not in (json_target, csv_target)


def report(result: Any, quiet: bool, stdout_free: bool) -> None:
    """The summary table on stdout (it ends with the warnings); without it (``--quiet``,
    or stdout taken by an output) the warnings alone, on stderr."""
    if stdout_free and not quiet:
        click.echo(result.table())
        return
    for warning in result.warnings():
        click.echo(f"halfpipe: warning: {warning}", err=True)


def output_targets(scenario: Any, **flags: str | None) -> dict[str, tuple[str, str | None]]:
    """{option: (name, path)}: each output from its flag, else from the scenario's
    ``[outputs]`` (then named by the file and key, for messages)."""
    outputs = scenario.section("outputs")
    return {option: (f"--{option}", path) if path is not None else
            (f"{scenario.source}: [outputs].{option}", outputs.get(option))
            for option, path in flags.items()}


def scenario_input(scenario: Any, flag: str, value: Any, section: str, key: str
                   ) -> dict[str, Any]:
    """{name: path} of an input file: from its flag, else from the scenario (then named by
    file and key); empty if neither gives one."""
    if value is not None:
        return {flag: value}
    given = scenario.get(section, key)
    return {f"{scenario.source}: [{section}].{key}": given} if given is not None else {}


def check_outputs(inputs: dict[str, Any] | None = None,
                  targets: dict[str, tuple[str, str | None]] | None = None) -> None:
    """Fail early (exit 2) if an output target cannot be written, if two outputs name the
    same file (or both standard output, ``-``), or if an output would overwrite one of the
    ``inputs`` ({option: path}); ``targets`` as :func:`output_targets` gives them."""
    import os

    from halfpipe_cli.errors import InputError
    from halfpipe_cli.report.io import check_writable

    named = dict((targets or {}).values())
    to_stdout = [name for name, path in named.items() if str(path) == "-"]
    if len(to_stdout) > 1:
        flags = " and ".join(f"{name} -" for name in to_stdout)
        raise InputError(f"{flags} cannot both write to standard output")
    seen: dict[str, str] = {}
    for name, path in {**(inputs or {}), **named}.items():
        if path is None or str(path) == "-":
            continue
        if name in named:
            check_writable(path, name)
        real = os.path.realpath(path)
        if real in seen:
            raise InputError(f"{name}: '{path}' is the file of {seen[real]} too; an output "
                             "must not overwrite an input or another output")
        seen[real] = name


def _options(*decorators: Callable[[Callable], Callable]) -> Callable[[Callable], Callable]:
    """Several click options as one decorator (for options that verbs share)."""
    def apply(function: Callable) -> Callable:
        for decorator in reversed(decorators):
            function = decorator(function)
        return function

    return apply


#: The named strategies' parameters and defaults (pumping.PARAMETERS; a test keeps them
#: equal, so that the CLI's start-up does not import NumPy).
PUMP_PARAM_HELP = ("A parameter of the strategy, NAME=VALUE; repeatable. none: h_const (0.9 m); "
                   "paper: offset (1), amplitude (1), steepness (5), y_mid (5 m); stand-up: "
                   "h1 (0.7 m), h2 (1 m), y1 (0 m), y2 (3 m). A parameter not given keeps the "
                   "scenario's value if --pump names the scenario's strategy, else takes "
                   "this default.")

#: Where a verb's scenario comes from (simulate, optimise).
SOURCE_OPTIONS = _options(
    click.option("--preset", help="Preset to start from (default: default)."),
    click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False),
                 help="Scenario TOML file to start from."),
)
#: The rider and gravity (simulate, optimise).
RIDER_OPTIONS = _options(
    click.option("--v0", type=scenario_number("rider", "v0"),
                 help="CoM speed at the start (m/s)."),
    click.option("--mass", type=scenario_number("rider", "mass"), help="Rider mass (kg)."),
    click.option("--g", "g", type=scenario_number("model", "g"),
                 help="Gravitational acceleration (m/s^2)."),
)
#: Real snow, physics.md §5 (simulate, sweep; optimise all but --axial-speed); each also a
#: scenario key and a grid axis.
CROSS_SECTION_SNOW_OPTIONS = (
    click.option("--friction", type=scenario_number("model", "friction"),
                 help="Coulomb friction coefficient mu of the board on the snow (default 0; "
                      "measured 0.026-0.143)."),
    click.option("--drag-area", type=scenario_number("rider", "drag_area"),
                 help="Rider's drag area C_dA (m^2; default 0; measured 0.35-0.55)."),
    click.option("--air-density", type=scenario_number("model", "air_density"),
                 help="Air density rho (kg/m^3; default 1.0, about 2,000 m altitude)."),
    click.option("--incline", type=scenario_number("model", "incline"),
                 help="The pipe's fall below the horizontal (degrees; default 0; FIS "
                      "pipes 17.5-18.5)."),
)
SNOW_OPTIONS = _options(
    *CROSS_SECTION_SNOW_OPTIONS,
    click.option("--axial-speed", type=scenario_number("rider", "axial_speed"),
                 help="Speed along the pipe at the start (m/s; default 0); --v0 is the "
                      "speed across it."),
)
#: A named pumping strategy and its parameters (simulate, optimise).
#: The integrator and its tolerances (simulate, run: a run's time limit is per climb and
#: descent).
SOLVER_OPTIONS = _options(
    click.option("--integrator", type=click.Choice(["scipy", "native"]),
                 help="native: the compiled DOP853 (default); scipy: solve_ivp, the "
                      "cross-check (also chosen by a --method other than DOP853)."),
    click.option("--method", type=click.Choice(["DOP853", "RK45", "RK23", "Radau", "BDF",
                                                "LSODA"]),
                 help="scipy method (default DOP853)."),
    click.option("--rtol", type=scenario_number("solver", "rtol"),
                 help="Relative tolerance (default 1e-10)."),
    click.option("--atol", type=scenario_number("solver", "atol"),
                 help="Absolute tolerance (default 1e-12)."),
    click.option("--max-step", type=scenario_number("solver", "max_step"),
                 help="Largest time step (s; never more than 1 s, which the events need)."),
    click.option("--t-max", type=scenario_number("solver", "t_max"),
                 help="Time limit (s; default 60; in a run, of each climb and descent)."),
)
PUMP_OPTIONS = _options(
    click.option("--pump", type=click.Choice(["none", "paper", "stand-up"]),
                 help="Named pumping strategy."),
    click.option("--pump-param", "pump_params", multiple=True, metavar="NAME=VALUE",
                 help=PUMP_PARAM_HELP),
)


def _option_of(ctx: click.Context, parameter: str) -> click.Option | None:
    """The command's option for an API parameter (``"t_max"`` -> ``--t-max``), if any."""
    spelled = f"--{parameter.replace('_', '-')}"
    for option in ctx.command.params:
        if isinstance(option, click.Option) and (option.name == parameter
                                                 or spelled in option.opts):
            return option
    return None


def flag_for(ctx: click.Context, parameter: str) -> str | None:
    """The command-line flag of an API parameter (``"t_max"`` -> ``--t-max``), if the
    command has it and the value was given on the command line (else None: the value
    came from the scenario or a default, and the message keeps the parameter's name)."""
    option = _option_of(ctx, parameter)
    if option is None:
        return _pump_param_flag(ctx, parameter)
    if ctx.get_parameter_source(option.name) is not ParameterSource.COMMANDLINE:
        return None
    return max(option.opts, key=len)


def _pump_param_flag(ctx: click.Context, parameter: str) -> str | None:
    """``--pump-param h1`` for a pumping strategy's parameter given as ``h1=VALUE``."""
    given = ctx.params.get("pump_params") or ()
    if any(str(item).partition("=")[0].strip() == parameter for item in given):
        return f"--pump-param {parameter}"
    return None


def flags_of(ctx: click.Context, parameters: tuple[str, ...]) -> dict[str, str]:
    """The flags of the parameters a message mentions (``"v0"`` -> ``--v0``), given or
    not: a message that says what to give names what to type."""
    options = {name: _option_of(ctx, name) for name in parameters}
    return {name: max(option.opts, key=len) for name, option in options.items()
            if option is not None}


class HalfpipeCommand(GroupedCommand):
    """A verb whose errors name the flag of the parameter at fault (library code names
    the parameter, :attr:`~halfpipe_cli.errors.HalfpipeError.parameter`)."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except HalfpipeError as exc:
            flag = flag_for(ctx, exc.parameter) if exc.parameter else None
            if flag is not None or exc.mentions:
                exc.message = exc.renamed(flag, flags_of(ctx, exc.mentions))
            raise


class Verbs(HalfpipeGroup):
    command_class = HalfpipeCommand


def usage_message(exc: click.UsageError) -> str:
    """A click usage error in halfpipe's words: ``FLAG: what is wrong`` for a bad value."""
    if isinstance(exc, click.BadParameter) and not isinstance(exc, click.MissingParameter) \
            and exc.param is not None:
        names = getattr(exc.param, "opts", None) or [exc.param.name or "value"]
        return f"{max(names, key=len)}: {exc.message}"
    text = exc.format_message()
    return text[:1].lower() + text[1:] if text[1:2].islower() else text


@click.group(cls=Verbs, context_settings={"max_content_width": 100,
                                         "help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
@click.version_option(__version__, prog_name="halfpipe")
def cli(debug: bool) -> None:
    """Model a snowboarder riding a halfpipe, and design better halfpipes.

    SymPy derives the paper's torque functional, its Taylor expansion, the
    Euler-Lagrange equations and the forward equations; they are emitted as C and
    compiled with cffi.
    """
    # main() has already seen a --debug given after the verb; keep it.
    _state["debug"] = _state["debug"] or debug


@cli.command(default_preset="paper")
@click.option("--preset", help="Preset to take parameters from (default: paper).")
@click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False),
              help="Scenario TOML file to take parameters from.")
@click.option("--mass", type=scenario_number("rider", "mass"), help="Rider mass m (kg).")
@click.option("--g", "g", type=scenario_number("model", "g"),
              help="Gravitational acceleration (m/s^2).")
@click.option("--origin", metavar="X,Y",
              help="Torque origin O (m; default: the transition circle's centre).")
@click.option("--h", "h", metavar="EXPR",
              help="CoM height h as an expression in the feet height y (m), "
                   "e.g. '1 + atan(5*(y - 5))/pi'.")
@click.option("--expand-at", metavar="X1,...,X6",
              help="Taylor expansion point (alpha_x, alpha_y, alpha_x', alpha_y', "
                   "alpha_x'', alpha_y'') in SI units (default: the ride on the "
                   "preset's quarter pipe).")
@click.option("--out", type=click.Path(file_okay=False),
              help="Directory for the emitted C (default: generated/).")
@click.option("--json", "json_target", metavar="FILE|-", help="Write the result as JSON.")
@click.option("--force", is_flag=True, help="Re-derive even if the inputs did not change.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def derive(preset, scenario_file, mass, g, origin, h, expand_at, out, json_target, force,
           quiet) -> None:
    """Derive the model, emit and compile its C, and print the torque's Taylor polynomial."""
    from pathlib import Path

    from codegen import GENERATED_FILES
    from halfpipe_cli.design.derivation import derive as run
    from halfpipe_cli.native.build import generated_dir

    emitted = Path(out) if out is not None else generated_dir()
    check_outputs({"--scenario": scenario_file,
                   **{f"--out ({name})": emitted / name for name in GENERATED_FILES}},
                  {"json": ("--json", json_target)})
    result = run(preset=preset, scenario=scenario_file, mass=mass, g=g, origin=origin, h=h,
                 expand_at=expand_at, out=out, force=force)
    if json_target:
        emit_json(json_target, result.to_dict())
    if not quiet and json_target != "-":
        gen = result.generation
        state = (f"re-derived in {gen.seconds:.1f} s ({len(gen.changed)} files changed)"
                 if gen.rederived else "up to date")
        click.echo(f"generated C in {gen.directory}: {state}; native module ready")
        click.echo(result.table())


@cli.command()
@SOURCE_OPTIONS
@click.option("--ramp", type=click.Choice(["quarter-pipe", "superpipe", "curve", "csv"]),
              help="Ramp kind.")
@click.option("--radius", type=scenario_number("ramp", "radius"), help="Transition radius (m).")
@click.option("--flat", type=scenario_number("ramp", "flat"),
              help="Flat before the transition (m).")
@click.option("--vert", type=scenario_number("ramp", "vert"),
              help="Vertical extension above the transition (m).")
@click.option("--blend", type=scenario_number("ramp", "blend"),
              help="Smooth each curvature jump over this length (m; default 0: stop and "
                   "restart at the junctions).")
@click.option("--x", "x_formula", metavar="EXPR", help="Curve ramp: x(u) (m).")
@click.option("--y", "y_formula", metavar="EXPR", help="Curve ramp: y(u) (m).")
@click.option("--u-range", metavar="A,B", help="Curve ramp: the interval of u.")
@click.option("--path", "csv_path", metavar="FILE",
              help="CSV ramp: surveyed points, a header naming x and y (any order).")
@click.option("--smoothing", type=scenario_number("ramp", "smoothing"),
              help="CSV ramp: spline smoothing s (m^2; 0 interpolates).")
@click.option("--units", type=click.Choice(["m", "cm", "mm"]),
              help="CSV ramp: the unit of x and y (default m, or the one the header names, "
                   "e.g. x_mm,y_mm).")
@click.option("--ramp-name", metavar="NAME",
              help="CSV ramp: ride the rows whose 'ramp' column is NAME (a file of several "
                   "ramps, e.g. optimise --csv's: baseline, direct).")
@RIDER_OPTIONS
@SNOW_OPTIONS
@click.option("--h", "h", metavar="EXPR",
              help="CoM height h(y, s) (m): y feet height, s arc length, e.g. "
                   "'0.8 + 0.2*tanh(y - 1)'.")
@PUMP_OPTIONS
@click.option("--model", type=click.Choice(["exact", "paper", "both"]),
              help="Force model (default exact).")
@click.option("--origin", metavar="X,Y",
              help="Paper model: torque origin O (m; default: the transition circle's "
                   "centre).")
@click.option("--curvature", type=click.Choice(["approx", "exact"]),
              help="Paper model: CoM curvature, its eq. 2 (approx, default) or exact.")
@click.option("--gravity", type=click.Choice(["full", "tangential"]),
              help="Paper model: gravity torque as printed (full, default) or only "
                   "along the path.")
@click.option("--contact", type=click.Choice(["unilateral", "bilateral"]),
              help="unilateral (default): lambda < 0 ends the ride; bilateral: the ramp "
                   "may pull.")
@SOLVER_OPTIONS
@click.option("--h-range", metavar="MIN,MAX",
              help="Warn where h leaves this range (m; default 0.3,1.3: a human rider).")
@click.option("--max-load-warning", type=scenario_number("rider", "max_load_warning"),
              metavar="G", help="Warn where the normal load passes this (g; default 8).")
@click.option("--json", "json_target", metavar="FILE|-", help="Write the result as JSON.")
@click.option("--csv", "csv_target", metavar="FILE|-", help="Write the trajectory as CSV.")
@click.option("--plot", "plot_target", metavar="FILE",
              help="Write a figure (.png, .svg or .pdf).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors and warnings.")
def simulate(preset, scenario_file, ramp, radius, flat, vert, blend, x_formula, y_formula,
             u_range, csv_path, smoothing, units, ramp_name, v0, mass, g, friction, drag_area,
             air_density, incline, axial_speed, h, pump, pump_params,
             model, origin, curvature, gravity, contact, integrator, method, rtol, atol, max_step,
             t_max, h_range, max_load_warning, json_target, csv_target, plot_target,
             quiet) -> None:
    """Ride a ramp: the exit speed and air height, under the exact or the paper's model."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.forward.simulation import simulate as run
    from halfpipe_cli.report.plots import plot_format, plot_simulation

    # [outputs] of the scenario, unless a flag says otherwise.
    base = resolve(preset, scenario_file)
    targets = output_targets(base, json=json_target, csv=csv_target, plot=plot_target)
    (_, json_target), (_, csv_target), (_, plot_target) = targets.values()
    check_outputs({"--scenario": scenario_file,
                   **scenario_input(base, "--path", csv_path, "ramp", "path")}, targets)
    if plot_target is not None:
        plot_format(plot_target, targets["plot"][0])
    result = run(preset=preset, scenario=scenario_file, ramp=ramp, radius=radius, flat=flat,
                 vert=vert, blend=blend, x=x_formula, y=y_formula, u_range=u_range,
                 path=csv_path, smoothing=smoothing, units=units, ramp_name=ramp_name,
                 v0=v0, mass=mass, g=g, h=h, pump=pump,
                 pump_params=list(pump_params) or None, model=model, origin=origin,
                 curvature=curvature, gravity=gravity, contact=contact,
                 integrator=integrator, method=method, rtol=rtol, atol=atol,
                 max_step=max_step, t_max=t_max, h_range=h_range,
                 max_load_warning=max_load_warning, friction=friction, drag_area=drag_area,
                 air_density=air_density, incline=incline, axial_speed=axial_speed)
    report(result, quiet, write_outputs(result, json_target, csv_target, plot_target,
                                        plot_simulation))


@cli.command(name="run", default_preset="superpipe-run")
@click.option("--preset", help="Preset to start from (default: superpipe-run).")
@click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False),
              help="Scenario TOML file to start from.")
@click.option("--ramp", type=click.Choice(["quarter-pipe", "superpipe"]),
              help="The walls' cross-section (both walls mirrored).")
@click.option("--radius", type=scenario_number("ramp", "radius"), help="Transition radius (m).")
@click.option("--vert", type=scenario_number("ramp", "vert"),
              help="Vertical extension above the transition (m).")
@click.option("--blend", type=scenario_number("ramp", "blend"),
              help="Smooth each curvature jump over this length (m).")
@click.option("--flat-width", type=scenario_number("run", "flat_width"),
              help="The whole flat between the two transitions (m; default twice the "
                   "scenario's [ramp].flat).")
@RIDER_OPTIONS
@SNOW_OPTIONS
@click.option("--h", "h", metavar="EXPR",
              help="CoM height h(y, s) on each climb (m); the descent crouches at its "
                   "flat value.")
@PUMP_OPTIONS
@click.option("--length", type=scenario_number("run", "length"),
              help="The run ends this far along the pipe's axis (m; default 150).")
@click.option("--hits", metavar="N", help="Stop after N hits (a whole number, 1-1000).")
@click.option("--line", type=click.Choice(["free", "carve"]),
              help="free: normal force and friction only; carve: the board holds the feet's "
                   "velocity at --line-angle to the axis (default: the scenario's, else "
                   "free).")
@click.option("--line-angle", type=scenario_number("run", "line_angle"),
              help="The carved line's angle to the pipe's axis (degrees, 0 < A <= 90; "
                   "default the start's heading).")
@SOLVER_OPTIONS
@click.option("--json", "json_target", metavar="FILE|-", help="Write the result as JSON.")
@click.option("--csv", "csv_target", metavar="FILE|-", help="Write the trajectory as CSV.")
@click.option("--plot", "plot_target", metavar="FILE",
              help="Write a figure (.png, .svg or .pdf).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors and warnings.")
def run_verb(preset, scenario_file, ramp, radius, vert, blend, flat_width, v0, mass, g,
             friction, drag_area, air_density, incline, axial_speed, h, pump, pump_params,
             length, hits, line, line_angle, integrator, method, rtol, atol, max_step, t_max,
             json_target, csv_target, plot_target, quiet) -> None:
    """A whole run down the pipe: hit after hit, wall to wall, with each hit's air."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.forward.runs import parse_hits, run
    from halfpipe_cli.report.plots import plot_format
    from halfpipe_cli.report.run_plots import plot_run

    base = resolve(preset or (None if scenario_file else "superpipe-run"), scenario_file)
    targets = output_targets(base, json=json_target, csv=csv_target, plot=plot_target)
    (_, json_target), (_, csv_target), (_, plot_target) = targets.values()
    check_outputs({"--scenario": scenario_file}, targets)
    if plot_target is not None:
        plot_format(plot_target, targets["plot"][0])
    result = run(preset=preset or (None if scenario_file else "superpipe-run"),
                 scenario=scenario_file, ramp=ramp, radius=radius, vert=vert, blend=blend,
                 flat_width=flat_width, v0=v0, axial_speed=axial_speed, mass=mass, g=g, h=h,
                 pump=pump, pump_params=list(pump_params) or None, friction=friction,
                 drag_area=drag_area, air_density=air_density, incline=incline,
                 length=length, hits=parse_hits(hits), line=line, line_angle=line_angle,
                 integrator=integrator, method=method, rtol=rtol, atol=atol,
                 max_step=max_step, t_max=t_max)
    report(result, quiet, write_outputs(result, json_target, csv_target, plot_target,
                                        plot_run))


@cli.command()
@click.option("--preset", help="Preset to start from (default: default).")
@click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False),
              help="Scenario TOML file to start from (its [sweep] section may give the grid).")
@click.option("--grid", "grid_axes", multiple=True, metavar="NAME=START:STOP:COUNT",
              help="A grid axis: COUNT values from START to STOP, or NAME=V1,V2,...; "
                   "repeatable (all combinations, the first slowest). NAME: radius, flat, "
                   "vert, blend, v0, mass, g, friction, drag_area, air_density, incline, "
                   "axial_speed, or a pumping parameter (h1, h2, ...).")
@click.option("--rides", "rides_file", metavar="FILE",
              help="A list of rides: CSV with a header of parameter names, or TOML with "
                   "[[ride]] tables.")
@click.option("--model", type=click.Choice(["exact", "paper"]),
              help="Force model (default: the scenario's, else exact).")
@click.option("--contact", type=click.Choice(["unilateral", "bilateral"]),
              help="unilateral (default): lambda < 0 ends the ride; bilateral: the ramp "
                   "may pull.")
@click.option("--rtol", type=scenario_number("solver", "rtol"),
              help="Relative tolerance (default 1e-10).")
@click.option("--atol", type=scenario_number("solver", "atol"),
              help="Absolute tolerance (default 1e-12).")
@click.option("--t-max", type=scenario_number("solver", "t_max"),
              help="Time limit per ride (s; default 60).")
@click.option("--workers", type=int,
              help="Processes (default: the scenario's [sweep].workers, else all cores).")
@click.option("--ride-method", type=click.Choice(["auto", "quadrature", "time"]),
              help="auto (default): ride by quadrature along the ramp every ride that "
                   "qualifies (exact model, no incline, no speed along the pipe), the others "
                   "in time; quadrature: insist; time: the native DOP853 for every ride.")
@PUMP_OPTIONS
@SNOW_OPTIONS
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on a Dask cluster (e.g. tcp://host:8786; needs the dask extra).")
@click.option("--csv", "csv_target", metavar="FILE|-",
              help="Write the table as CSV (default: to stdout).")
@click.option("--json", "json_target", metavar="FILE|-", help="Write the table as JSON.")
@click.option("--quiet", is_flag=True, help="No progress bar and no summary.")
def sweep(preset, scenario_file, grid_axes, rides_file, model, contact, rtol, atol, t_max,
          workers, ride_method, pump, pump_params, friction, drag_area, air_density, incline,
          axial_speed, scheduler, csv_target, json_target, quiet) -> None:
    """Ride many scenarios: a grid or a list in, one row per ride out (CSV/JSON)."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.forward.sweep import sweep as run

    base = resolve(preset, scenario_file)
    targets = output_targets(base, csv=csv_target, json=json_target)
    if targets["csv"][1] is None and targets["json"][1] is None:
        targets["csv"] = ("--csv", "-")  # the default: the table to stdout
    (_, csv_target), (_, json_target) = targets.values()
    check_outputs({"--scenario": scenario_file,
                   **scenario_input(base, "--rides", rides_file, "sweep", "rides")}, targets)
    state: dict[str, Any] = {}

    def progress(count: int, total: int) -> None:
        if not sys.stderr.isatty():
            return  # off a terminal click prints only the label, with no newline
        if "bar" not in state:
            state["bar"] = click.progressbar(length=total, label="riding", file=sys.stderr)
            state["bar"].__enter__()
        state["bar"].update(count)

    try:
        result = run(preset=preset, scenario=scenario_file,
                     grid_axes=list(grid_axes) or None, rides=rides_file, model=model,
                     contact=contact, rtol=rtol, atol=atol, t_max=t_max, pump=pump,
                     pump_params=list(pump_params) or None, workers=workers,
                     friction=friction, drag_area=drag_area, air_density=air_density,
                     incline=incline, axial_speed=axial_speed, ride_method=ride_method,
                     scheduler=scheduler, progress=None if quiet else progress)
    finally:
        if "bar" in state:
            state["bar"].__exit__(None, None, None)
    if write_outputs(result, json_target, csv_target) and not quiet:
        click.echo(result.table())


@cli.command()
@click.option("--method", type=click.Choice(["direct", "euler-lagrange", "both"]),
              help="direct (default): the exact model's air height, maximised over the "
                   "ramp's curvature; euler-lagrange: the paper's variational problem; both.")
@SOURCE_OPTIONS
@click.option("--height", type=scenario_number("variational", "height"),
              help="Lip height H of the feet path (m; default: the scenario's quarter pipe).")
@RIDER_OPTIONS
@_options(*CROSS_SECTION_SNOW_OPTIONS)
@click.option("--h", "h", metavar="EXPR",
              help="CoM height h(y, s) (m): y feet height, s arc length (s: direct only).")
@PUMP_OPTIONS
@click.option("--origin", metavar="X,Y",
              help="Torque origin O of the paper model (m; default: the baseline circle's "
                   "centre).")
@click.option("--integrand", type=click.Choice(["taylor", "full"]),
              help="Euler-Lagrange: the paper's Taylor polynomial (default) or the full "
                   "torque functional.")
@click.option("--end-time", type=scenario_number("variational", "end_time"),
              help="Euler-Lagrange: fixed end time t_alpha (s).")
@click.option("--free-end-time", is_flag=True,
              help="Euler-Lagrange: t_alpha unknown (transversality condition).")
@click.option("--expand-at", metavar="X1,...,X6",
              help="Euler-Lagrange: Taylor expansion point (SI units).")
@click.option("--max-load", type=scenario_number("variational", "max_load"),
              help="Normal-load limit (g; default 5).")
@click.option("--width", type=scenario_number("ramp", "width"),
              help="Direct: largest horizontal extent of the ramp (m).")
@click.option("--radius-margin", type=scenario_number("variational", "radius_margin"),
              help="Direct: keep kappa*h <= 1 - margin (default 0.2).")
@click.option("--seed", type=int, help="Direct: seed of the random starts (default 0).")
@click.option("--starts", type=int, help="Direct: number of starts (default 6).")
@click.option("--max-iterations", type=int, help="Direct: SLSQP iterations per start "
                                                 "(default 200).")
@click.option("--basis", type=int, help="Direct: curvature coefficients (default 13).")
@click.option("--refine", type=int,
              help="Direct: refinements of the basis: a break where the curvature jumps, "
                   "then the intervals doubled (default 2; stops when the air height "
                   "changes by < 0.1 mm).")
@click.option("--optimise-pumping", is_flag=True,
              help="Direct: optimise h(s) too, within --h-min/--h-max and --rate-limit.")
@click.option("--h-min", type=scenario_number("pumping", "h_min"),
              help="Direct, optimised pumping: lowest h (m; default: the given law's "
                   "lowest over 0 <= y <= H).")
@click.option("--h-max", type=scenario_number("pumping", "h_max"),
              help="Direct, optimised pumping: highest h (m; default: the given law's "
                   "highest over 0 <= y <= H).")
@click.option("--rate-limit", type=scenario_number("pumping", "rate_limit"),
              help="Direct, optimised pumping: largest |dh/ds| (default 0.25).")
@click.option("--pump-degree", type=int,
              help="Direct, optimised pumping: degree of the polynomial h(s) (default 8).")
@click.option("--tradeoff", metavar="NAME=LO:HI:N",
              help="Direct: the Pareto front of air height against a requirement, N "
                   "values from LO to HI, warm-started along the front: max-load=4:7:7 "
                   "(g), width=3.5:5.5:5 (x(lip) - x(start), m) or snow-volume=2.6:3.6:5 "
                   "(the cross-section area under the ramp, m^3 per m of pipe); "
                   "--json/--csv give the front, --plot the front and its ramps.")
@click.option("--json", "json_target", metavar="FILE|-", help="Write the result as JSON.")
@click.option("--csv", "csv_target", metavar="FILE|-",
              help="Write the ramps' points as CSV (a 'ramp' column names each ramp; "
                   "simulate --ramp-name picks one).")
@click.option("--ramp-csv", "ramp_csv_target", metavar="FILE|-",
              help="Write the designed ramp as a survey (x_m, y_m) that simulate --ramp csv "
                   "--path FILE rides.")
@click.option("--spacing", type=FiniteNumber(Field("positive", "m")), default=RAMP_CSV_SPACING,
              show_default=True, help="--ramp-csv: largest distance between its points, "
                                      "along the ramp (m).")
@click.option("--plot", "plot_target", metavar="FILE",
              help="Write a figure (.png, .svg or .pdf).")
@click.option("--quiet", is_flag=True,
              help="No progress bar and no summary (warnings still go to stderr).")
def optimise(method, preset, scenario_file, height, v0, mass, g, friction, drag_area,
             air_density, incline, h, pump, pump_params, origin,
             integrand, end_time, free_end_time, expand_at, max_load, width, radius_margin,
             seed, starts, max_iterations, basis, refine, optimise_pumping, h_min, h_max,
             rate_limit, pump_degree, tradeoff, json_target, csv_target, ramp_csv_target,
             spacing, plot_target,
             quiet) -> None:
    """Design a ramp for the most air, and ride every design again under exact physics."""
    from halfpipe_cli.config.scenario import resolve
    from halfpipe_cli.design.optimisation import optimise as run
    from halfpipe_cli.report.optimise_plots import plot_optimisation
    from halfpipe_cli.report.plots import plot_format

    targets = output_targets(resolve(preset, scenario_file), json=json_target, csv=csv_target,
                             plot=plot_target)
    (_, json_target), (_, csv_target), (_, plot_target) = targets.values()
    check_outputs({"--scenario": scenario_file},
                  {**targets, "ramp_csv": ("--ramp-csv", ramp_csv_target)})
    if plot_target is not None:
        plot_format(plot_target, targets["plot"][0])
    progress = None if quiet else _ProgressLine()
    if tradeoff is not None:
        from halfpipe_cli.design.tradeoff import parse_tradeoff, plot_tradeoff
        from halfpipe_cli.design.tradeoff import tradeoff as front

        parse_tradeoff(tradeoff)
        if ramp_csv_target:
            from halfpipe_cli.errors import InputError

            raise InputError("--ramp-csv: not with --tradeoff (the front has many ramps; "
                             "--csv gives the front)")
        try:
            result = front(tradeoff, method=method, preset=preset, scenario=scenario_file,
                           height=height, v0=v0, mass=mass, g=g, h=h, pump=pump,
                           pump_params=list(pump_params) or None, origin=origin,
                           max_load=max_load, width=width, radius_margin=radius_margin,
                           seed=seed, starts=starts, max_iterations=max_iterations,
                           basis=basis, refine=refine, friction=friction,
                           drag_area=drag_area, air_density=air_density, incline=incline,
                           progress=progress)
        finally:
            if progress is not None:
                progress.close()
        report(result, quiet, write_outputs(result, json_target, csv_target, plot_target,
                                            plot_tradeoff))
        return
    try:
        result = run(method=method, preset=preset, scenario=scenario_file, height=height,
                     v0=v0, mass=mass, g=g, h=h, pump=pump,
                     pump_params=list(pump_params) or None, origin=origin,
                     integrand=integrand, end_time=end_time,
                     free_end_time=free_end_time or None, expand_at=expand_at,
                     max_load=max_load, width=width, radius_margin=radius_margin, seed=seed,
                     starts=starts, max_iterations=max_iterations, basis=basis, refine=refine,
                     optimise_pumping=optimise_pumping or None, h_min=h_min, h_max=h_max,
                     rate_limit=rate_limit, pump_degree=pump_degree, friction=friction,
                     drag_area=drag_area, air_density=air_density, incline=incline,
                     progress=progress)
    finally:
        if progress is not None:
            progress.close()
    if ramp_csv_target:
        result.design()  # a result without a designed ramp writes none of its outputs
    free = write_outputs(result, json_target, csv_target, plot_target,
                         plot_optimisation)
    if ramp_csv_target:
        result.write_ramp_csv(ramp_csv_target, spacing)
    report(result, quiet, free and ramp_csv_target != "-")


class _ProgressLine:
    """The direct optimiser's progress on stderr: a bar over the starts, with the current
    iteration, air height and constraint violation (one line per start off a terminal)."""

    def __init__(self) -> None:
        self.bar = None
        self.last = None
        self.tty = sys.stderr.isatty()

    def __call__(self, p) -> None:
        text = (f"start {p.start + 1}/{p.starts}  iteration {p.iteration:>3}  air "
                f"{p.air_height:8.5f} m  violation {p.violation:8.2e}")
        if self.bar is None:
            self.bar = click.progressbar(length=p.starts, label="optimising", file=sys.stderr,
                                         show_eta=False, item_show_func=lambda t: t)
            self.bar.__enter__()
        if self.last is not None and p.start != self.last.start:
            if not self.tty:
                click.echo(f"optimising: {self._line(self.last)}", err=True)
            self.bar.update(p.start - self.last.start, current_item=text)
        elif self.tty:
            # click renders only on whole steps; show the iteration as it goes.
            self.bar.current_item = text
            self.bar.render_progress()
        self.last = p

    @staticmethod
    def _line(p) -> str:
        return (f"start {p.start + 1}/{p.starts}: SLSQP stopped after {p.iteration} "
                f"iterations at air {p.air_height:.6g} m, violation {p.violation:.2e} "
                "(before the compiled-ride check and any polishing)")

    def close(self) -> None:
        if self.bar is not None:
            if not self.tty and self.last is not None:
                click.echo(f"optimising: {self._line(self.last)}", err=True)
            self.bar.update(self.bar.length - self.bar.pos)
            self.bar.__exit__(None, None, None)


def _run(entry: Callable[[], Any]) -> int:
    warnings.showwarning = _show_warning
    try:
        entry()
    except HalfpipeError as exc:
        if _state["debug"]:
            traceback.print_exc()  # and the same exit code as without --debug
        click.echo(f"halfpipe: error: {exc.message}", err=True)
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort as exc:
        if isinstance(exc.__cause__, KeyboardInterrupt):  # click turns Ctrl-C into Abort
            click.echo("halfpipe: interrupted", err=True)
            return 130
        click.echo("halfpipe: aborted", err=True)
        return 1
    except click.UsageError as exc:
        hint = (f"\n(try '{exc.ctx.command_path} --help')" if exc.ctx is not None else "")
        click.echo(f"halfpipe: error: {usage_message(exc)}{hint}", err=True)
        return exc.exit_code
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("halfpipe: interrupted", err=True)
        return 130
    except Exception as exc:  # noqa: BLE001 - last resort: no traceback unless --debug
        if _state["debug"]:
            raise
        click.echo(f"halfpipe: internal error: {type(exc).__name__}: {exc} "
                   "(run `halfpipe --debug ...` for the traceback)", err=True)
        return 1
    return 0


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    _state["debug"] = "--debug" in (argv if argv is not None else sys.argv[1:])
    code = _run(lambda: cli.main(args=argv, prog_name="halfpipe", standalone_mode=False))
    sys.stdout.flush()
    if code == 130:
        _leave_at_once()
    sys.exit(code)


def _leave_at_once() -> None:
    """Exit 130 now, after Ctrl-C. Every output has been removed or put in place by then;
    an ordinary exit would join a process pool's manager thread, which hangs for good
    when a worker was ended in the middle of sending a result."""
    native = sys.modules.get("halfpipe_cli.native.build")
    if native is not None:
        native.remove_private_caches()
    sys.stderr.flush()
    os._exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()

"""The ``halfpipe`` command line: thin click wrappers over the Python API.

Exit codes: 0 success; 1 a solver or physics outcome that is not a result (or a native
build failure); 2 a usage or input error. User errors never print a traceback;
``halfpipe --debug VERB …`` shows them.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from typing import Any

import click

from halfpipe_cli import __version__
from halfpipe_cli.errors import HalfpipeError

_state = {"debug": False}


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    click.echo(f"halfpipe: warning: {message}", err=True)


def emit_json(target: str, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``target`` (``-`` for stdout), atomically for files."""
    from halfpipe_cli.io import write_json

    write_json(target, payload)


def check_outputs(**targets: str | None) -> None:
    """Fail early (exit 2) if an output target cannot be written."""
    from halfpipe_cli.io import check_writable

    for option, path in targets.items():
        if path is not None:
            check_writable(path, "--" + option.replace("_", "-"))


@click.group(context_settings={"max_content_width": 100})
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
@click.version_option(__version__, prog_name="halfpipe")
def cli(debug: bool) -> None:
    """Model a snowboarder riding a halfpipe, and design better halfpipes.

    SymPy derives the paper's torque functional, its Taylor expansion, the
    Euler-Lagrange equations and the forward equations; they are emitted as C and
    compiled with cffi.
    """
    _state["debug"] = debug


@cli.command()
@click.option("--preset", help="Preset to take parameters from (default: paper).")
@click.option("--scenario", "scenario_file", type=click.Path(dir_okay=False),
              help="Scenario TOML file to take parameters from.")
@click.option("--mass", type=float, help="Rider mass m (kg).")
@click.option("--g", "g", type=float, help="Gravitational acceleration (m/s^2).")
@click.option("--origin", metavar="X,Y", help="Torque origin O (m).")
@click.option("--h", "h", metavar="EXPR",
              help="CoM height h as an expression in the feet height y (m), "
                   "e.g. '1 + atan(5*(y - 5))/pi'.")
@click.option("--expand-at", metavar="X1,...,X6",
              help="Taylor expansion point (alpha_x, alpha_y, alpha_x', alpha_y', "
                   "alpha_x'', alpha_y'') in SI units.")
@click.option("--out", type=click.Path(file_okay=False),
              help="Directory for the emitted C (default: generated/).")
@click.option("--json", "json_target", metavar="FILE|-", help="Write the result as JSON.")
@click.option("--force", is_flag=True, help="Re-derive even if the inputs did not change.")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def derive(preset, scenario_file, mass, g, origin, h, expand_at, out, json_target, force,
           quiet) -> None:
    """Derive the model, emit and compile its C, and print the torque's Taylor polynomial."""
    from halfpipe_cli.derivation import derive as run

    check_outputs(json=json_target if json_target != "-" else None)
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


def _run(entry: Callable[[], Any]) -> int:
    warnings.showwarning = _show_warning
    try:
        entry()
    except HalfpipeError as exc:
        if _state["debug"]:
            raise
        click.echo(f"halfpipe: error: {exc.message}", err=True)
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("halfpipe: aborted", err=True)
        return 1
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
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()

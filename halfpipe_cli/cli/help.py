"""How ``halfpipe --help`` and each verb's help are laid out.

click lists a command's options in one block; a verb of thirty options reads better in
groups (where the scenario comes from, the ramp, the rider, pumping, the model, the
solver, the outputs). Each option carries its group in an attribute ``group``, set from
:data:`GROUPS` by the option's name when the command is built (a verb may place an option
elsewhere: :data:`VERB_GROUPS`); options of no group are listed last, under "Other".

A numeric option backed by a scenario key shows, when its help does not state a default,
the value the verb's default preset gives it (``[default: 3.5, from the default preset]``).
Every command also takes ``-h`` and ``--debug`` after the verb.
"""

from __future__ import annotations

from typing import Any

import click

#: Group titles, in the order the help lists them.
ORDER = ("scenario", "sweep", "ramp", "rider", "pumping", "model", "snow", "design",
         "solver", "output", "other")
TITLES = {"scenario": "Scenario", "ramp": "Ramp", "rider": "Rider and gravity",
          "pumping": "Pumping (CoM height h)", "model": "Model", "design": "Design",
          "solver": "Solver", "sweep": "Sweep", "output": "Output",
          "snow": "Real snow (physics.md 5; the exact model)",
          "other": "Other"}

#: group of each option, by its parameter name (shared by the verbs).
GROUPS = {
    **dict.fromkeys(("preset", "scenario_file"), "scenario"),
    **dict.fromkeys(("ramp", "radius", "flat", "vert", "blend", "x_formula", "y_formula",
                     "u_range", "csv_path", "smoothing", "units", "ramp_name", "width"),
                    "ramp"),
    **dict.fromkeys(("v0", "mass", "g", "h_range", "max_load_warning"), "rider"),
    **dict.fromkeys(("h", "pump", "pump_params", "optimise_pumping", "h_min", "h_max",
                     "rate_limit", "pump_degree"), "pumping"),
    **dict.fromkeys(("model", "origin", "curvature", "gravity", "contact", "expand_at"),
                    "model"),
    **dict.fromkeys(("integrator", "method", "rtol", "atol", "max_step", "t_max",
                     "workers", "scheduler", "ride_method"), "solver"),
    **dict.fromkeys(("grid_axes", "rides_file", "whole_runs"), "sweep"),
    **dict.fromkeys(("friction", "drag_area", "air_density", "incline", "axial_speed"),
                    "snow"),
    **dict.fromkeys(("json_target", "csv_target", "ramp_csv_target", "spacing", "plot_target",
                     "out", "force", "quiet"),
                    "output"),
}

#: {verb: {option: group}} where a verb's option belongs elsewhere than :data:`GROUPS`.
VERB_GROUPS = {
    "run": {**dict.fromkeys(("flat_width",), "ramp"), "start": "rider",
            **dict.fromkeys(("length", "hits", "line", "line_angle", "speed_check"),
                            "model")},
    "optimise": {**dict.fromkeys(("method", "height", "integrand", "end_time",
                                  "free_end_time", "expand_at", "max_load", "width",
                                  "radius_margin", "seed", "starts", "max_iterations",
                                  "basis", "refine", "tradeoff"), "design")},
}

#: Options whose default is a scenario key that is not numeric: (section, key).
SCENARIO_KEYS = {"ramp": ("ramp", "kind"), "h": ("pumping", "h"),
                 "pump": ("pumping", "strategy"),
                 "model": ("model", "name"), "curvature": ("model", "curvature"),
                 "gravity": ("model", "gravity"), "contact": ("model", "contact")}


#: The widest option names beside which the help starts (longer ones get their own line).
_NAME_WIDTH = 30


class GroupedCommand(click.Command):
    """A verb whose help lists its options by group, with the default preset's values.

    ``default_preset``: the preset the verb uses without ``--preset``/``--scenario``.
    """

    def __init__(self, *args: Any, default_preset: str = "default", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.default_preset = default_preset
        # Accepted after the verb too; halfpipe_cli.cli.commands.main reads it from the arguments.
        self.params.append(click.Option(
            ["--debug"], is_flag=True, expose_value=False,
            help="Show tracebacks for errors (as `halfpipe --debug VERB`)."))
        overrides = VERB_GROUPS.get(self.name or "", {})
        for param in self.params:
            if getattr(param, "group", None) is None:
                param.group = overrides.get(param.name, GROUPS.get(param.name, "other"))

    def format_options(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        defaults = self._preset_defaults()
        records: dict[str, list[tuple[str, str]]] = {}
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            names, text = record
            shown = defaults.get(param.name or "")
            if shown is not None and "default" not in text.lower():
                text = f"{text}  [default: {shown}, from the {self.default_preset} preset]"
            records.setdefault(getattr(param, "group", "other"), []).append((names, text))
        # One width for the names of every group, so that the help texts line up.
        width = min(max((len(n) for rows in records.values() for n, _ in rows), default=0),
                    _NAME_WIDTH)
        for group in ORDER:
            if group in records:
                with formatter.section(f"{TITLES[group]} options"):
                    formatter.write_dl([(n.ljust(width), t) for n, t in records[group]],
                                       col_max=_NAME_WIDTH)

    def _preset_defaults(self) -> dict[str, str]:
        """{option: its value in the default preset} for the options tied to a key."""
        from halfpipe_cli.config.scenario import load_preset

        scenario = load_preset(self.default_preset)
        out = {}
        for param in self.params:
            key = getattr(param.type, "scenario_key", None) or SCENARIO_KEYS.get(param.name)
            if key is None:
                continue
            value = scenario.get(*key)
            if value is not None:
                out[param.name] = f"{value:g}" if isinstance(value, float) else str(value)
        return out


class HalfpipeGroup(click.Group):
    """The ``halfpipe`` group: verbs are :class:`GroupedCommand`; the list of verbs gives
    each one's whole first sentence, wrapped (click cuts it at 45 characters)."""

    command_class = GroupedCommand

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = []
        for name in self.list_commands(ctx):
            command = self.get_command(ctx, name)
            if command is None or command.hidden:
                continue
            first = (command.help or "").strip().split("\n\n")[0]
            rows.append((name, " ".join(first.split())))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

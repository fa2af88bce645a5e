"""Configuration: the scenario schema and presets (`scenario`, `presets/`), the one
resolver that turns a preset, a scenario file and overrides into a validated ride
specification (`resolve`), and the AST whitelist for user formulas (`expr`)."""

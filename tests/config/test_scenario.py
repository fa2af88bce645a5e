"""Scenario files: one schema, validated key by key, presets shipped with the package."""

from __future__ import annotations

import pytest

from halfpipe_cli.config.scenario import load_file, load_preset, preset_names, resolve
from halfpipe_cli.errors import InputError


def write(tmp_path, text: str | bytes):
    path = tmp_path / "scenario.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def test_presets_load_and_validate():
    assert {"default", "paper"} <= set(preset_names())
    for name in preset_names():
        scenario = load_preset(name)
        assert scenario.get("rider", "mass") > 0
    assert resolve().source == "preset 'default'"
    paper = load_preset("paper")
    assert paper.get("pumping", "strategy") == "paper"
    assert paper.get("model", "origin") == (0.0, 6.7)


def test_a_valid_file_is_normalised(tmp_path):
    scenario = load_file(write(tmp_path, """
[ramp]
kind = "quarter-pipe"
radius = 4
[rider]
v0 = 10
[model]
origin = [0, 4]
"""))
    assert scenario.get("ramp", "radius") == 4.0
    assert isinstance(scenario.get("ramp", "radius"), float)
    assert scenario.get("model", "origin") == (0.0, 4.0)


def test_overrides_replace_file_values(tmp_path):
    scenario = load_file(write(tmp_path, "[rider]\nv0 = 10\nmass = 60\n"))
    changed = scenario.with_overrides({"rider": {"v0": 12.0, "mass": None}})
    assert changed.get("rider", "v0") == 12.0
    assert changed.get("rider", "mass") == 60.0
    assert changed.overridden == ("rider.v0",)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[rider]\nmas = 70\n", "unknown key [rider].mas (did you mean 'mass'?)"),
        ("[ridr]\nmass = 70\n", "unknown section [ridr] (did you mean 'rider'?)"),
        ("[rider]\nmass = -70\n", "[rider].mass: expected a finite number > 0"),
        ("[rider]\nmass = 'heavy'\n", "[rider].mass: expected a finite number > 0"),
        ("[rider]\nmass = true\n", "[rider].mass"),
        ("[rider]\nmass = nan\n", "[rider].mass"),
        ("[rider]\nmass = inf\n", "[rider].mass"),
        ("[ramp]\nkind = 'quater-pipe'\n", "did you mean 'quarter-pipe'?"),
        ("[model]\norigin = [1]\n", "[model].origin: expected a pair"),
        ("[model]\norigin = [1, 'a']\n", "[model].origin"),
        ("[solver]\nrtol = 2\n", "[solver].rtol: expected a number strictly between 0 and 1"),
        ("[variational]\nexpand_at = [1, 2]\n", "expected a list of 6"),
        ("[variational]\nseed = 1.5\n", "[variational].seed: expected a whole number"),
        ("[variational]\nfree_end_time = 1\n", "expected true or false"),
        ("rider = 3\n", "[rider] must be a table"),
        ("[rider\nmass = 70\n", "not valid TOML"),
        ("[rider]\nmass = \n", "not valid TOML"),
    ],
)
def test_invalid_files_name_the_key_and_the_expectation(tmp_path, text, needle):
    with pytest.raises(InputError) as error:
        load_file(write(tmp_path, text))
    assert needle in str(error.value)


def test_non_utf8_and_missing_files(tmp_path):
    with pytest.raises(InputError, match="not UTF-8"):
        load_file(write(tmp_path, b"[rider]\nmass = 70 # \xff\xfe\n"))
    with pytest.raises(InputError, match="cannot read scenario file"):
        load_file(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="unknown preset 'paperr'.*did you mean 'paper'"):
        load_preset("paperr")
    with pytest.raises(InputError, match="either preset or scenario"):
        resolve("paper", tmp_path / "x.toml")

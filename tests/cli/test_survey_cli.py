"""Surveys through the CLI: the header names the columns, units, files of several ramps,
the hints for a reversed, swapped or mis-scaled survey, and the round trip of a design
(``optimise --ramp-csv`` -> ``simulate --ramp csv``).

The reference survey is a quarter circle of radius R = 3 m; the same points written in
another column order or unit must give the same ride, to rounding."""

from __future__ import annotations

import json
import math

import pytest

from tests.conftest import run_cli

RADIUS = 3.0
#: Points every 5 degrees on a quarter circle of radius 3 m, in ride order (m).
CIRCLE = [(RADIUS * math.sin(math.radians(a)), RADIUS * (1 - math.cos(math.radians(a))))
          for a in range(0, 91, 5)]
H_CONST = 0.9
RIDE = ("--v0", "9", "--pump", "none", "--pump-param", f"h_const={H_CONST}", "--quiet")


def _write(path, header: str, rows, scale: float = 1.0, order=(0, 1)) -> str:
    lines = [header] + [",".join(f"{row[i] * scale:.12g}" for i in order) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def _ride(path: str, *extra: str, cwd=None) -> dict:
    done = run_cli("simulate", "--ramp", "csv", "--path", path, *RIDE, "--json", "-", *extra,
                   cwd=cwd)
    assert done.returncode == 0, done.stderr.decode()
    return json.loads(done.stdout)


def _error(path: str, *extra: str) -> str:
    done = run_cli("simulate", "--ramp", "csv", "--path", path, *RIDE, *extra)
    err = done.stderr.decode()
    assert done.returncode == 2, (done.stdout, err)
    assert "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The circle survey as x,y in metres, ridden once."""
    path = tmp_path_factory.mktemp("survey") / "xy.csv"
    return _ride(_write(path, "x,y", CIRCLE))


def _same_ride(a: dict, b: dict) -> None:
    assert b["exit"]["speed"] == pytest.approx(a["exit"]["speed"], rel=1e-9)
    assert b["exit"]["air_height"] == pytest.approx(a["exit"]["air_height"], abs=1e-9)


def test_the_reference_survey_rides_to_the_lip(reference):
    # Without pumping, energy: the CoM (h above the feet, along the normal) rises from h
    # to R between the flat start and the vertical lip, so v_lip^2 = v0^2 - 2 g (R - h);
    # the spline through 19 points is a circle to about 1e-3.
    assert reference["reached_lip"]
    expected = math.sqrt(9.0**2 - 2 * 9.81 * (RADIUS - H_CONST))
    assert reference["exit"]["speed"] == pytest.approx(expected, rel=2e-3)


def test_the_header_names_the_columns_in_any_order(tmp_path, reference):
    yx = _write(tmp_path / "yx.csv", "y,x", CIRCLE, order=(1, 0))
    _same_ride(reference, _ride(yx))
    # Other columns are ignored, wherever they are, x_offset too; names are case-blind.
    wide = tmp_path / "wide.csv"
    wide.write_text("point,Y,x_offset,X\n" + "".join(
        f"{i},{y!r},survey,{x!r}\n" for i, (x, y) in enumerate(CIRCLE)))
    _same_ride(reference, _ride(str(wide)))


def test_a_file_without_a_header_is_refused_and_told_how(tmp_path):
    path = tmp_path / "bare.csv"
    path.write_text("".join(f"{x!r},{y!r}\n" for x, y in CIRCLE))
    err = _error(str(path))
    assert "bare.csv: row 1" in err and "not a header" in err and "x and y" in err


def test_a_header_without_x_or_y_names_the_missing_column(tmp_path):
    err = _error(_write(tmp_path / "ab.csv", "x,height", CIRCLE))
    assert "no column y" in err


def test_a_header_only_file_says_so(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("# surveyed on the day\nx,y\n")
    assert "empty.csv: a header (x, y) but no points" in _error(str(path))


@pytest.mark.parametrize("unit, scale", [("mm", 1000.0), ("cm", 100.0), ("m", 1.0)])
def test_units_by_flag_or_header_give_the_same_ride(tmp_path, reference, unit, scale):
    by_flag = _write(tmp_path / "flag.csv", "x,y", CIRCLE, scale)
    _same_ride(reference, _ride(by_flag, "--units", unit))
    by_header = _write(tmp_path / "header.csv", f"x_{unit},y_{unit}", CIRCLE, scale)
    _same_ride(reference, _ride(by_header))
    spelled = _write(tmp_path / "spelled.csv", f"x ({unit}),y ({unit})", CIRCLE, scale)
    _same_ride(reference, _ride(spelled))


def test_units_in_a_scenario_file(tmp_path, reference):
    survey = _write(tmp_path / "mm.csv", "x,y", CIRCLE, 1000.0)
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[ramp]\nkind = "csv"\npath = "{survey}"\nunits = "mm"\n')
    done = run_cli("simulate", "--scenario", str(scenario), *RIDE, "--json", "-")
    assert done.returncode == 0, done.stderr.decode()
    _same_ride(reference, json.loads(done.stdout))


def test_a_flag_that_contradicts_the_header_is_refused(tmp_path):
    path = _write(tmp_path / "mm.csv", "x_mm,y_mm", CIRCLE, 1000.0)
    err = _error(path, "--units", "cm")
    assert "--units cm" in err and "says its points are in mm" in err


def test_a_survey_in_millimetres_read_as_metres_gets_a_hint(tmp_path):
    path = _write(tmp_path / "mm.csv", "x,y", CIRCLE, 1000.0)
    done = run_cli("simulate", "--ramp", "csv", "--path", path, *RIDE)
    assert done.returncode == 0, done.stderr.decode()
    err = done.stderr.decode()
    assert "ramp spans 3000 m" in err and "say so with --units cm or --units mm" in err
    assert "spans" not in run_cli("simulate", "--ramp", "csv", "--path", path, *RIDE,
                                  "--units", "mm").stderr.decode()


def test_reversed_or_swapped_surveys_get_a_hint_about_the_order(tmp_path):
    cases = {"reversed": (list(reversed(CIRCLE)), (0, 1), "reverse their order"),
             "swapped": (CIRCLE, (1, 0), "other way round, say so in its header (y,x)")}
    for name, (rows, order, hint) in cases.items():
        path = _write(tmp_path / f"{name}.csv", "x,y", rows, order=order)
        done = run_cli("simulate", "--ramp", "csv", "--path", path, *RIDE)
        assert done.returncode == 0, done.stderr.decode()
        assert hint in done.stderr.decode(), (name, done.stderr.decode())
    good = _write(tmp_path / "good.csv", "x,y", CIRCLE)
    assert "order" not in run_cli("simulate", "--ramp", "csv", "--path", good,
                                  *RIDE).stderr.decode()


# --- the round trip of a design -----------------------------------------------------------


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    """The default direct design, with its JSON, its --csv and its --ramp-csv."""
    where = tmp_path_factory.mktemp("design")
    done = run_cli("optimise", "--quiet", "--json", str(where / "design.json"),
                   "--csv", str(where / "ramps.csv"), "--ramp-csv", str(where / "ramp.csv"),
                   timeout=900)
    assert done.returncode == 0, done.stderr.decode()
    return where, json.loads((where / "design.json").read_text())


def test_the_ramp_csv_is_a_survey_in_metres_with_a_header(design):
    where, payload = design
    text = (where / "ramp.csv").read_text()
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    assert lines[0] == "x_m,y_m,break"
    comments = [line for line in text.splitlines() if line.startswith("#")]
    assert any("metres" in line for line in comments)
    assert any("v0 = 9 m/s" in line for line in comments)  # the problem it solves
    rows = [line.split(",") for line in lines[1:]]
    points = [(float(x), float(y)) for x, y, _ in rows]
    lip = payload["ramp"]["lip"]
    assert points[0] == (0.0, 0.0)
    assert points[-1] == pytest.approx((lip["x"], lip["y"]), abs=1e-12)
    chords = [math.dist(a, b) for a, b in zip(points, points[1:])]
    assert max(chords) <= 0.05 + 1e-12  # the default spacing, along the arc
    length = payload["ramp"]["s"][-1]
    assert sum(chords) == pytest.approx(length, rel=1e-4)
    # One break, where the design's curvature may jump: at sigma/L = break_at.
    design = payload["direct"]["design"]
    marked = [i for i, (_, _, mark) in enumerate(rows) if mark == "1"]
    assert len(marked) == 1 and all(mark in ("0", "1") for _, _, mark in rows)
    assert sum(chords[:marked[0]]) == pytest.approx(design["break_at"] * length, rel=1e-4)


def test_simulate_rides_the_written_design_to_the_same_air_height(design):
    where, payload = design
    ride = run_cli("simulate", "--ramp", "csv", "--path", str(where / "ramp.csv"),
                   "--quiet", "--json", "-")
    assert ride.returncode == 0, ride.stderr.decode()
    result = json.loads(ride.stdout)
    exact = payload["exact_check"]
    # The survey's break column makes the spline jump in curvature where the design does
    # (where the load limit hands over to contact) instead of ringing on either side of
    # it; without it the rider was thrown off the load limit (11.6 g) before the break.
    assert abs(result["exit"]["air_height"] - exact["exit"]["air_height"]) < 1e-3
    assert result["max_normal_load_g"] == pytest.approx(exact["max_normal_load_g"], abs=0.01)
    assert result["parameters"]["ramp"]["curvature_breaks"] == pytest.approx(
        [payload["direct"]["design"]["break_at"] * payload["ramp"]["s"][-1]], rel=1e-4)


def test_a_coarse_spacing_is_visible_in_the_air_height(design, tmp_path):
    """The check above can fail: 1 m between points misses the design's air by more
    than the 1 mm it allows (the spline cuts the corners of the curvature)."""
    coarse = tmp_path / "coarse.csv"
    done = run_cli("optimise", "--quiet", "--ramp-csv", str(coarse), "--spacing", "1",
                   timeout=900)
    assert done.returncode == 0, done.stderr.decode()
    ride = run_cli("simulate", "--ramp", "csv", "--path", str(coarse), "--quiet",
                   "--json", "-")
    air = json.loads(ride.stdout)["exit"]["air_height"]
    assert abs(air - design[1]["exact_check"]["exit"]["air_height"]) > 1e-3


def test_the_csv_of_several_ramps_needs_a_ramp_name_and_says_so(design):
    where, payload = design
    ramps = str(where / "ramps.csv")
    err = _error(ramps)
    assert "holds 2 ramps" in err and "baseline, direct" in err and "--ramp-name" in err
    assert "no such ramp" in _error(ramps, "--ramp-name", "straight")
    ride = run_cli("simulate", "--ramp", "csv", "--path", ramps, "--ramp-name", "direct",
                   "--quiet", "--json", "-")
    assert ride.returncode == 0, ride.stderr.decode()
    air = json.loads(ride.stdout)["exit"]["air_height"]
    # 2 mm: this file's 201 samples per ramp (3.7 cm apart, for plotting) mark no break,
    # so the spline through them rounds off the design's curvature jump; --ramp-csv
    # writes the survey for riding.
    assert abs(air - payload["exact_check"]["exit"]["air_height"]) < 2e-3


def test_a_scenario_chooses_the_ramp_of_the_csv_of_several_ramps(design, tmp_path):
    where, payload = design
    ramps = str(where / "ramps.csv")
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[ramp]\nkind = "csv"\npath = "{ramps}"\nramp_name = "baseline"\n')
    by_file = run_cli("simulate", "--scenario", str(scenario), *RIDE, "--json", "-")
    by_flag = run_cli("simulate", "--ramp", "csv", "--path", ramps, "--ramp-name", "baseline",
                      *RIDE, "--json", "-")
    assert by_file.returncode == 0 == by_flag.returncode, by_file.stderr.decode()
    chosen, flagged = json.loads(by_file.stdout), json.loads(by_flag.stdout)
    assert chosen["parameters"]["ramp"]["ramp_name"] == "baseline"
    assert chosen["exit"] == flagged["exit"]
    # the baseline quarter pipe's length, flat + pi R / 2 + vert (the design's is longer)
    quarter = payload["baseline"]["ramp"]["definition"]
    length = quarter["flat"] + math.pi * quarter["radius"] / 2 + quarter["vert"]
    assert chosen["parameters"]["ramp"]["length"] == pytest.approx(length, rel=1e-4)
    scenario.write_text(f'[ramp]\nkind = "csv"\npath = "{ramps}"\nramp_name = "nope"\n')
    done = run_cli("simulate", "--scenario", str(scenario), *RIDE)
    assert done.returncode == 2 and "ramp_name nope: no such ramp" in done.stderr.decode()


def test_ramp_name_on_a_single_survey_is_refused(tmp_path):
    path = _write(tmp_path / "one.csv", "x,y", CIRCLE)
    assert "no 'ramp' column" in _error(path, "--ramp-name", "direct")


# --- curvature breaks -----------------------------------------------------------------

FLAT = 2.0
#: A flat of 2 m every 10 cm, then the circle's points from 2.5 degrees, shifted by the
#: flat: the curvature jumps from 0 to 1/R at the 21st point.
FLAT_INTO_ARC = [(x, 0.0) for x in (i / 10 for i in range(21))] + [
    (FLAT + RADIUS * math.sin(math.radians(a / 2)), RADIUS * (1 - math.cos(math.radians(a / 2))))
    for a in range(5, 181, 5)]


def test_a_break_column_gives_the_flat_into_an_arc_its_analytic_peak_load(tmp_path):
    """Constant h = 0.9 m, no pumping, v0 = 9 m/s: the CoM moves at v0 on the flat and
    enters a circle of radius R − h, so the load is 1 g on the flat and peaks at the
    arc's start at 1 + v0²/(g (R − h)); the spline through the points without the break
    overshoots it by its ringing."""
    peak = 1 + 9.0**2 / (9.81 * (RADIUS - H_CONST))
    rows = [(x, y, int(i == 20)) for i, (x, y) in enumerate(FLAT_INTO_ARC)]
    marked = _write(tmp_path / "broken.csv", "x,y,break", rows, order=(0, 1, 2))
    ride = _ride(marked)
    assert ride["max_normal_load_g"] == pytest.approx(peak, rel=1e-5)
    assert ride["parameters"]["ramp"]["curvature_breaks"] == pytest.approx([FLAT], rel=1e-12)
    assert not any(w["code"] == "spline-wiggles" for w in ride["warnings"])
    unmarked = _ride(_write(tmp_path / "plain.csv", "x,y", FLAT_INTO_ARC))
    assert unmarked["max_normal_load_g"] > 1.05 * peak
    hints = [w["message"] for w in unmarked["warnings"] if w["code"] == "spline-wiggles"]
    assert hints and "mark that point with 1 in a 'break' column" in hints[0]


def test_bad_breaks_are_usage_errors(tmp_path):
    rows = [(x, y, 1 if i == 0 else 0) for i, (x, y) in enumerate(FLAT_INTO_ARC)]
    at_start = _write(tmp_path / "start.csv", "x,y,break", rows, order=(0, 1, 2))
    assert "a break must be an interior point" in _error(at_start)
    rows = [(x, y, int(i in (20, 22))) for i, (x, y) in enumerate(FLAT_INTO_ARC)]
    short = _write(tmp_path / "short.csv", "x,y,break", rows, order=(0, 1, 2))
    assert "has 3 points; a quintic piece needs at least 6" in _error(short)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,break\n" + "".join(f"{x!r},{y!r},x\n" for x, y in FLAT_INTO_ARC))
    assert "row 2: the break column holds 'x'" in _error(str(bad))

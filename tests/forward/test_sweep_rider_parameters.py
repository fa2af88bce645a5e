"""Sweeps over the rider's parameters g and mass: each row is the ride `simulate` gives
with those values, and its air height is the ballistic v_y²/(2g) of its own g."""

from __future__ import annotations

import pytest

from halfpipe_cli.forward.simulation import simulate
from halfpipe_cli.forward.sweep import sweep

G_VALUES = (3.71, 9.81, 11.5)   # Mars, Earth, and a gravity the rider still rises in
MASSES = (50.0, 90.0)


@pytest.fixture(scope="module")
def table():
    return sweep(grid_axes=[f"g={','.join(map(str, G_VALUES))}",
                            f"mass={','.join(map(str, MASSES))}"], workers=1,
                 ride_method="time").records()


def test_the_grid_covers_g_and_mass(table):
    assert [(row["g"], row["mass"]) for row in table] == [
        (g, m) for g in G_VALUES for m in MASSES]
    assert all(row["outcome"] == "lip" for row in table)


def test_each_row_is_the_ride_simulate_gives(table):
    for row in table:
        ride = simulate(integrator="native", g=row["g"], mass=row["mass"]).ride
        assert row["exit_speed"] == ride.exit.speed
        assert row["vertical_speed"] == ride.exit.vertical_speed
        assert row["air_height"] == ride.exit.air_height
        assert row["max_normal_load_g"] == ride.max_normal_load_g
        assert row["pumping_work"] == ride.pumping_work
        assert row["time_to_lip"] == ride.time_to_lip


def test_air_height_is_ballistic_in_the_row_s_own_gravity(table):
    for row in table:
        assert row["air_height"] == pytest.approx(row["vertical_speed"] ** 2 / (2 * row["g"]),
                                                  rel=1e-14)


def test_the_motion_does_not_depend_on_the_mass(table):
    """A point mass pushed by the ramp: the path, the speeds and the load in g are the same
    for every mass; the pumping work is proportional to it."""
    for g in G_VALUES:
        light, heavy = (row for row in table if row["g"] == g)
        for key in ("exit_speed", "air_height", "max_normal_load_g", "time_to_lip"):
            assert heavy[key] == pytest.approx(light[key], rel=1e-12), key
        assert heavy["pumping_work"] / light["pumping_work"] == pytest.approx(
            MASSES[1] / MASSES[0], rel=1e-12)


def test_weaker_gravity_gives_more_air(table):
    airs = [next(row["air_height"] for row in table if row["g"] == g) for g in G_VALUES]
    assert airs[0] > airs[1] > airs[2]

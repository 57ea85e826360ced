"""`coopnav bound` as a user runs it: the bound of a short filterless flight, its JSON, what
more noise does to it, the offsets it counts, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import math

import pytest

from cli_helpers import assert_user_error, run

pytestmark = pytest.mark.usefixtures("one_numba_thread")

SHORT = ["--set", "scenario.duration_s=60", "--set", "scenario.n_uavs=2", "--seed", "3"]
KEYS = ("trials", "seed", "n_uavs", "duration_s", "crlb_drms_m", "crlb_drms_all_m",
        "crlb_final_m", "dr_mean_position_error_m", "bound_wall_time_s", "flight_wall_time_s")
BOUNDS = ("crlb_drms_m", "crlb_drms_all_m", "crlb_final_m")


def bound_json(*args: object) -> dict:
    result = run("bound", *SHORT, *args, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


@pytest.fixture(scope="module")
def short_json() -> dict:
    return bound_json()


def test_the_table_prints_every_key_and_a_positive_finite_bound(short_json):
    result = run("bound", *SHORT)
    assert result.exit_code == 0, result.output
    table = dict(line.split(maxsplit=1) for line in result.stdout.strip().splitlines())
    assert tuple(table) == KEYS
    assert (int(table["n_uavs"]), float(table["duration_s"])) == (2, 60.0)
    for key in BOUNDS:
        value = float(table[key])
        assert 0 < value < math.inf, key
        # The table shows the JSON's numbers, to 6 significant digits: one flight, one seed.
        assert value == pytest.approx(short_json[key], rel=1e-5), key


def test_json_holds_the_same_keys_and_positive_numbers(short_json):
    assert tuple(short_json) == KEYS
    assert (short_json["trials"], short_json["seed"], short_json["n_uavs"]) == (1, 3, 2)
    for key in BOUNDS:
        assert 0 < short_json[key] < math.inf, key
    assert short_json["dr_mean_position_error_m"] > 0
    assert short_json["bound_wall_time_s"] > 0 and short_json["flight_wall_time_s"] > 0


def test_more_magnetometer_noise_does_not_lower_the_bound(short_json):
    noisy = bound_json("--set", "sensors.sigma_mag_nt=100")
    # The same seed flies the same truth (the controller steers on dead reckoning, which the
    # magnetometer does not touch): only the readings' information changes.
    assert noisy["dr_mean_position_error_m"] == short_json["dr_mean_position_error_m"]
    for key in BOUNDS:
        assert noisy[key] >= short_json[key] * (1 - 1e-9), key


def test_the_bound_counts_the_offsets_the_filters_would_estimate():
    """The flight is flown with dead reckoning, but the bound is the scenario's: with
    filter.offsets = estimated its readings carry unknown offsets, which a scenario that is
    dead reckoning by its own config does not bound with."""
    # A precise magnetometer, so that what the offsets take away shows in a minute's flight.
    precise = ["--set", "sensors.sigma_mag_nt=1", "--set", "filter.offsets=estimated"]
    estimated = bound_json(*precise)
    plain = bound_json(*precise, "--set", "estimator=dead-reckoning")
    assert estimated["dr_mean_position_error_m"] == plain["dr_mean_position_error_m"]
    assert estimated["crlb_drms_m"] > plain["crlb_drms_m"] * (1 + 1e-4)


def test_several_trials_give_the_mean_and_std(short_json):
    both = bound_json("--trials", "2")
    assert both["trials"] == 2
    for key in BOUNDS:
        assert 0 < both[key] < math.inf, key
        assert both[f"{key}_std"] >= 0, key
    # Trial i flies child i of --seed: the two flights differ.
    assert both["dr_mean_position_error_m_std"] > 0


@pytest.mark.parametrize(("args", "fragments"), [
    (["--set", "scenario.no_such_key=1"], ["no_such_key"]),
    (["--set", "scenario.n_uavs=0"], ["n_uavs"]),
    (["--trials", "-1"], ["--trials -1"]),
    (["--trials", "0"], ["--trials 0"]),
    (["--seed", "-1"], ["--seed -1"]),
    (["--preset", "nonesuch"], ["nonesuch"]),
])
def test_bad_inputs_exit_2_with_one_line(args, fragments):
    assert_user_error(run("bound", *args), *fragments)

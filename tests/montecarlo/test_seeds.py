"""Trial i flies the same numbers whatever the worker count, backend or trial count."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from coopnav.metrics import summarize
from coopnav.montecarlo import Backend, run_batch, trial_seeds, worker_session
from coopnav.simulation import run_trial
from coopnav.world import load_navigation_map

TRIALS = 3


def _rows_without_timing(folder):
    rows = pq.read_table(folder / "trials.parquet").to_pylist()
    for row in rows:
        row.pop("wall_time_s")
    return rows


def test_trial_seeds_do_not_depend_on_the_trial_count():
    few, many = trial_seeds(7, 2), trial_seeds(7, 5)
    for a, b in zip(few, many, strict=False):
        assert a.entropy == b.entropy and a.spawn_key == b.spawn_key
        assert (a.generate_state(4) == b.generate_state(4)).all()


@pytest.fixture(scope="module")
def backends(two_workers):
    """One worker, two of a process pool and two of a Dask LocalCluster; the pool and the
    cluster start once for all their batches, as a study's session keeps them."""
    with worker_session(Backend(workers=2, local_cluster=True)) as dask:
        yield {"one": Backend(workers=1), "two": two_workers, "dask": dask}


@pytest.mark.parametrize("scenario", ["dead_reckoning", "cooperative"])
def test_one_worker_two_workers_and_dask_give_identical_trials(scenario, backends, request,
                                                               tmp_path):
    config = request.getfixturevalue(scenario)
    tables = {}
    for name, backend in backends.items():
        result = run_batch(config, TRIALS, tmp_path / name, seed=11, backend=backend)
        assert result.ran == TRIALS and result.failed == 0
        tables[name] = _rows_without_timing(tmp_path / name)
    assert [row["trial"] for row in tables["one"]] == list(range(TRIALS))
    assert tables["one"] == tables["two"] == tables["dask"]
    errors = [row["mean_position_error_m"] for row in tables["one"]]
    assert len(set(errors)) == TRIALS, "trials must differ from each other"


def test_the_recorded_seed_reruns_the_trial(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 2, tmp_path, seed=3, backend=Backend(workers=1))
    row = pq.read_table(tmp_path / "trials.parquet").to_pylist()[1]
    seed = np.random.SeedSequence(row["seed_entropy"], spawn_key=tuple(row["seed_spawn_key"]))
    again = summarize(run_trial(dead_reckoning, seed, load_navigation_map(dead_reckoning.map)))
    assert again["mean_position_error_m"] == row["mean_position_error_m"]
    assert again["final_position_error_m"] == row["final_position_error_m"]

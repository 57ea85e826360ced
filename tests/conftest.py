"""Shared fixtures: the real map data in ../shared/maps, skipped with a reason when absent."""

from pathlib import Path

import pytest

SHARED_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps"


@pytest.fixture(scope="session")
def shared_maps() -> Path:
    """The folder of shared real map data (../shared/maps from the repository root)."""
    if not SHARED_MAPS.is_dir():
        pytest.skip(f"shared map data not found at {SHARED_MAPS}; CI provides it beside the repo")
    return SHARED_MAPS


@pytest.fixture(scope="session")
def two_workers():
    """A local pool of two worker processes, started once for all the batches of the session
    that ask for it (a worker takes seconds to start: imports, numba's cache), as a study's
    session keeps its workers."""
    from coopnav.montecarlo import Backend, worker_session

    with worker_session(Backend(workers=2)) as backend:
        yield backend


@pytest.fixture(scope="module")
def one_numba_thread():
    """One numba thread for a module of short trials: on a busy 2-core machine numba's thread
    pool costs more than it gives (use with ``pytest.mark.usefixtures``)."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


@pytest.fixture(scope="module")
def nav_map():
    """45 km x 14 km at 250 m: room for short flights of up to 8 lanes."""
    from coopnav.maps import synthetic_map

    return synthetic_map(seed=3, width_km=45, height_km=14, spacing_m=250, cache=False)


@pytest.fixture(scope="session")
def kansas_dir(shared_maps: Path) -> Path:
    """The MagNav.jl Kansas 305 m grid folder (CSV files and map.h5)."""
    return shared_maps / "kansas-305m"


def pytest_sessionfinish(session, exitstatus):
    """On a pytest-xdist worker: hand the bad inputs counted here to the controller."""
    from bad_inputs import COUNTS

    if hasattr(session.config, "workeroutput"):
        session.config.workeroutput["bad_input_counts"] = dict(COUNTS)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """On the pytest-xdist controller: add up each worker's counts."""
    from bad_inputs import COUNTS

    COUNTS.update(getattr(node, "workeroutput", {}).get("bad_input_counts", {}))


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Write and print how many bad inputs the property tests tried (tests/bad_inputs.py)."""
    import json

    from bad_inputs import COUNTS

    if not COUNTS:
        return
    base = config._tmp_path_factory.getbasetemp()
    (base / "bad-input-counts.json").write_text(json.dumps(dict(COUNTS), indent=2) + "\n")
    terminalreporter.write_line(
        f"bad inputs tried: {sum(COUNTS.values())} in {len(COUNTS)} property tests "
        f"(per test: {base / 'bad-input-counts.json'})"
    )

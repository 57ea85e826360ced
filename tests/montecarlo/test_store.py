"""The result folder: resume without duplicates, refusal of another batch, failed trials,
statistics."""

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coopnav.config import with_earlier_values
from coopnav.errors import CoopnavError
from coopnav.montecarlo import Backend, _trial, config_sha256, run_batch

SERIAL = Backend(workers=1)


def _rows(folder):
    rows = pq.read_table(folder / "trials.parquet").to_pylist()
    for row in rows:
        row.pop("wall_time_s")
    return rows


def test_a_resumed_batch_equals_a_one_shot_batch(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 5, tmp_path / "once", backend=SERIAL)
    first = run_batch(dead_reckoning, 3, tmp_path / "resumed", backend=SERIAL)
    second = run_batch(dead_reckoning, 5, tmp_path / "resumed", backend=SERIAL)
    assert (first.ran, second.ran, second.skipped) == (3, 2, 3)
    assert _rows(tmp_path / "resumed") == _rows(tmp_path / "once")


def test_missing_parts_are_restored_from_the_table_or_run_again(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 5, tmp_path, backend=SERIAL)
    expected = _rows(tmp_path)
    for trial in (1, 3):
        (tmp_path / "parts" / f"trial-{trial:06d}.parquet").unlink()
    restored = run_batch(dead_reckoning, 5, tmp_path, backend=SERIAL)
    assert (restored.ran, restored.skipped) == (0, 5)
    assert _rows(tmp_path) == expected
    # Gone from the parts and the table both (a kill before the table was rewritten): flown.
    for trial in (1, 3):
        (tmp_path / "parts" / f"trial-{trial:06d}.parquet").unlink()
    table = pq.read_table(tmp_path / "trials.parquet")
    kept = [trial not in (1, 3) for trial in table.column("trial").to_pylist()]
    pq.write_table(table.filter(pa.array(kept)), tmp_path / "trials.parquet")
    again = run_batch(dead_reckoning, 5, tmp_path, backend=SERIAL)
    assert (again.ran, again.skipped) == (2, 3)
    assert _rows(tmp_path) == expected
    assert len(list((tmp_path / "parts").iterdir())) == 5


def test_a_folder_moved_without_its_parts_resumes_from_its_table(dead_reckoning, tmp_path):
    """What a committed results folder holds (the table, batch.json, config.toml, summary):
    a rerun with more trials adds to it, as if it had never moved."""
    import shutil

    run_batch(dead_reckoning, 6, tmp_path / "once", backend=SERIAL)
    run_batch(dead_reckoning, 4, tmp_path / "moved", backend=SERIAL)
    shutil.rmtree(tmp_path / "moved" / "parts")
    grown = run_batch(dead_reckoning, 6, tmp_path / "moved", backend=SERIAL)
    assert (grown.ran, grown.skipped) == (2, 4)
    assert _rows(tmp_path / "moved") == _rows(tmp_path / "once")


def test_a_different_config_or_seed_in_the_same_folder_is_refused(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 1, tmp_path, seed=1, backend=SERIAL)
    config_before = (tmp_path / "config.toml").read_text()
    other = dead_reckoning.model_copy(update={
        "sensors": dead_reckoning.sensors.model_copy(update={"sigma_v_mps": 0.5})})
    with pytest.raises(CoopnavError, match="new folder") as info:
        run_batch(other, 1, tmp_path, seed=1, backend=SERIAL)
    assert str(tmp_path) in str(info.value) and "config" in str(info.value)
    with pytest.raises(CoopnavError, match="--seed"):
        run_batch(dead_reckoning, 1, tmp_path, seed=2, backend=SERIAL)
    assert (tmp_path / "config.toml").read_text() == config_before


def test_the_config_hash_ignores_the_output_switches(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 1, tmp_path, backend=SERIAL)
    row = pq.read_table(tmp_path / "trials.parquet").to_pylist()[0]
    assert row["config_sha256"] == config_sha256(_trial.batch_config(dead_reckoning))
    assert len(row["config_sha256"]) == 64


def test_a_failed_trial_is_recorded_and_the_batch_completes(dead_reckoning, tmp_path,
                                                            monkeypatch):
    real = _trial.run_trial

    def fails_on_trial_one(config, seed, navigation_map):
        if seed.spawn_key == (1,):
            raise RuntimeError("simulated failure")
        return real(config, seed, navigation_map)

    monkeypatch.setattr(_trial, "run_trial", fails_on_trial_one)
    result = run_batch(dead_reckoning, 3, tmp_path, seed=4, backend=SERIAL)
    assert result.failed == 1
    rows = pq.read_table(tmp_path / "trials.parquet").to_pylist()
    assert [row["trial"] for row in rows] == [0, 1, 2]
    failed = rows[1]
    assert failed["error"] == "RuntimeError: simulated failure"
    assert (failed["seed_entropy"], failed["seed_spawn_key"]) == (4, [1])
    assert failed["mean_position_error_m"] is None
    assert rows[0]["error"] is None and rows[2]["mean_position_error_m"] is not None
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["trials_done"], summary["trials_failed"]) == (2, 1)
    assert summary["metrics"]["mean_position_error_m"]["count"] == 2


def test_the_summary_matches_numpy_on_the_stored_columns(dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 4, tmp_path, backend=SERIAL)
    table = pq.read_table(tmp_path / "trials.parquet")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["trials_done"], summary["trials_failed"]) == (4, 0)
    for name in ("mean_position_error_m", "final_position_error_m", "wall_time_s"):
        values = np.asarray(table.column(name).to_pylist(), dtype=float)
        stats = summary["metrics"][name]
        assert stats["count"] == 4
        assert stats["mean"] == pytest.approx(values.mean())
        assert stats["std"] == pytest.approx(values.std(ddof=1))
        assert stats["median"] == pytest.approx(np.median(values))
        for q in (5, 25, 75, 95):
            assert stats[f"p{q}"] == pytest.approx(np.percentile(values, q))
    assert summary["metrics"]["mean_position_error_filter_time_m"]["count"] == 0
    assert "trial" not in summary["metrics"] and "seed_entropy" not in summary["metrics"]


def _as_if_flown_before(folder, key: str) -> None:
    """Make ``folder`` look flown by a coopnav without ``key`` (``section.name``): its
    ``config.toml`` lacks it and ``batch.json`` holds that version's hash."""
    section, name = key.split(".")
    path = folder / "config.toml"
    lines = path.read_text().splitlines()
    start = lines.index(f"[{section}]")
    line = next(i for i in range(start + 1, len(lines)) if lines[i].startswith(f"{name} = "))
    path.write_text("\n".join(lines[:line] + lines[line + 1:]) + "\n")
    (folder / "batch.json").write_text(json.dumps({"config_sha256": "e" * 64, "seed": 0}))


def test_a_folder_flown_before_a_key_existed_resumes_with_the_key_at_its_default(
        dead_reckoning, tmp_path):
    run_batch(dead_reckoning, 4, tmp_path / "once", backend=SERIAL)
    run_batch(dead_reckoning, 2, tmp_path / "grown", backend=SERIAL)
    _as_if_flown_before(tmp_path / "grown", "filter.likelihood_dof")
    grown = run_batch(dead_reckoning, 4, tmp_path / "grown", backend=SERIAL)
    assert (grown.ran, grown.skipped) == (2, 2)
    assert _rows(tmp_path / "grown") == _rows(tmp_path / "once")
    digest = config_sha256(_trial.batch_config(dead_reckoning))
    assert json.loads((tmp_path / "grown" / "batch.json").read_text()) == {
        "config_sha256": digest, "seed": 0, "earlier_config_sha256": ["e" * 64]}
    assert "likelihood_dof = 4.0" in (tmp_path / "grown" / "config.toml").read_text()
    again = run_batch(dead_reckoning, 4, tmp_path / "grown", backend=SERIAL)
    assert (again.ran, again.skipped) == (0, 4)


def test_a_model_option_added_since_reads_at_the_value_that_flew_before_it(
        dead_reckoning, tmp_path):
    # filter.odometry_biases came after the paper's filter had flown: a folder without it
    # flew "none", whatever today's default, and resumes as that.
    def with_biases(value):
        return dead_reckoning.model_copy(update={
            "filter": dead_reckoning.filter.model_copy(update={"odometry_biases": value})})
    run_batch(with_biases("none"), 2, tmp_path, backend=SERIAL)
    _as_if_flown_before(tmp_path, "filter.odometry_biases")
    with pytest.raises(CoopnavError, match="different config"):
        run_batch(with_biases("estimated"), 3, tmp_path, backend=SERIAL)
    grown = run_batch(with_biases("none"), 3, tmp_path, backend=SERIAL)
    assert (grown.ran, grown.skipped) == (1, 2)
    # The key declares what flew before it, and an old file reads as that, whatever the
    # default; a key that declares nothing is left to its default.
    earlier = with_earlier_values({"filter": {"particles": 500}})
    assert earlier["filter"] == {"particles": 500, "odometry_biases": "none",
                                 "wide_noise_share": 0.0}


def test_a_key_missing_from_the_folder_at_another_value_is_a_different_config(
        dead_reckoning, tmp_path):
    other = dead_reckoning.model_copy(update={
        "sensors": dead_reckoning.sensors.model_copy(update={"sigma_v_mps": 0.5})})
    run_batch(other, 1, tmp_path, backend=SERIAL)
    _as_if_flown_before(tmp_path, "sensors.sigma_v_mps")
    with pytest.raises(CoopnavError, match="different config"):
        run_batch(other, 2, tmp_path, backend=SERIAL)
    (tmp_path / "config.toml").write_text("[sensors]\nno_such_key = 1\n")
    with pytest.raises(CoopnavError, match="different config"):
        run_batch(dead_reckoning, 2, tmp_path, backend=SERIAL)

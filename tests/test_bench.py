"""`coopnav bench`: the quick suite's JSON as CI reads it, the pure helpers behind it, and
the kernels it measures against their references on its own inputs.

No test asserts a timing or a ratio of timings: the figures only have to be there, positive
and finite, and add up where they should.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import subprocess
import sys
import time
import types
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

from cli_helpers import assert_user_error, run
from coopnav.bench import (
    NOT_JUDGED,
    PARTS,
    QUICK,
    TARGETS,
    Target,
    _flights,
    _run,
    _timing,
    best_of,
    best_of_one_thread,
    format_table,
    judge_targets,
    mean_step_time,
    mean_step_times,
    parse_parts,
    peak_rss_mb,
)
from coopnav.bench._breakdown import HOUR_S, timed_calls
from coopnav.bench._cases import WeightInputs, interpolation_points, scipy_bilinear
from coopnav.bench._gather import gather_sum, node_indices
from coopnav.bench._loaded import competitors, last_core
from coopnav.bench._run import floor_ratios
from coopnav.bench._scaling import two_process_scaling
from coopnav.bench._scene import PAPER, SEED, GroupScene
from coopnav.errors import CoopnavError
from coopnav.estimation._weight_grid import weight_grid
from coopnav.maps._interp import BILINEAR, interpolate_points
from coopnav.provenance import cpu_model

#: Relative tolerance of the compiled weight kernel against its NumPy reference.
KERNEL_RTOL = 1e-9

#: The figures issue 7 names, plus the extra ones of the brief.
FIGURES = (
    "kernel_updates_per_s", "numpy_updates_per_s", "kernel_speedup", "filter_step_ms",
    "ekf_step_ms", "trial_tracked_s", "trial_per_vehicle_s", "trial_n64_tracked_s",
    "mc_speedup_2_workers", "peak_rss_mb",
    "kernel_1thread_updates_per_s", "kernel_float32_updates_per_s",
    "trial_tracked_real_time_factor", "trial_per_vehicle_real_time_factor",
    "trial_n64_tracked_real_time_factor", "mc_trials_per_s_1", "mc_trials_per_s_2",
    "peak_rss_children_mb", "startup_s", "interp_points_per_s", "scipy_points_per_s",
    "interp_speedup", "gather_terms_per_s", "kernel_gather_share", "floor_propagate_ms",
    "floor_weigh_ms", "floor_weigh_n64_ms", "floor_trial_tracked_s", "floor_trial_per_vehicle_s",
    "floor_trial_n64_tracked_s", "trial_loop_s", "mc_trials_per_s_threaded",
    "machine_two_process_scaling", "breakdown_wall_s_per_h", "breakdown_propagate_s_per_h",
    "breakdown_weigh_s_per_h", "breakdown_normalize_s_per_h", "breakdown_ekf_s_per_h",
    "breakdown_rest_s_per_h", "breakdown_propagate_median_us", "breakdown_weigh_median_us",
    "breakdown_normalize_median_us", "breakdown_ekf_median_us", "trial_tracked_floor_ratio",
    "trial_per_vehicle_floor_ratio", "trial_n64_tracked_floor_ratio",
    "trial_tracked_idle_s", "trial_tracked_loaded_s", "trial_tracked_loaded_slowdown",
    "trial_per_vehicle_idle_s", "trial_per_vehicle_loaded_s",
    "trial_per_vehicle_loaded_slowdown", "trial_tracked_low_priority_s",
    "trial_tracked_low_priority_slowdown", "filter_n8_step_ms", "filter_offsets_step_ms",
    "filter_offsets_map_step_ms", "filter_offsets_step_ratio", "filter_offsets_map_step_ratio",
    "bound_s", "bound_n64_s", "bound_real_time_factor", "bound_n64_real_time_factor",
    "bound_trial_ratio", "bound_n64_trial_ratio",
)
MACHINE = ("cores", "cores_available", "cpu_model", "numba_threading_layer", "numba_threads",
           "numba_version", "numpy_version", "python_version", "omp_wait_policy",
           "numba_vector_width")


#: The quick suite at smaller sizes still, for the tests of its JSON: every figure of every
#: part from smaller problems. CI runs ``coopnav bench --quick`` at its own sizes after the
#: tests, and so does a slow test here.
TINY = dataclasses.replace(QUICK, kernel_repeats=1, kernel_budget_s=0.0, interp_points=20_000,
                           filter_steps=5, offsets_steps=5, ekf_steps=10, trial_duration_s=20.0,
                           trial_particles=200, mc_trials=2, mc_duration_s=10.0,
                           mc_particles=100, startup_runs=1)
#: Rounds of the pure-Python loop that times the machine's two processes in the tiny run.
TINY_LOOP_ITERATIONS = 200_000


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """``coopnav bench --quick --json --out F`` at the :data:`TINY` sizes, run once: its JSON
    and F."""
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_run, "QUICK", TINY)
        patch.setattr(_flights, "two_process_scaling",
                      functools.partial(two_process_scaling, TINY_LOOP_ITERATIONS))
        result = run("bench", "--quick", "--json", "--out", out)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), out


def _assert_every_figure_positive_and_finite(data: dict[str, Any]) -> None:
    for key in FIGURES:
        value = data[key]
        assert isinstance(value, float) and math.isfinite(value) and value > 0, (key, value)


def test_quick_json_has_every_figure_positive_and_finite(quick_run):
    _assert_every_figure_positive_and_finite(quick_run[0])


@pytest.mark.slow
def test_quick_suite_at_its_own_sizes_has_every_figure_positive_and_finite():
    result = run("bench", "--quick", "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    _assert_every_figure_positive_and_finite(data)
    assert data["trial_settings"]["duration_s"] == QUICK.trial_duration_s
    assert data["mc_settings"]["trials"] == QUICK.mc_trials


def test_quick_json_describes_the_machine(quick_run):
    machine = quick_run[0]["machine"]
    assert set(MACHINE) <= set(machine)
    assert machine["cores"] >= 1 and machine["cores_available"] >= 1
    assert machine["cpu_model"]
    assert not machine["numba_threading_layer"].startswith("not started")


def test_quick_json_records_how_far_the_kernels_are_from_their_references(quick_run):
    data, _ = quick_run
    for key in ("kernel_max_abs_difference", "kernel_float32_max_abs_difference",
                "interp_max_abs_difference_nt"):
        assert math.isfinite(data[key]) and data[key] >= 0, key
    assert data["mc_metrics_identical"] is True


def test_the_weight_kernel_measured_matches_its_numpy_reference():
    # The bench's own inputs and call, fewer particles: the kernel it times gives the
    # reference's numbers.
    scene = GroupScene.on_default_map(16)
    inputs = WeightInputs.about_uav_0(scene, 2000, np.random.default_rng(SEED))
    grid = weight_grid(scene.magnetic_map, np.float64)
    out = np.empty(2000)
    inputs.weigh(grid, out)()
    expected = inputs.numpy_reference(grid)
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(out, expected, rtol=KERNEL_RTOL)


def test_the_interpolation_measured_matches_scipy():
    scene = GroupScene.on_default_map(16)
    xs, ys = interpolation_points(scene, 20_000, np.random.default_rng(SEED))
    grid = scene.magnetic_map.kernel_grid(np.float64)
    out = np.empty(xs.size)
    interpolate_points(grid.values, grid.x0_m, grid.y0_m, grid.inv_dx, grid.inv_dy, xs, ys,
                       BILINEAR, False, out)
    np.testing.assert_allclose(out, scipy_bilinear(grid, xs, ys), rtol=0, atol=1e-9)


def test_quick_run_records_its_settings_and_is_not_judged(quick_run):
    data, _ = quick_run
    assert data["quick"] is True
    assert data["parts"] == list(PARTS)
    assert data["trial_settings"]["duration_s"] == TINY.trial_duration_s
    assert data["trial_settings"]["particles"] == TINY.trial_particles
    assert data["kernel_settings"]["particles"] == TINY.kernel_particles
    assert data["mc_settings"]["trials"] == TINY.mc_trials
    assert data["targets"] == {"judged": False, "note": NOT_JUDGED, "figures": {}}


def test_quick_floor_is_the_kernels_times_the_filter_steps(quick_run):
    data, _ = quick_run
    steps = data["floor_settings"]["filter_steps"]
    assert steps == round(TINY.trial_duration_s * PAPER.sensors.range_rate_hz)
    assert data["floor_settings"]["particles"] == TINY.trial_particles
    step_ms = data["floor_propagate_ms"] + data["floor_weigh_ms"]
    assert data["floor_trial_tracked_s"] == pytest.approx(steps * step_ms / 1e3, rel=1e-12)
    assert data["floor_trial_per_vehicle_s"] == pytest.approx(16 * data["floor_trial_tracked_s"])
    n64_ms = data["floor_propagate_ms"] + data["floor_weigh_n64_ms"]
    assert data["floor_trial_n64_tracked_s"] == pytest.approx(steps * n64_ms / 1e3, rel=1e-12)


def test_quick_trials_over_their_floors(quick_run):
    data, _ = quick_run
    for trial in ("tracked", "per_vehicle", "n64_tracked"):
        ratio = data[f"trial_{trial}_s"] / data[f"floor_trial_{trial}_s"]
        assert data[f"trial_{trial}_floor_ratio"] == pytest.approx(ratio, rel=1e-15)
        assert ratio > 0.0


def test_quick_offsets_step_is_over_the_same_step_without(quick_run):
    data, _ = quick_run
    settings = data["offsets_settings"]
    assert settings["uavs"] == 8 and settings["steps"] == TINY.offsets_steps
    assert settings["particles"] == TINY.filter_particles
    # No offsets; the magnetometer states (one per UAV) and the common drift; those and the
    # map's error states (one per UAV).
    assert settings["states"] == [0, 9, 17]
    plain = data["filter_n8_step_ms"]
    assert data["filter_offsets_step_ratio"] == pytest.approx(
        data["filter_offsets_step_ms"] / plain, rel=1e-12)
    assert data["filter_offsets_map_step_ratio"] == pytest.approx(
        data["filter_offsets_map_step_ms"] / plain, rel=1e-12)


def test_floor_ratios_only_where_both_were_measured():
    figures = {"trial_tracked_s": 12.0, "floor_trial_tracked_s": 4.0,
               "trial_per_vehicle_s": 120.0}
    assert floor_ratios(figures) == {"trial_tracked_floor_ratio": 3.0}
    assert floor_ratios({}) == {}


def test_quick_breakdown_parts_and_rest_add_up_to_the_flight(quick_run):
    data, _ = quick_run
    settings = data["breakdown_settings"]
    assert settings["duration_s"] == TINY.breakdown_duration_s
    assert settings["mode"] == "per-vehicle" and settings["uavs"] == 16
    parts = ("propagate", "weigh", "normalize", "ekf")
    assert set(settings["calls"]) == set(parts)
    totals = {part: data[f"breakdown_{part}_s_per_h"] for part in parts}
    # The timed calls lie within the flight, one at a time: the rest is what is left.
    assert min(totals.values()) >= 0 and data["breakdown_rest_s_per_h"] >= 0
    assert sum(totals.values()) + data["breakdown_rest_s_per_h"] == pytest.approx(
        data["breakdown_wall_s_per_h"], rel=1e-9)
    calls = settings["calls"]
    # Every filter step propagates; a step with readings also weighs and normalizes once. The
    # 16 filters run a few radio steps behind (the packets' lag), so they take fewer steps
    # than the flight. Their stores hold the same packets, so the 16 EKFs step as one, once
    # or twice a radio step (predict and range update in one call), not once a filter step.
    steps = round(TINY.breakdown_duration_s * PAPER.sensors.range_rate_hz)
    assert 0.8 * 16 * steps <= calls["propagate"] <= 16 * steps
    assert calls["normalize"] == calls["weigh"] <= calls["propagate"]
    assert 0.8 * steps <= calls["ekf"] <= 2 * steps
    for part in parts:
        median_s = data[f"breakdown_{part}_median_us"] * 1e-6
        # At least half of a part's calls last its median or longer, whatever the machine.
        total_s = totals[part] * settings["duration_s"] / HOUR_S
        assert 0 <= median_s * calls[part] / 2 <= total_s * (1 + 1e-9), part


def _host() -> types.ModuleType:
    """A stand-in module with one function, ``work``, called through its attribute."""
    host = types.ModuleType("host")
    host.work = lambda x: 2.0 * x  # type: ignore[attr-defined]
    return host


def test_timed_calls_times_each_call_and_puts_the_function_back():
    host = _host()
    original = host.work
    with timed_calls({"work": ((host, "work"),)}) as times:
        assert host.work is not original
        assert [host.work(1.0), host.work(2.5)] == [2.0, 5.0]
    assert host.work is original
    assert len(times["work"]) == 2 and all(t >= 0.0 for t in times["work"])


def test_timed_calls_puts_the_function_back_after_an_error():
    host = _host()
    original = host.work
    with pytest.raises(ZeroDivisionError), timed_calls({"work": ((host, "work"),)}):
        host.work(1.0 / 0.0)
    assert host.work is original


def test_gather_sums_the_four_nodes_about_each_predicted_position():
    rng = np.random.default_rng(3)
    values = rng.normal(size=(40, 50))
    x0, y0, dx, dy = -100.0, 200.0, 10.0, 20.0
    px = rng.uniform(x0 + dx, x0 + 30 * dx, 300)
    py = rng.uniform(y0, y0 + 20 * dy, 300)
    rel_xy = np.array([[0.0, 0.0], [15.0, 100.0], [-5.0, 300.0]])
    nodes = node_indices(px, py, rel_xy, x0, y0, 1 / dx, 1 / dy, values.shape[1])
    out = np.empty(px.size)
    gather_sum(values.ravel(), nodes, values.shape[1], out)
    expected = np.zeros(px.size)
    for rx, ry in rel_xy:
        i = np.floor((px + rx - x0) * (1 / dx)).astype(int)
        k = np.floor((py + ry - y0) * (1 / dy)).astype(int)
        expected += values[k, i] + values[k, i + 1] + values[k + 1, i] + values[k + 1, i + 1]
    np.testing.assert_allclose(out, expected, rtol=1e-12)


def test_out_holds_the_printed_json(quick_run):
    data, out = quick_run
    assert json.loads(out.read_text(encoding="utf-8")) == data


def test_table_shows_each_figure_and_the_quick_note(quick_run):
    table = format_table(quick_run[0])
    assert NOT_JUDGED in table
    for key in FIGURES:
        assert key in table
    assert "trial_settings: duration_s=20" in table


def test_table_of_a_full_run_shows_targets_met_and_not():
    result = {"quick": False, "parts": ["kernel"], "kernel_speedup": 40.0,
              "kernel_updates_per_s": 1e8, "kernel_settings": {"particles": 10}, "machine": {}}
    result["targets"] = judge_targets(result, quick=False)
    lines = format_table(result).splitlines()
    assert "1 of 2 targets met" in lines[0]
    rows = {line.split()[0]: line.split()[1:] for line in lines[2:] if line.strip()}
    assert rows["kernel_speedup"] == ["40", ">=", "30", "yes"]
    assert rows["kernel_updates_per_s"] == ["1e+08", ">=", "6e+08", "NO"]


@pytest.mark.parametrize("args, fragment", [
    (["--only", "kernel,nope"], "unknown part nope"),
    (["--only", ","], "unknown part (none)"),
    (["--out", "bench.txt"], "must end in .json"),
])
def test_bad_options_are_user_errors(args, fragment):
    assert_user_error(run("bench", "--quick", *args), fragment)


def test_the_machine_loops_processes_load_no_numba():
    # Its processes import the loop's module only, not the estimators the other parts time.
    done = subprocess.run([sys.executable, "-c", "import sys, coopnav.bench._scaling; "
                           "print('numba' in sys.modules)"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "False"


def test_best_of_warms_up_then_returns_the_shortest_call():
    calls = []
    best = best_of(lambda: calls.append(1), repeats=4)
    assert len(calls) == 5
    assert 0 <= best < math.inf
    with pytest.raises(ValueError, match="repeats"):
        best_of(lambda: None, repeats=0)


def test_best_of_goes_on_calling_until_the_budget_is_spent(monkeypatch):
    # A clock that each call moves by 1/8 s: the budget's end is exact, whatever the machine.
    clock = {"now": 0.0}
    monkeypatch.setattr(_timing, "time", types.SimpleNamespace(perf_counter=lambda: clock["now"]))
    calls = []

    def call() -> None:
        calls.append(1)
        clock["now"] += 0.125

    best = best_of(call, repeats=2, budget_s=1.0)
    # The warm-up, then calls until 1 s is spent: eight.
    assert len(calls) == 9
    assert best == 0.125


def test_best_of_one_thread_restores_the_thread_count():
    before = numba.get_num_threads()
    seen = []
    best_of_one_thread(lambda: seen.append(numba.get_num_threads()), repeats=2)
    assert seen == [1, 1, 1]
    assert numba.get_num_threads() == before


def test_mean_step_time_runs_an_untimed_first_step():
    steps = []
    mean = mean_step_time(steps.append, steps=3)
    assert steps == [0, 1, 2, 3]
    assert mean >= 0
    with pytest.raises(ValueError, match="steps"):
        mean_step_time(steps.append, steps=0)


def test_mean_step_times_takes_the_steps_in_turns():
    # A clock that the first stepper moves by 1 s a call and the second by 3 s.
    clock = {"now": 0.0}
    calls: list[tuple[str, int]] = []

    def stepper(name: str, cost_s: float):
        def step(k: int) -> None:
            calls.append((name, k))
            clock["now"] += cost_s
        return step

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_timing, "time",
                      types.SimpleNamespace(perf_counter=lambda: clock["now"]))
        means = mean_step_times([stepper("a", 1.0), stepper("b", 3.0)], count=2)
    assert calls == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)]
    assert means == [1.0, 3.0]
    with pytest.raises(ValueError, match="count"):
        mean_step_times([stepper("a", 1.0)], count=0)


def test_judge_targets_compares_each_present_figure():
    figures = {"kernel_speedup": 30.0, "trial_tracked_s": 15.5, "peak_rss_mb": 100.0}
    judged = judge_targets(figures, quick=False)
    assert judged["judged"] is True
    assert judged["note"] == "2 of 3 targets met"
    assert judged["figures"]["kernel_speedup"] == {"target": ">= 30", "value": 30.0,
                                                   "met": True}
    assert judged["figures"]["trial_tracked_s"]["met"] is False
    assert "startup_s" not in judged["figures"]
    assert judge_targets(figures, quick=True)["judged"] is False


def test_targets_are_the_issues():
    assert {t.figure for t in TARGETS} == {
        "kernel_updates_per_s", "kernel_speedup", "trial_tracked_s", "trial_per_vehicle_s",
        "trial_n64_tracked_s", "mc_speedup_2_workers", "peak_rss_mb", "startup_s",
        "trial_tracked_loaded_slowdown", "trial_per_vehicle_loaded_slowdown",
        "trial_tracked_low_priority_slowdown", "filter_offsets_step_ratio"}
    assert Target("startup_s", "<=", 3.0).met(3.0)
    assert not Target("startup_s", "<=", 3.0).met(3.01)
    assert Target("kernel_updates_per_s", ">=", 6e8).describe() == ">= 6e+08"


def test_parse_parts_keeps_the_run_order():
    assert parse_parts(None) == PARTS
    assert parse_parts("ekf, kernel") == ("kernel", "ekf")
    with pytest.raises(CoopnavError, match="unknown part gpu"):
        parse_parts("kernel,gpu")


def test_cpu_model_reads_cpuinfo_or_falls_back(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Test CPU @ 3.0GHz\n", encoding="utf-8")
    assert cpu_model(cpuinfo) == "Test CPU @ 3.0GHz"
    assert cpu_model(tmp_path / "missing")


def test_peak_rss_is_positive():
    assert peak_rss_mb() > 0


def test_the_only_option_names_every_part():
    import typing

    from coopnav.cli._report import bench

    annotation = typing.get_type_hints(bench, include_extras=True)["only"]
    help_text = typing.get_args(annotation)[1].help
    listed = help_text.split(":", 1)[1].split("(")[0]
    assert [part.strip() for part in listed.split(",")] == list(PARTS)


def test_only_runs_the_named_parts():
    result = run("bench", "--quick", "--only", "ekf")
    assert result.exit_code == 0, result.output
    assert "ekf_step_ms" in result.stdout
    assert "kernel_updates_per_s" not in result.stdout
    assert "bench: ekf" in result.stderr


# -- the competitors of the loaded trials (issue 18) -------------------------------------------


def _wait_for(condition, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return False


def test_competitors_run_at_their_priority_on_their_core_and_always_stop():
    core = last_core()
    with competitors(2, nice=7, core=core) as started:
        assert len(started) == 2 and all(p.poll() is None for p in started)
        assert _wait_for(lambda: all(os.getpriority(os.PRIO_PROCESS, p.pid) == 7
                                     for p in started))
        if hasattr(os, "sched_getaffinity"):
            assert _wait_for(lambda: all(os.sched_getaffinity(p.pid) == {core}
                                         for p in started))
    assert all(p.poll() is not None for p in started)
    for error in (RuntimeError("a trial failed"), KeyboardInterrupt()):
        with pytest.raises(type(error)), competitors(1) as started:
            raise error
        assert started[0].poll() is not None


def test_a_competitor_ends_when_the_bench_is_killed_outright():
    parent = subprocess.Popen(
        [sys.executable, "-c", "import time\nfrom coopnav.bench._loaded import competitors\n"
         "with competitors(1) as started:\n    print(started[0].pid, flush=True)\n"
         "    time.sleep(600)\n"], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    pid = int(parent.stdout.readline())
    parent.kill()
    parent.wait()

    def gone() -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        # A zombie of a dead parent is reaped by init; its state says it has ended.
        stat = Path(f"/proc/{pid}/stat")
        return stat.exists() and stat.read_text().split(") ")[-1].startswith("Z")

    assert _wait_for(gone), Path(f"/proc/{pid}/stat").read_text()


def test_quick_run_leaves_no_competitor_behind(quick_run):
    spinning = [path for path in Path("/proc").glob("[0-9]*/cmdline")
                if _reads(path) and b"os.getppid() == parent" in _reads(path)]
    assert spinning == []


def _reads(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError:
        return b""

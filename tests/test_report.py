"""`coopnav report DIR` on run, Monte Carlo, study and all-studies folders made by the real
commands: what the HTML and Markdown hold, that the HTML stands alone, and one-line errors."""

from __future__ import annotations

import base64
import csv
import html
import json
import re
import shutil
from pathlib import Path
from urllib.parse import unquote

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from matplotlib.figure import Figure
from PIL import Image

from cli_helpers import assert_user_error, run
from coopnav.report._blocks import format_seconds

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
GIF_SIGNATURE = b"GIF8"
EMBEDDED = re.compile(r'src="data:(image/\w+);base64,([A-Za-z0-9+/=]+)"')
MD_LINK = re.compile(r"\]\(([^)]+)\)")
STUDY_COMMAND = "coopnav reproduce group-size --trials 2 --out 'a&b <study>'"
#: What repeats the study folder: its one case run (n9 is not) named with --case.
STUDY_REPEAT = "coopnav reproduce group-size --trials 2 --case n2 --out 'a&b <study>'"


def _report(folder: Path) -> tuple[str, str]:
    result = run("report", folder)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [f"wrote {folder / 'report.html'}",
                                          f"wrote {folder / 'report.md'}"]
    return ((folder / "report.html").read_text(encoding="utf-8"),
            (folder / "report.md").read_text(encoding="utf-8"))


def _embedded(page: str) -> list[tuple[str, bytes]]:
    return [(mime, base64.b64decode(data, validate=True)) for mime, data in EMBEDDED.findall(page)]


def _assert_standalone(page: str) -> None:
    """No file or network the page would load: no external src/href, scripts or stylesheets."""
    assert not re.search(r'(src|href)="(?!data:)', page)
    assert "<script" not in page and "<link" not in page and "@import" not in page


def _assert_links_exist(markdown: str, folder: Path) -> list[str]:
    links = [unquote(link) for link in MD_LINK.findall(markdown)]
    for link in links:
        assert (folder / link).is_file(), link
    return links


def _copy(batch: Path, folder: Path) -> Path:
    """A copy of ``batch`` without the reports an earlier test wrote into it."""
    return Path(shutil.copytree(batch, folder, ignore=shutil.ignore_patterns("report*")))


def _history(folder: Path) -> list[dict[str, object]]:
    lines = (folder / "history.jsonl").read_text(encoding="utf-8").splitlines()
    return [json.loads(line) for line in lines]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder, with the flight.gif that ``--animate`` would add (made by hand: fast)."""
    out = tmp_path_factory.mktemp("run") / "run"
    result = run("run", "--out", out, "--set", "scenario.duration_s=30",
                 "--set", "scenario.n_uavs=2", "--set", "filter.particles=100")
    assert result.exit_code == 0, result.output
    Image.new("RGB", (4, 4), "red").save(out / "flight.gif", format="GIF")
    return out


@pytest.fixture(scope="module")
def mc_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mc") / "batch"
    result = run("mc", "--trials", "2", "--workers", "1", "--out", out,
                 "--set", 'estimator="dead-reckoning"', "--set", "scenario.duration_s=20")
    assert result.exit_code == 0, result.output
    return out


def _make_study(folder: Path, mc_dir: Path, name: str) -> Path:
    """A study folder as ``coopnav reproduce`` writes it, its one case the batch ``mc_dir``."""
    folder.mkdir(parents=True)
    _copy(mc_dir, folder / "n2")
    (folder / "n2" / "history.jsonl").unlink()
    study = {"study": name, "description": f"{name}: error against <N> & the paper",
             "seed": 3, "trials": 2, "duration_s": 20.0, "particles": None,
             "overrides": ["scenario.duration_s=20"], "cases": ["n2", "n9"]}
    (folder / "study.json").write_text(json.dumps(study), encoding="utf-8")
    rows = [["n_uavs", "trials", "mean_m", "paper_mean_m", "flag"],
            ["2", "2", "12.5", "10.0", "<ok>"], ["9", "", "", "30.3", "a|b"]]
    with (folder / "table.csv").open("w", newline="", encoding="utf-8") as file:
        csv.writer(file).writerows(rows)
    (folder / "table.md").write_text(
        "# Group size: position error (m)\n\nmean over trials; paper_*: Table 2.\n\n"
        "| n_uavs | trials |\n| --- | --- |\n| 2 | 2 |\n", encoding="utf-8")
    figure = Figure(figsize=(1, 1))
    figure.add_subplot().plot([0, 1], [1, 0])
    figure.savefig(folder / "cdf.png")
    figure.savefig(folder / "cdf.svg")
    (folder / "history.jsonl").write_text(json.dumps({
        "command": STUDY_COMMAND, "started": "2024-01-01T00:00:00+00:00",
        "finished": "2024-01-01T00:01:00+00:00", "elapsed_s": 60.5,
        "coopnav_version": "0.1.0", "host": "h", "trials": 2}) + "\n", encoding="utf-8")
    return folder


def test_run_report_holds_metrics_config_figures_and_command(run_dir: Path) -> None:
    page, markdown = _report(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    assert "run folder" in page
    for key in ("mean_position_error_m", "wall_time_s", "distance_error_measured_m"):
        assert f"<td>{key}</td><td>{summary[key]:.6g}</td>" in page
    assert html.escape((run_dir / "config.toml").read_text(encoding="utf-8")) in page
    images = sorted(p for p in run_dir.iterdir() if p.suffix in (".png", ".gif"))
    assert [p.name for p in images] == ["distance_error.png", "error.png", "flight.gif",
                                        "particles.png", "tracks.png"]
    embedded = _embedded(page)
    assert [data for _, data in embedded] == [p.read_bytes() for p in images]
    assert [mime for mime, _ in embedded] == ["image/png"] * 2 + ["image/gif"] + ["image/png"] * 2
    assert embedded[0][1].startswith(PNG_SIGNATURE) and embedded[2][1].startswith(GIF_SIGNATURE)
    assert "timeseries.nc" in page
    command = _history(run_dir)[-1]["command"]
    assert f"<pre><code>{html.escape(str(command))}</code></pre>" in page
    assert f"```\n{command}\n```" in markdown
    _assert_standalone(page)
    assert sorted(_assert_links_exist(markdown, run_dir)) == [p.name for p in images]


def test_mc_report_holds_statistics_times_and_histogram(mc_dir: Path) -> None:
    page, markdown = _report(mc_dir)
    summary = json.loads((mc_dir / "summary.json").read_text(encoding="utf-8"))
    stats = summary["metrics"]["mean_position_error_m"]
    assert "Monte Carlo folder" in page and "2 trials done, 0 failed" in page
    assert (f"<td>mean_position_error_m</td><td>2</td><td>{stats['mean']:.6g}</td>"
            f"<td>{stats['std']:.6g}</td>") in page
    assert "<td>distance_error_unmeasured_m</td><td>0</td><td>n/a</td>" in page
    wall_s = pq.read_table(mc_dir / "trials.parquet").column("wall_time_s").to_pylist()
    assert f"{format_seconds(sum(wall_s))} in all" in page
    assert f"{format_seconds(sum(wall_s) / 2)} per trial" in page
    histogram = (mc_dir / "report-histogram.png").read_bytes()
    assert histogram.startswith(PNG_SIGNATURE)
    assert _embedded(page) == [("image/png", histogram)]
    assert _assert_links_exist(markdown, mc_dir) == ["report-histogram.png"]
    assert "Failed trials" not in page
    entry = _history(mc_dir)[-1]
    assert html.escape(str(entry["command"])) in page
    assert "backend process pool, 1 workers" in page
    _assert_standalone(page)


def test_mc_report_lists_failed_trials_escaped(mc_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "failed"
    _copy(mc_dir, folder)
    table = pq.read_table(folder / "trials.parquet")
    errors = pa.array([None, "ValueError: <boom> & more"], pa.string())
    table = table.set_column(table.column_names.index("error"), "error", errors)
    pq.write_table(table, folder / "trials.parquet")
    page, markdown = _report(folder)
    assert "<td>1</td><td>ValueError: &lt;boom&gt; &amp; more</td>" in page
    assert "<boom>" not in page
    assert "| 1 | ValueError: \\<boom\\> & more |" in markdown


def test_study_report_holds_table_comparison_figures_and_cases(mc_dir: Path,
                                                               tmp_path: Path) -> None:
    folder = _make_study(tmp_path / "study", mc_dir, "group-size")
    page, markdown = _report(folder)
    assert "study folder" in page
    assert "group-size: error against &lt;N&gt; &amp; the paper" in page
    assert "<td>particles per filter</td><td>the paper&#x27;s</td>" in page
    assert "<td>cases</td><td>n2, n9</td>" in page
    assert "Group size: position error (m)" in page and "paper_*: Table 2." in page
    assert ("<tr><td>2</td><td>2</td><td>12.5</td><td>10</td><td>&lt;ok&gt;</td></tr>"
            in page)
    assert "<tr><td>9</td><td>n/a</td><td>n/a</td><td>30.3</td><td>a|b</td></tr>" in page
    assert "| 9 | n/a | n/a | 30.3 | a\\|b |" in markdown
    assert ("<tr><td>2</td><td>mean_m</td><td>12.5</td><td>10</td><td>2.5</td>"
            "<td>1.25</td><td>n/a</td><td>n/a</td></tr>") in page
    assert "<tr><td>9</td><td>mean_m</td><td>n/a</td><td>30.3</td><td>n/a</td>" in page
    assert _embedded(page) == [("image/png", (folder / "cdf.png").read_bytes())]
    assert _assert_links_exist(markdown, folder) == ["cdf.png", "cdf.svg"]
    case_summary = json.loads((folder / "n2" / "summary.json").read_text(encoding="utf-8"))
    wall_s = pq.read_table(folder / "n2" / "trials.parquet").column("wall_time_s").to_pylist()
    assert (f"n2: {case_summary['trials_done']} trials done, 0 failed; mean trial wall time "
            f"{format_seconds(sum(wall_s) / len(wall_s))}") in page
    assert "n9: not run yet" in page
    assert html.escape((folder / "n2" / "config.toml").read_text(encoding="utf-8")) in page
    assert "1 min 00 s in all" in page
    assert f"<pre><code>{html.escape(STUDY_REPEAT)}</code></pre>" in page
    assert f"```\n{STUDY_REPEAT}\n```" in markdown
    _assert_standalone(page)


def test_all_report_has_a_section_per_study(mc_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "all"
    for name in ("distance-error", "group-size"):
        _make_study(folder / name, mc_dir, name)
    page, markdown = _report(folder)
    assert "folder of studies" in page
    assert page.index("<h2>Study distance-error (distance-error/)</h2>") < page.index(
        "<h2>Study group-size (group-size/)</h2>")
    assert page.count("<h3>Comparison with the paper</h3>") == 2
    assert len(_embedded(page)) == 2
    assert _assert_links_exist(markdown, folder) == [
        "distance-error/cdf.png", "distance-error/cdf.svg",
        "group-size/cdf.png", "group-size/cdf.svg"]
    assert "has no history.jsonl" in page
    assert "How to repeat it</h3>" in page
    _assert_standalone(page)


def test_report_without_history_repeats_from_the_config_and_seed(mc_dir: Path,
                                                                 tmp_path: Path) -> None:
    folder = tmp_path / "bare"
    _copy(mc_dir, folder)
    (folder / "history.jsonl").unlink()
    page, markdown = _report(folder)
    assert "has no history.jsonl" in page
    command = (f"coopnav mc --trials 2 --config {folder / 'config.toml'} --seed 0 "
               f"--out {folder}")
    assert f"```\n{command}\n```" in markdown


def test_report_without_history_or_config_shows_no_command(mc_dir: Path,
                                                           tmp_path: Path) -> None:
    folder = tmp_path / "bare"
    _copy(mc_dir, folder)
    (folder / "history.jsonl").unlink()
    (folder / "config.toml").unlink()
    page, markdown = _report(folder)
    assert "has no history.jsonl" in page
    assert "How to repeat it" not in page and "coopnav mc --trials" not in markdown


def test_report_of_a_missing_folder_is_a_user_error(tmp_path: Path) -> None:
    assert_user_error(run("report", tmp_path / "nowhere"), str(tmp_path / "nowhere"),
                      "no such folder")


def test_report_of_a_folder_that_is_no_result_is_a_user_error(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello", encoding="utf-8")
    assert_user_error(run("report", tmp_path), str(tmp_path), "not a coopnav result folder")
    assert_user_error(run("report", tmp_path / "notes.txt"), "notes.txt", "not a folder")
    assert not (tmp_path / "report.html").exists()


@pytest.mark.parametrize("broken", ["summary.json", "batch.json", "history.jsonl"])
def test_report_of_unreadable_json_is_a_user_error(mc_dir: Path, tmp_path: Path,
                                                   broken: str) -> None:
    folder = tmp_path / "batch"
    _copy(mc_dir, folder)
    with (folder / broken).open("a", encoding="utf-8") as file:
        file.write("{not json\n")
    assert_user_error(run("report", folder), str(folder / broken), "not valid JSON")
    assert not (folder / "report.html").exists()


def test_a_record_report_written_into_the_docs_keeps_its_notes_and_links(mc_dir: Path,
                                                                          tmp_path: Path) -> None:
    """The reproduction record's way: notes written by hand shown first, the Markdown
    written beside the folder with its links relative to where it lies, a case's config
    given as what differs from the first case's."""
    docs = tmp_path / "docs"
    folder = docs / "results" / "record"
    study = _make_study(folder / "group-size", mc_dir, "group-size")
    shutil.copytree(study / "n2", study / "n9")
    config = study / "n9" / "config.toml"
    config.write_text(re.sub(r"n_uavs = \d+", "n_uavs = 9", config.read_text(encoding="utf-8")),
                      encoding="utf-8")
    (folder / "notes.md").write_text("Why the map differs: *ours* is synthetic.\n\n"
                                     "A second <paragraph>.\n", encoding="utf-8")
    page_md = docs / "results.md"
    result = run("report", folder, "--markdown", page_md)
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [f"wrote {folder / 'report.html'}", f"wrote {page_md}"]
    assert not (folder / "report.md").exists()
    markdown = page_md.read_text(encoding="utf-8")
    page = (folder / "report.html").read_text(encoding="utf-8")
    assert markdown.index("## Notes\n\nWhy the map differs: *ours* is synthetic.") < \
        markdown.index("## Study group-size")
    assert "<p>A second &lt;paragraph&gt;.</p>" in page
    assert _assert_links_exist(markdown, docs) == ["results/record/group-size/cdf.png",
                                                   "results/record/group-size/cdf.svg"]
    assert "n9/config.toml: the keys that differ from n2/config.toml:\n\n```\n" \
        "scenario.n_uavs = 9\n```" in markdown


def test_a_markdown_report_that_is_no_md_file_is_refused(mc_dir: Path, tmp_path: Path) -> None:
    folder = _copy(mc_dir, tmp_path / "batch")
    assert_user_error(run("report", folder, "--markdown", tmp_path / "report.txt"),
                      "--markdown", "must be a .md file")
    assert_user_error(run("report", folder, "--markdown", tmp_path / "no" / "report.md"),
                      "in a folder that exists")

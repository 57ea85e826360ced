"""Reports that lead with the results and say what they show: the key results before the config,
a sentence under every figure, a repeat command with the trials the folder holds, and a caveat
on a comparison with the paper made at another scale. Small real folders, made by the CLI."""

from __future__ import annotations

import html
import json
import re
import shlex
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from cli_helpers import run
from coopnav.report._captions import RUN_CAPTIONS, STUDY_CAPTIONS, figure_caption
from coopnav.report._repeat import with_options
from coopnav.report._scale import Scale, scale_caveat, study_scale

#: The caveat of the issue's example, word for word.
EXAMPLE_CAVEAT = ("Scale differs from the paper's: 300 s flights (paper 3600 s), 500 particles "
                  "(paper 10,000), 4 trials (paper 200), tracked mode (paper per-vehicle): "
                  "compare the trends, not the values.")
SMALL_CAVEAT = ("Scale differs from the paper's: 20 s flights (paper 3600 s), 50 particles "
                "(paper 10,000), 2 trials (paper 200): compare the trends, not the values.")
FIGURE = re.compile(r"<figure><img [^>]*><figcaption>([^<]*)</figcaption></figure>")
MD_IMAGE = re.compile(r"^!\[[^\]]*\]\(([^)]+)\)$", re.MULTILINE)
CODE = re.compile(r"```\n(coopnav [^\n]*)\n```")


def _report(folder: Path) -> tuple[str, str]:
    result = run("report", folder)
    assert result.exit_code == 0, result.output
    return ((folder / "report.html").read_text(encoding="utf-8"),
            (folder / "report.md").read_text(encoding="utf-8"))


def _ok(*args: object) -> None:
    result = run(*args)
    assert result.exit_code == 0, result.output


def _repeat(markdown: str) -> list[list[str]]:
    """The commands under "How to repeat it", split as the shell would."""
    section = markdown.split("## How to repeat it", 1)[1].split("\n## ", 1)[0]
    return [shlex.split(line) for line in CODE.findall(section)]


def _value(command: list[str], option: str) -> list[str]:
    return [command[i + 1] for i, token in enumerate(command) if token == option]


def _headings(markdown: str) -> list[str]:
    return [line for line in markdown.splitlines() if line.startswith("#")]


@pytest.fixture(scope="module")
def mc_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("honest-mc") / "batch"
    _ok("mc", "--trials", "3", "--workers", "1", "--out", out,
        "--set", "estimator=dead-reckoning", "--set", "scenario.duration_s=20")
    return out


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("honest-study") / "study"
    _ok("reproduce", "group-size", "--trials", "2", "--duration", "20", "--particles", "50",
        "--case", "n1", "--workers", "1", "--out", out)
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("honest-run") / "run"
    _ok("run", "--out", out, "--set", "scenario.duration_s=20", "--set", "scenario.n_uavs=2",
        "--set", "filter.particles=50", "--set", "scenario.tracked_uav=1")
    return out


def _copy(folder: Path, to: Path) -> Path:
    return Path(shutil.copytree(folder, to, ignore=shutil.ignore_patterns("report*")))


def test_mc_report_leads_with_the_key_results_and_ends_with_the_config(mc_dir: Path) -> None:
    page, markdown = _report(mc_dir)
    headings = _headings(markdown)
    assert headings[:2] == ["# coopnav report: batch", "## Key results"]
    assert headings[-1] == "## Config"
    results = markdown.index("## Key results")
    config = markdown.index("## Config")
    for metric in ("mean_position_error_m", "dr_mean_position_error_m", "crlb_drms_m",
                   "efficiency"):
        assert results < markdown.index(f"| {metric} |") < config
    # Only the title and one line of description come before the results.
    head = markdown[:results].strip().split("\n\n")
    assert len(head) == 2 and "\n" not in head[1]
    summary = json.loads((mc_dir / "summary.json").read_text(encoding="utf-8"))
    mean = summary["metrics"]["crlb_drms_m"]["mean"]
    assert f"| crlb_drms_m | {mean:.6g} |" in markdown[results:config]
    # The config is folded away at the end of the page.
    assert page.index("<h2>Key results</h2>") < page.index("<details><summary>config.toml")
    assert page.rstrip().endswith("</details>\n</body>\n</html>")


def test_run_report_gives_every_figure_a_sentence(run_dir: Path) -> None:
    page, markdown = _report(run_dir)
    images = sorted(p.name for p in run_dir.iterdir() if p.suffix in (".png", ".gif"))
    captions = [html.unescape(caption) for caption in FIGURE.findall(page)]
    assert len(captions) == len(images) == page.count("<figure>") > 0
    for name, caption in zip(images, captions, strict=True):
        assert caption == RUN_CAPTIONS[name].format(uav=1)
    assert "Position error of UAV 1 over time, log scale: the filter, dead reckoning and the " \
           "accuracy bound." in captions
    # Markdown: every image is followed by its caption in italics.
    for match in MD_IMAGE.finditer(markdown):
        after = markdown[match.end():].lstrip("\n").split("\n", 1)[0]
        assert re.fullmatch(r"\*[A-Z][^*]+\.\*.*", after), after
    assert markdown.index("## Key results") < markdown.index("## Figures") < markdown.index(
        "## Config")


def test_every_named_figure_has_a_sentence_and_others_say_they_are_unknown(
        tmp_path: Path) -> None:
    for name in [*RUN_CAPTIONS, *(f"{stem}.png" for stem in STUDY_CAPTIONS)]:
        caption = figure_caption(tmp_path / name)
        assert caption.endswith(".") and len(caption.split()) >= 8 and name not in caption
    assert "UAV 0" in figure_caption(tmp_path / "error.png")
    assert "mystery.png" in figure_caption(tmp_path / "mystery.png")


def test_repeat_command_has_the_trials_the_batch_holds(mc_dir: Path, tmp_path: Path) -> None:
    folder = _copy(mc_dir, tmp_path / "batch")
    # A rerun asking for fewer trials keeps the three on disk: the last command says 2.
    _ok("mc", "--trials", "2", "--workers", "1", "--out", folder,
        "--set", "estimator=dead-reckoning", "--set", "scenario.duration_s=20")
    assert pq.read_table(folder / "trials.parquet").num_rows == 3
    history = (folder / "history.jsonl").read_text(encoding="utf-8").splitlines()
    assert "--trials 2" in json.loads(history[-1])["command"]
    _, markdown = _report(folder)
    [command] = _repeat(markdown)
    assert command[:2] == ["coopnav", "mc"] and _value(command, "--trials") == ["3"]
    assert _value(command, "--set") == ["estimator=dead-reckoning", "scenario.duration_s=20"]
    assert _value(command, "--out") == [str(folder)]
    # Run again, it flies nothing and the folder still holds three trials.
    result = run(*command[1:])
    assert result.exit_code == 0, result.output
    assert "0 trials run, 3 on disk already" in result.output


def test_run_without_history_repeats_from_its_config_and_seed(run_dir: Path,
                                                              tmp_path: Path) -> None:
    folder = _copy(run_dir, tmp_path / "run")
    (folder / "history.jsonl").unlink()
    _, markdown = _report(folder)
    [command] = _repeat(markdown)
    assert command == ["coopnav", "run", "--config", str(folder / "config.toml"), "--seed",
                       str(json.loads((folder / "summary.json").read_text())["seed"]),
                       "--out", str(folder)]
    again = tmp_path / "again"
    _ok(*command[1:-1], again, "--set", "output.plots=false")
    summaries = [json.loads((f / "summary.json").read_text()) for f in (folder, again)]
    assert summaries[0]["mean_position_error_m"] == summaries[1]["mean_position_error_m"]


def test_study_report_leads_with_its_table_behind_the_caveat(study_dir: Path) -> None:
    page, markdown = _report(study_dir)
    headings = _headings(markdown)
    assert headings[1] == "## Key results: the study's table"
    assert headings[-1].startswith("## Case configs")
    caveat = markdown.index(f"> **{SMALL_CAVEAT}**")
    table = markdown.index("| n_uavs | trials |")
    assert markdown.index("## Key results") < caveat < table < markdown.index("## Settings")
    comparison = markdown.index("## Comparison with the paper")
    assert comparison < markdown.index(f"> **{SMALL_CAVEAT}**", comparison) < markdown.index(
        "| n_uavs | quantity |")
    assert f'<p class="caveat">{SMALL_CAVEAT.replace(chr(39), "&#x27;")}</p>' in page
    assert markdown.index("| n_uavs | trials |") < markdown.index("n1/config.toml")
    assert len(FIGURE.findall(page)) == page.count("<figure>") == 2
    assert all(not caption.endswith((".png", ".gif")) for caption in FIGURE.findall(page))


def test_study_repeat_command_has_the_held_trials_and_the_run_cases(study_dir: Path,
                                                                     tmp_path: Path) -> None:
    folder = _copy(study_dir, tmp_path / "study")
    _ok("reproduce", "group-size", "--trials", "1", "--duration", "20", "--particles", "50",
        "--case", "n1", "--workers", "1", "--out", folder)
    assert json.loads((folder / "study.json").read_text(encoding="utf-8"))["trials"] == 1
    _, markdown = _report(folder)
    [command] = _repeat(markdown)
    assert command[:3] == ["coopnav", "reproduce", "group-size"]
    assert _value(command, "--trials") == ["2"] and _value(command, "--case") == ["n1"]
    assert _value(command, "--duration") == ["20"] and _value(command, "--particles") == ["50"]
    assert "2 trials (paper 200)" in markdown


def test_study_without_history_repeats_from_study_json(study_dir: Path,
                                                       tmp_path: Path) -> None:
    folder = _copy(study_dir, tmp_path / "study")
    (folder / "history.jsonl").unlink()
    _, markdown = _report(folder)
    [command] = _repeat(markdown)
    assert command == ["coopnav", "reproduce", "group-size", "--trials", "2", "--case", "n1",
                       "--duration", "20", "--particles", "50", "--seed", "0",
                       "--out", str(folder)]


def _paper_study(folder: Path, **changes: object) -> Path:
    """A study folder at the paper's scale, made of files only (nothing flown)."""
    folder.mkdir()
    study = {"study": "group-size", "description": "N against the paper", "seed": 0,
             "trials": 200, "duration_s": 3600.0, "particles": 10_000, "overrides": [],
             "cases": ["n1", "n3"], **changes}
    (folder / "study.json").write_text(json.dumps(study), encoding="utf-8")
    return folder


def test_no_caveat_at_the_paper_scale(tmp_path: Path) -> None:
    _, markdown = _report(_paper_study(tmp_path / "paper"))
    assert "Scale differs" not in markdown


def test_a_case_config_at_the_paper_scale_gives_no_caveat_and_tracked_mode_does(
        study_dir: Path, tmp_path: Path) -> None:
    folder = _paper_study(tmp_path / "paper", duration_s=None, particles=None)
    case = folder / "n1"
    case.mkdir()
    config = (study_dir / "n1" / "config.toml").read_text(encoding="utf-8")
    config = re.sub(r"(?m)^duration_s = .*$", "duration_s = 3600.0", config)
    config = re.sub(r"(?m)^particles = .*$", "particles = 10000", config)
    assert 'mode = "per-vehicle"' in config
    (case / "config.toml").write_text(config, encoding="utf-8")
    (case / "summary.json").write_text(json.dumps(
        {"trials_done": 199, "trials_failed": 1, "metrics": {}}), encoding="utf-8")
    _, markdown = _report(folder)
    assert "Scale differs" not in markdown
    (case / "config.toml").write_text(config.replace('mode = "per-vehicle"', 'mode = "tracked"'),
                                      encoding="utf-8")
    _, markdown = _report(folder)
    assert ("> **Scale differs from the paper's: tracked mode (paper per-vehicle): compare the "
            "trends, not the values.**") in markdown


def test_cases_holding_different_counts_give_the_range(tmp_path: Path) -> None:
    folder = _paper_study(tmp_path / "paper", overrides=["filter.mode=per-vehicle"])
    for label, done in (("n1", 200), ("n3", 40)):
        (folder / label).mkdir()
        (folder / label / "summary.json").write_text(json.dumps(
            {"trials_done": done, "trials_failed": 0, "metrics": {}}), encoding="utf-8")
    assert study_scale(folder) == Scale(3600.0, 10_000, 200, "per-vehicle", fewest_trials=40)
    _, markdown = _report(folder)
    assert "Scale differs from the paper's: 40-200 trials (paper 200)" in markdown


def test_caveat_names_each_difference_as_the_issue_asks() -> None:
    assert scale_caveat(Scale(300.0, 500, 4, "tracked")) == EXAMPLE_CAVEAT
    assert scale_caveat(Scale(3600.0, 10_000, 200, "per-vehicle")) is None
    assert scale_caveat(Scale(None, None, None, None)) is None
    # Cases holding different counts (a linked case grows with its own study): the range.
    assert scale_caveat(Scale(3600.0, 10_000, 10, "per-vehicle", fewest_trials=3)) == (
        "Scale differs from the paper's: 3-10 trials (paper 200): compare the trends, not "
        "the values.")
    assert scale_caveat(Scale(3600.0, 10_000, 250, "per-vehicle", fewest_trials=200)) == (
        "Scale differs from the paper's: 200-250 trials (paper 200): compare the trends, not "
        "the values.")


def test_with_options_replaces_both_spellings() -> None:
    command = ["coopnav", "mc", "--trials=4", "--out", "d", "--trials", "5"]
    assert with_options(command, 2, {"--trials": ["40"]}) == [
        "coopnav", "mc", "--trials", "40", "--out", "d"]

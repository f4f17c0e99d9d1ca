"""``homing-report`` on damaged and incomplete jobs, as a table of damages: each is refused with
exit 2 and the file, line (and column) named, or, for a job that is not done, marked partial;
``--status`` reads beside a live job (a line being written is no error, no episode yet is
"starting")."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tests.helpers import compose_config
from torch_homing.config import register_configs
from torch_homing.trainers.report.cli import main
from torch_homing.trainers.train import train

register_configs()

JOB = [
    "env=mountaincar",
    "runs=2",
    "episodes=3",
    "eval.episodes=2",
    "progress=false",
    "checkpoint_every=0",
    "logger=csv",
    "logger.plots=false",
    "vector=sync",
    "env.kwargs.max_episode_steps=30",
]


@pytest.fixture(scope="module")
def finished_job(tmp_path_factory) -> Path:
    """A finished MountainCar job folder, as homing-train leaves it (with its .hydra record)."""
    folder = tmp_path_factory.mktemp("report_damage") / "job"
    cfg = compose_config(*JOB)
    assert train(cfg, folder)["status"] == "finished"
    (folder / ".hydra").mkdir()
    OmegaConf.save(cfg, folder / ".hydra" / "config.yaml")
    return folder


@pytest.fixture
def job(finished_job, tmp_path) -> Path:
    shutil.copytree(finished_job, tmp_path / "job")
    return tmp_path / "job"


def lines(job: Path) -> list[str]:
    return (job / "episodes.csv").read_text().splitlines(keepends=True)


def cut_mid_line(job: Path) -> None:
    (job / "episodes.csv").write_text("".join(lines(job))[:-25])


def binary(job: Path) -> None:
    (job / "episodes.csv").write_bytes(b"run,episode\n" + bytes(range(256)))


def results_cut(job: Path) -> None:
    (job / "results.json").write_text((job / "results.json").read_text()[:40])


def short_table(job: Path) -> None:  # 4 of the 6 rows results.json records
    (job / "episodes.csv").write_text(
        "".join(line for line in lines(job) if not line.split(",")[1] == "3")
    )


def duplicate_row(job: Path) -> None:  # as two writers left it
    (job / "episodes.csv").write_text("".join(lines(job)) + lines(job)[2])


def set_cell(job: Path, value: str, table: str = "episodes.csv", column: str = "return") -> None:
    rows = (job / table).read_text().splitlines(keepends=True)
    index = rows[0].rstrip("\n").split(",").index(column)
    cells = rows[2].rstrip("\n").split(",")
    cells[index] = value
    rows[2] = ",".join(cells) + "\n"
    (job / table).write_text("".join(rows))


def non_numeric(job: Path) -> None:
    set_cell(job, "abc")


DAMAGES = {
    "cut mid-line": (
        cut_mid_line,
        r"episodes.csv, line 7: \d+ cells for the \d+ columns "
        r"\(the line is cut",
    ),
    "binary": (binary, r"episodes.csv is not a text table \(binary data at byte 140\)"),
    "results.json cut": (results_cut, r"results.json is cut or damaged"),
    "short table": (
        short_table,
        r"episodes.csv holds 2 episodes of run 0, but .*results.json "
        r"records 3 \(and 1 more runs are short\)",
    ),
    "duplicate row": (duplicate_row, r"episodes.csv, line 8: a second copy of run \d's episode"),
    "non-numeric cell": (
        non_numeric,
        r"episodes.csv, line 3, column 'return': 'abc' is not a "
        r"number",
    ),
    "nan cell": (
        lambda job: set_cell(job, "nan", column="steps"),
        r"episodes.csv, line 3, column 'steps': 'nan' is not a finite number",
    ),
    "inf cell in the evaluation": (
        lambda job: set_cell(job, "inf", "eval_episodes.csv", "steps"),
        r"eval_episodes.csv, line 3, column 'steps': 'inf' is not a finite number",
    ),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_job_is_refused_naming_the_file_and_line(job, tmp_path, capsys, damage):
    spoil, message = DAMAGES[damage]
    spoil(job)
    with pytest.raises(SystemExit) as exit_:
        main([str(job), "--out", str(tmp_path / "report")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert str(job) in err and "Traceback" not in err
    assert not (tmp_path / "report").exists()


def test_an_unfinished_job_is_reported_as_a_marked_partial_row(job, tmp_path):
    short_table(job)
    (job / "results.json").unlink()  # still running, or killed
    assert main([str(job), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert "(partial: 4 of 6 episodes, no results.json)" in report


def test_status_leaves_out_the_line_being_written(job, capsys):
    (job / "results.json").unlink()
    cut_mid_line(job)  # the last row is being written now
    assert main(["--status", str(job)]) == 0
    out = capsys.readouterr().out
    assert "| 5 / 6 (83 %) |" in out and "running" in out


def test_status_counts_a_duplicated_row_once_and_flags_it(job, capsys):
    duplicate_row(job)
    assert main(["--status", str(job)]) == 0
    row = capsys.readouterr().out.splitlines()[2]
    assert "(1 duplicated rows in episodes.csv)" in row and "| 6 / 6 (100 %) |" in row, row


def test_status_shows_a_job_with_no_episode_yet_as_starting(job, capsys):
    (job / "results.json").unlink()
    (job / "episodes.csv").write_text(lines(job)[0])  # the header only
    assert main(["--status", str(job)]) == 0
    row = capsys.readouterr().out.splitlines()[2]
    assert "| starting | 0 / 6 (0 %) |" in row and row.endswith("| – |"), row


def test_a_report_folder_that_cannot_be_written_exits_5_naming_it(job, tmp_path, capsys):
    (tmp_path / "blocked").write_text("a file where the report folder should be")
    assert main([str(job), "--out", str(tmp_path / "blocked" / "report")]) == 5
    err = capsys.readouterr().err
    assert f"cannot write {tmp_path / 'blocked'}" in err and "Traceback" not in err

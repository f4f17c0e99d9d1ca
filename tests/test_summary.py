"""The closing summary of ``homing-train``: a few plain lines, not a dict."""

from __future__ import annotations

import csv

from torch_homing.trainers.summary import print_summary, summary_lines

EVALUATION = {
    "train_start": {
        "episodes": 10,
        "success_rate": 0.9,
        "mean_steps": 251.0,
        "median_steps_success": 197.0,
    },
    "random_start": {
        "episodes": 10,
        "success_rate": 0.7,
        "mean_steps": 330.0,
        "median_steps_success": 240.5,
    },
}


def make_run(tmp_path, episodes=20):
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "learning_curves.png").write_bytes(b"png")
    (tmp_path / "plots" / "trajectories.png").write_bytes(b"png")
    (tmp_path / "tb").mkdir()
    with open(tmp_path / "episodes.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["run", "episode", "steps"])
        writer.writeheader()
        for ep in range(1, episodes + 1):
            for run in (0, 1):  # 700 steps in episodes 1-10, 200 in 11-20
                writer.writerow({"run": run, "episode": ep, "steps": 700 if ep <= 10 else 200})
    return tmp_path


def test_summary_names_the_shares_the_medians_and_the_paths(tmp_path):
    run = make_run(tmp_path)
    results = {"status": "finished", "completed": [20, 20], "evaluation": EVALUATION}
    lines = summary_lines(results, run)
    assert 3 <= len(lines) <= 4
    assert lines[0] == (
        "Reached home in 90 % of 10 evaluation episodes from the training start (median 197 "
        "steps), in 70 % from random starts (median 240 steps)."
    )  # 240.5 rounds to even
    curve = next(line for line in lines if line.startswith("Learning curve:"))
    assert str(run / "plots" / "learning_curves.png") in curve
    assert "700 in episodes 1-10, 200 in 11-20" in curve
    assert any(str(run / "plots" / "trajectories.png") in line for line in lines)
    tb = next(line for line in lines if line.startswith("TensorBoard:"))
    assert "tensorboard" in tb and tb.endswith(f"--logdir {run}")
    assert not any("{" in line for line in lines)  # no dicts


def test_summary_when_nothing_homed_and_for_a_stopped_run(tmp_path):
    none_home = {
        "train_start": {
            "episodes": 4,
            "success_rate": 0.0,
            "mean_steps": 1000.0,
            "median_steps_success": None,
        }
    }
    lines = summary_lines({"status": "finished", "evaluation": none_home}, tmp_path)
    assert lines == [
        "Reached home in 0 % of 4 evaluation episodes from the training start (mean 1000 steps)."
    ]
    stopped = summary_lines({"status": "interrupted", "completed": [3, 4]}, tmp_path)
    assert stopped[0].startswith("Training interrupted after [3, 4] episodes per run")
    assert f"resume={tmp_path}" in stopped[0]
    goal = summary_lines({"evaluation": none_home}, tmp_path, goal="the goal")[0]
    assert goal.startswith("Reached the goal in 0 %")


def test_print_summary_prints_and_keeps_the_lines(tmp_path, capsys):
    run = make_run(tmp_path)
    lines = print_summary({"status": "finished", "evaluation": EVALUATION}, run)
    assert capsys.readouterr().out.splitlines() == lines
    assert (run / "summary.txt").read_text().splitlines() == lines


def test_the_summary_names_the_agent_that_eval_theta_best_evaluated(tmp_path):
    ev = {
        "episodes": 10,
        "success_rate": 1.0,
        "mean_steps": 210.0,
        "median_steps_success": 205.0,
        "run": 1,
    }
    line = summary_lines(
        {"status": "finished", "completed": [150, 150], "evaluation": {"train_start": ev}}, tmp_path
    )[0]
    assert line.startswith("Reached home in 100 % of 10 evaluation episodes from the training")
    assert "Evaluated: run 1 (of 2, as episodes.csv numbers them), the one that homed most" in line
    del ev["run"]
    assert "Evaluated" not in summary_lines({"evaluation": {"train_start": ev}}, tmp_path)[0]

"""The lever report (trainers/report/levers.py): per-run grid measures and the training-start
goal, each arm against the baseline with Holm over the arms."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from torch_homing.trainers import stats
from torch_homing.trainers.report import levers

COLUMNS = (
    "x,y,yaw_deg,home,steps,path_m,shortest,efficiency,within_125,angle_error_deg,reactive_share"
)


def fake_arm(
    folder: Path, home_shares: list[float], goal_hits: list[int]
) -> tuple[Path, list[Path]]:
    """A job folder whose per_run evaluation homed ``goal_hits[r]`` of 10 training-start episodes
    within 185 steps, and one grid folder per run homing from ``home_shares[r]`` of 20 starts."""
    job = folder / "job"
    job.mkdir(parents=True)
    with open(job / "eval_episodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["start", "env", "steps", "return", "success"])
        for run, hits in enumerate(goal_hits):
            for i in range(10):
                w.writerow(["train_start", run, 150 if i < hits else 300, -1, 1])
            w.writerow(["random_start", run, 100, -1, 1])  # not the training start: ignored
    grids = []
    for run, share in enumerate(home_shares):
        grid = folder / f"run{run}"
        grid.mkdir()
        rows = [COLUMNS]
        for i in range(20):
            home = int(i < share * 20)
            rows.append(f"0,0,0,{home},{70 if home else 400},1,60,{0.86 if home else 0},1,10,0")
        (grid / "catchment.csv").write_text("\n".join(rows) + "\n")
        grids.append(grid)
    return job, grids


def flat(job_and_grids) -> list[Path]:
    job, grids = job_and_grids
    return [job, *grids]


def test_each_arm_against_the_baseline_with_holm(tmp_path):
    base = levers.read_arm(
        "train", flat(fake_arm(tmp_path / "a", [0.5, 0.55, 0.45, 0.5, 0.6], [2, 3, 1, 2, 2]))
    )
    good = levers.read_arm(
        "random", flat(fake_arm(tmp_path / "b", [0.95, 1, 0.9, 1, 0.95], [9, 10, 9, 9, 10]))
    )
    same = levers.read_arm(
        "mix", flat(fake_arm(tmp_path / "c", [0.5, 0.6, 0.45, 0.5, 0.55], [2, 2, 3, 1, 2]))
    )
    assert good.values(levers.GOAL).tolist() == pytest.approx([0.9, 1.0, 0.9, 0.9, 1.0])
    result = levers.compare([base, good, same])
    ratio = [r for r in result if r["measure"] == "return ratio"]
    assert [r["arm"] for r in ratio] == ["random", "mix"]
    assert ratio[0]["welch_holm"] == pytest.approx(
        stats.holm([ratio[0]["welch"], ratio[1]["welch"]])[0]
    )
    assert ratio[0]["welch_holm"] >= ratio[0]["welch"] and ratio[0]["verdict"] == "holds"
    assert ratio[1]["verdict"] == "not significant"
    goal = [r for r in result if r["measure"].startswith("training start")]
    assert goal[0]["verdict"] == "holds" and goal[0]["arm_ci"].mean == pytest.approx(0.94)
    md = levers.markdown(result, [base, good, same])
    assert "| return ratio | random | 0.96 [" in md and "Holm" in md and "Further comparisons" in md
    rows = levers.run_rows([base, good], [[f"a{r}" for r in range(5)], [f"b{r}" for r in range(5)]])
    assert len(rows) == 10 and rows[5]["arm"] == "random" and rows[5]["train_goal"] == "0.9"
    assert (rows[5]["policy"], rows[5]["goal_homed"], rows[5]["goal_episodes"]) == ("b0", 9, 10)
    grids = base.grids + good.grids  # the per-start table: each run's rows under its policy
    starts = [
        {"policy": row["policy"], **{k: str(v) for k, v in start.items()}}
        for row, grid in zip(rows, grids, strict=True)
        for start in grid
    ]
    again = levers.arms_from_tables([{k: str(v) for k, v in r.items()} for r in rows], starts)
    assert levers.markdown(levers.compare(again), again) == levers.markdown(
        levers.compare([base, good]), [base, good]
    )


def test_command_names_a_missing_evaluation(tmp_path, capsys):
    job, grids = fake_arm(tmp_path / "a", [0.5, 0.5], [1, 1])
    args = ["--arm", "a", str(job), *map(str, grids), "--arm", "b", str(job), str(grids[0])]
    assert levers.main(args) == 2
    assert "2 runs in its jobs but 1 catchment folders" in capsys.readouterr().out
    (job / "eval_episodes.csv").unlink()
    assert levers.main(["--arm", "a", str(job), *map(str, grids), *args[-4:]]) == 2
    assert "holds neither eval_episodes.csv" in capsys.readouterr().out
    assert levers.main(["--arm", "only", str(job), str(grids[0])]) == 2

"""scripts/tidy_tables.py: a job folder becomes a row per run with the measures pages quote."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("tidy_tables", ROOT / "scripts" / "tidy_tables.py")
tidy = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tidy)

CONFIG = """
seed: 1000
runs: 2
episodes: 3
alpha0: 0.1
algo: {name: sarsa_lambda_0.9, form: fixed, lam: 0.9, trace: dutch, bounds: clip}
eval: {success_steps: [175, 185], theta: per_run}
env: {name: khepera_homing}
"""

HEADER = (
    "run,episode,return,steps,success,sum_abs_dtheta,lambda_mean,lambda_out_of_bounds_share,alpha0"
)


def make_job(folder: Path) -> Path:
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "config.yaml").write_text(CONFIG)
    rows = [HEADER]
    for run in range(2):
        for episode, (steps, dtheta, oob) in enumerate(
            [(100, 5, 0.5), (300, 50, 0.0), (200, 10, 1.0)], 1
        ):
            rows.append(f"{run},{episode},{-steps},{steps + run},1,{dtheta},0.9,{oob},0.1")
    (folder / "episodes.csv").write_text("\n".join(rows) + "\n")
    evals = ["start,env,steps,return,success,positional_rms,kidnapped"]
    evals += [
        "train_start,0,170,-1,1,0,0",
        "train_start,0,180,-1,1,0,0",
        "train_start,1,900,-1,0,0,0",
    ]
    (folder / "eval_episodes.csv").write_text("\n".join(evals) + "\n")
    (folder / "results.json").write_text(
        json.dumps({"status": "finished", "commit": "abc", "diverged_at": [0, 3]})
    )
    return folder


def test_a_job_becomes_one_row_per_run_with_its_means_and_shares(tmp_path):
    job = tidy.load_jobs([make_job(tmp_path / "sarsa_lambda_0.9_dutch")])[0]
    rows = tidy.job_rows(job)
    assert [r["run"] for r in rows] == [0, 1]
    first = rows[0]
    assert first["algorithm"] == "TD(0.9) [dutch]" and first["trace"] == "dutch"
    assert first["alpha0"] == 0.1 and first["seed"] == 1000 and first["episodes"] == 3
    assert first["steps"] == pytest.approx(200) and rows[1]["steps"] == pytest.approx(201)
    assert first["sum_abs_dtheta"] == pytest.approx(65 / 3)
    assert first["dtheta_peak_episode"] == 2
    # step-weighted, not the mean of the episodes' shares (which would be 0.5)
    assert first["lambda_oob_steps"] == pytest.approx((50 + 200) / 600)
    assert rows[1]["diverged_at"] == 3
    assert first["eval_train_start_episodes"] == 2
    assert first["eval_train_start_within_175"] == 0.5
    assert first["eval_train_start_within_185"] == 1.0
    assert rows[1]["eval_train_start_within_185"] == 0.0


def test_the_table_and_its_sidecar_name_command_commit_and_seeds(tmp_path):
    make_job(tmp_path / "sweep" / "sarsa_lambda_0.9_dutch")
    out = tmp_path / "t.csv"
    tidy.main(
        [
            str(tmp_path / "sweep"),
            "--out",
            str(out),
            "--command",
            "homing-train -m final.best=/some/where/outputs/study/study_best.csv",
        ]
    )
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and rows[0]["steps"] == "200"
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["command"] == "homing-train -m final.best=outputs/study/study_best.csv"
    assert meta["commits"] == ["abc"] and meta["seeds"] == [1000] and meta["runs"] == 2


def test_bare_episode_tables_become_curves_in_blocks(tmp_path):
    make_job(tmp_path / "job")
    (tmp_path / "bare").mkdir()
    (tmp_path / "bare" / "01_run.csv").write_text((tmp_path / "job" / "episodes.csv").read_text())
    rows = tidy.block_rows(tmp_path / "bare" / "01_run.csv", 2)
    assert [(r["run"], r["first_episode"], r["last_episode"]) for r in rows] == [
        (0, 1, 2),
        (0, 3, 3),
        (1, 1, 2),
        (1, 3, 3),
    ]
    assert rows[0]["steps"] == pytest.approx(200)


def test_catchment_folders_become_the_per_start_table(tmp_path):
    (tmp_path / "grid" / "oracle").mkdir(parents=True)
    (tmp_path / "grid" / "oracle" / "catchment.csv").write_text(
        "x,y,yaw_deg,home,steps\n-0.44999999999999996,0.1,90.0,1,71\n0.2,0.30000000000000004,0,0,400\n"
    )
    out = tmp_path / "catchment_starts.csv"
    tidy.main([str(tmp_path / "grid" / "oracle"), "--out", str(out), "--catchment"])
    assert out.read_text().splitlines() == [
        "policy,x,y,yaw_deg,home,steps",
        "oracle,-0.45,0.1,90,1,71",
        "oracle,0.2,0.3,0,0,400",
    ]
    with pytest.raises(SystemExit, match="no catchment.csv"):
        tidy.main([str(tmp_path / "grid"), "--out", str(out), "--catchment"])

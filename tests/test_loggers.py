"""The trainer's TorchRL loggers: every backend, hparams with final metrics, figures, and a
resume that keeps every logged point exactly once."""

from __future__ import annotations

import csv
import json

import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from tests.helpers import compose_config
from torch_homing.config import register_configs
from torch_homing.trainers.adapters import PlainAdapter
from torch_homing.trainers.metrics import RunLogger, make_backend
from torch_homing.trainers.train import train

register_configs()

# MountainCar: fast, deterministic (greedy) and exactly resumable; the 30-step limit makes
# every sample episode 30 points long, longer than the number of episodes (the old purge_step
# cut sample curves at the resumed episode number)
FAST = [
    "env=mountaincar",
    "algo=td_conj_hs",
    "runs=2",
    "episodes=4",
    "eval.episodes=2",
    "progress=false",
    "checkpoint_every=1",
    "logger.plots=false",
    "vector=sync",
    "env.kwargs.max_episode_steps=30",
    "logger.sample_episodes=[1,3]",
]


def config(*overrides):
    return compose_config(*FAST, *overrides)


def tb_scalars(folder) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(folder), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()  # (honours purge_step and out-of-order purges, as TensorBoard itself)
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def csv_scalars(folder) -> dict[str, list[tuple[int, float]]]:
    out = {}
    for path in sorted((folder / "csv_logs" / "scalars").rglob("*.csv")):
        tag = path.relative_to(folder / "csv_logs" / "scalars").with_suffix("").as_posix()
        with open(path) as f:
            out[tag] = [(int(s), float(v)) for s, v in csv.reader(f)]
    return out


def timeless(scalars):  # wall times differ between two runs of the same numbers
    return {t: v for t, v in scalars.items() if "wall_time" not in t and "steps_per" not in t}


@pytest.mark.parametrize("backend", ["tensorboard", "csv"])
def test_a_resume_keeps_every_logged_point_once(tmp_path, backend):
    read = tb_scalars if backend == "tensorboard" else csv_scalars
    sub = "tb" if backend == "tensorboard" else ""
    full, part = tmp_path / "full", tmp_path / "part"
    train(config(f"logger={backend}"), full)
    assert train(config(f"logger={backend}", "stop_after_episodes=2"), part)["status"] == (
        "interrupted"
    )
    # a hard kill after the checkpoint: points the resumed run will log again
    stray = make_backend(backend, part)
    stray.log_scalar("mean/return", 999.0, step=3)
    stray.close()
    train(config(f"logger={backend}", f"resume={part}"), part)

    want, got = read(full / sub), read(part / sub)
    assert timeless(got) == timeless(want)  # same tags, steps and values: nothing lost or doubled
    assert len(got["sample_run0_ep1/td_error"]) == 30 and len(got["sample_run0_ep3/lambda"]) == 30
    assert [s for s, _ in got["mean/return"]] == [1, 2, 3, 4]
    assert 999.0 not in [v for _, v in got["mean/return"]]


def test_tensorboard_hparams_hold_the_final_metrics_and_figures_are_images(tmp_path):
    train(config("logger=tensorboard", "logger.plots=true"), tmp_path)
    acc = EventAccumulator(str(tmp_path / "tb"), size_guidance={"images": 0})
    acc.Reload()
    assert "plots/learning_curves" in acc.Tags()["images"]
    hp = tb_scalars(tmp_path / "tb" / "hparams")
    ev = json.loads((tmp_path / "eval.json").read_text())
    assert hp["eval/train_start/mean_steps"][0][1] == pytest.approx(ev["train_start"]["mean_steps"])
    assert "last_episode/return" in hp and "train/steps_per_second" in hp
    acc = EventAccumulator(str(tmp_path / "tb" / "hparams"))
    acc.Reload()
    assert acc.summary_metadata  # the hparams plugin's session records are there


def test_csv_backend_writes_hparams_and_figure_files(tmp_path):
    train(config("logger=csv", "logger.plots=true"), tmp_path)
    assert (tmp_path / "csv_logs" / "figures" / "plots_learning_curves_0.png").stat().st_size > 0
    assert "alpha0" in "".join(p.read_text() for p in (tmp_path / "csv_logs").rglob("*.txt"))
    assert "hparams/eval/train_start/mean_steps" in csv_scalars(tmp_path)


def test_wandb_offline_run(tmp_path, monkeypatch):
    pytest.importorskip("wandb", reason="wandb is an optional extra: pip install '.[wandb]'")
    monkeypatch.setenv("WANDB_SILENT", "true")
    done = train(config("logger=wandb", "logger.offline=true", "logger.plots=true"), tmp_path)
    assert done["status"] == "finished"
    (run,) = list((tmp_path / "wandb").glob("offline-run-*"))  # what `wandb sync` uploads
    assert list(run.glob("run-*.wandb"))
    assert list((run / "files" / "media" / "images" / "plots").glob("learning_curves_*.png"))
    # what went in (wandb ships no reader of its offline records): the live run's summary
    logger = RunLogger(
        tmp_path / "unit", 1, "wandb", columns=PlainAdapter.episode_columns, offline=True
    )
    row = {"run": 0, "episode": 1, "return": -7.0, "steps": 7, "success": 1}
    logger.log_episode({**row, **{c: 0.0 for c in logger.columns if c not in row}})
    results = {"evaluation": {"train_start": {"mean_steps": 5.0}}, "steps_per_second": 9.0}
    logger.log_hparams({"alpha0": 0.1, "algo": {"form": "hs"}}, results)
    run = logger.logger.experiment
    assert run.summary["mean/return"] == -7.0 and run.summary["run_0/steps"] == 7
    assert run.summary["eval/train_start/mean_steps"] == 5.0
    assert run.summary["last_episode/return"] == -7.0
    assert run.config["alpha0"] == 0.1 and run.config["algo.form"] == "hs"
    logger.close()


def test_mlflow_file_store_run(tmp_path):
    mlflow = pytest.importorskip("mlflow", reason="mlflow is an optional extra: '.[mlflow]'")
    train(config("logger=mlflow", "logger.plots=true"), tmp_path)
    client = mlflow.tracking.MlflowClient(tracking_uri=(tmp_path / "mlruns").as_uri())
    (exp,) = [e for e in client.search_experiments() if e.name == "torch-homing"]
    (run,) = client.search_runs([exp.experiment_id])
    assert "hparams/eval/train_start/mean_steps" in run.data.metrics
    assert run.data.params["alpha0"] == "0.0625"
    assert [a.path for a in client.list_artifacts(run.info.run_id, "plots")] == [
        "plots/learning_curves_0.png"
    ]


def test_an_unknown_backend_is_named(tmp_path):
    with pytest.raises(ValueError, match="logger.backend=.*must be one of"):
        RunLogger(tmp_path, 1, "tensorbord")

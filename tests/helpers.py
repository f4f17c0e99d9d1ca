"""What many tests share: the trainer's config composed from overrides, a run's episodes.csv."""

from __future__ import annotations

import csv
from pathlib import Path

from hydra import compose, initialize_config_module
from omegaconf import DictConfig


def compose_config(*overrides: str) -> DictConfig:
    """The trainer's ``config`` with ``overrides``, as ``homing-train`` composes it."""
    with initialize_config_module("torch_homing.conf", version_base="1.3"):
        return compose("config", overrides=list(overrides))


def episode_rows(run_dir: Path) -> list[dict[str, str]]:
    """The rows of ``run_dir/episodes.csv``."""
    with open(Path(run_dir) / "episodes.csv") as f:
        return list(csv.DictReader(f))

"""The final comparison's α₀ (``+experiment=final``, SPEC §6): each algorithm at its own best α₀.

A parameter study's report (:mod:`.report.study_report`) writes ``study_best.csv``: per
algorithm label and trace kind, the α₀ that did best on the study seeds. A final job takes its
``alpha0`` from that table through the ``final_alpha0`` resolver::

    alpha0: ${final_alpha0:${final.best},${algo}}

The row is found by the label the study report gives the same algo config
(:func:`.labels.study_label`), so the two can never name an algorithm differently.
:class:`.launch.FinalCheck`, a Hydra callback the experiment adds, looks up every job of the
sweep before Hydra writes anything: a missing ``final.best``, a missing file or a missing row
stops the command with exit status 2 and a message naming the fix; a best α₀ at the edge of its
study grid is a warning (the optimum was not bracketed), in the log and in the report. Training
(:mod:`.launch`) and the report (:mod:`.report.final_compare`) both read it.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from torch_homing.config import ConfigError
from torch_homing.trainers.labels import study_label

log = logging.getLogger("torch_homing.final")

#: what the study report's study_best.csv must hold for the lookup
COLUMNS = ("algorithm", "trace", "best_alpha0", "edge")
#: the record of a job's α₀ choice, written into its folder as it starts (read by the report)
RECORD_NAME = "final_alpha.json"


def read_best(path: str | Path | None) -> list[dict[str, str]]:
    """The rows of a study's ``study_best.csv``; a :class:`ConfigError` naming the fix if there
    is none to read."""
    if path is None or str(path) == "":
        raise ConfigError(
            "final.best is not set: pass final.best=<study report>/study_best.csv, the table "
            "homing-report writes for a +experiment=param_study sweep (e.g. "
            "final.best=docs/figures/param_study_mountaincar/study_best.csv)"
        )
    file = Path(str(path))
    if not file.is_file():
        raise ConfigError(
            f"final.best={path}: no such file. Run the study and its report first "
            "(homing-train -m +experiment=param_study env=...; homing-report <sweep folder>), "
            "then pass its report's study_best.csv"
        )
    with open(file, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        rows = list(reader)
    if missing:
        raise ConfigError(
            f"final.best={path} lacks the columns {missing}: pass the study_best.csv that "
            "homing-report writes for a parameter study"
        )
    return rows


def best_row(path: str | Path | None, algo: DictConfig) -> dict[str, Any]:
    """The study's row for this algorithm and trace kind, with ``best_alpha0`` as a float."""
    rows = read_best(path)
    label, trace = study_label(algo), str(algo.get("trace", "accumulating"))
    mine = [r for r in rows if (r["algorithm"], r["trace"]) == (label, trace)]
    if not mine:
        present = sorted({f"{r['algorithm']} ({r['trace']})" for r in rows})
        raise ConfigError(
            f"final.best={path} has no row for {label!r} with {trace} traces; it has: "
            f"{', '.join(present) or 'no rows'}. Run the study for it (homing-train -m "
            f"+experiment=param_study +study_algo=<its name> algo.trace={trace}, then "
            "homing-report) or leave it out of the final (+study_algo=... algo.trace=...)"
        )
    row = dict(mine[0])
    try:
        alpha0 = float(row["best_alpha0"])
    except ValueError:
        alpha0 = math.nan
    if not alpha0 > 0:  # (NaN too: every α of its grid diverged)
        raise ConfigError(
            f"final.best={path}: {label!r} ({trace}) has no best α₀ ({row['best_alpha0']!r}, "
            f"{row['edge'] or 'no note'}): its study found no α that did not diverge; extend "
            "its grid downwards (study.alphas=[...]) and run the study again"
        )
    row["best_alpha0"] = alpha0
    row["label"], row["study_best"] = label, str(Path(str(path)).resolve())
    return row


def final_alpha0(path: str | None, algo: DictConfig) -> float:
    """``${final_alpha0:${final.best},${algo}}``: the study's best α₀ of this algo config."""
    return float(best_row(path, algo)["best_alpha0"])


OmegaConf.register_new_resolver("final_alpha0", final_alpha0, replace=True)


def is_final(cfg: DictConfig) -> bool:
    """Whether ``alpha0`` comes from a study's table (an explicit ``alpha0=`` overrides it)."""
    raw = OmegaConf.to_container(OmegaConf.masked_copy(cfg, ["alpha0"]), resolve=False)
    return "${final_alpha0:" in str(raw.get("alpha0", ""))


def check_final(cfg: DictConfig) -> dict[str, Any] | None:
    """The study row a final job uses (None for any other job); warns at a grid edge.

    Raises:
        ConfigError: no ``final.best``, no such file, or no row for this algorithm and trace.
    """
    if not is_final(cfg):
        return None
    row = best_row(OmegaConf.select(cfg, "final.best"), cfg.algo)
    if row["edge"]:
        log.warning(
            "%s (%s): its best α₀ %g is the %s in %s: the study did not bracket its optimum, "
            "so this final runs it at a step size that may not be its best (extend its grid)",
            row["label"],
            row["trace"],
            row["best_alpha0"],
            row["edge"],
            row["study_best"],
        )
    return row


def record(run_dir: Path) -> dict[str, Any]:
    """A final job's α₀ choice as it started (``final_alpha.json``); ``{}`` if none."""
    path = Path(run_dir) / RECORD_NAME
    return json.loads(path.read_text()) if path.is_file() else {}


__all__ = [
    "RECORD_NAME",
    "best_row",
    "check_final",
    "final_alpha0",
    "is_final",
    "read_best",
    "record",
]

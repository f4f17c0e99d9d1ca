"""The final comparison's α₀ (``+experiment=final``, SPEC §6): each algorithm at its own best α₀.

A parameter study's report (:mod:`.study_report`) writes ``study_best.csv``: per algorithm label
and trace kind, the α₀ that did best on the study seeds. A final job takes its ``alpha0`` from
that table through the ``final_alpha0`` resolver::

    alpha0: ${final_alpha0:${final.best},${algo}}

The row is found by the label the study report gives the same algo config
(:func:`.study_report.study_label`), so the two can never name an algorithm differently.
:class:`FinalCheck`, a Hydra callback the experiment adds, looks up every job of the sweep before
Hydra writes anything: a missing ``final.best``, a missing file or a missing row stops the
command with exit status 2 and a message naming the fix; a best α₀ at the edge of its study grid
is a warning (the optimum was not bracketed), in the log and in the report.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from torch_homing.config import ConfigError
from torch_homing.trainers.launch import ExitCode

log = logging.getLogger("torch_homing.final")

#: what the study report's study_best.csv must hold for the lookup
COLUMNS = ("algorithm", "trace", "best_alpha0", "edge")
#: the record of a job's α₀ choice, written into its folder as it starts (read by the report)
RECORD_NAME = "final_alpha.json"


def study_label(algo: DictConfig) -> str:
    """The label ``study_best.csv`` gives this algo config (without its trace kind)."""
    from torch_homing.trainers.runs import Job  # (imports matplotlib: only when looked up)
    from torch_homing.trainers.study_report import study_label as label

    return label(Job(Path("."), OmegaConf.create({"algo": algo}), []))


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
            row["label"], row["trace"], row["best_alpha0"], row["edge"], row["study_best"],
        )  # fmt: skip
    return row


def sweep_jobs(config: DictConfig) -> list[list[str]]:
    """The override list of every job a ``-m`` sweep with the basic sweeper will run (its own
    rule: ``hydra.sweeper.params`` first, the command line's overrides win per key)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = [f"{k}={v}" for k, v in (config.hydra.sweeper.get("params") or {}).items()]
    task = list(OmegaConf.to_container(config.hydra.overrides.task, resolve=False))
    overrides = OverridesParser.create().parse_overrides([*params, *task])
    (batch,) = BasicSweeper.split_arguments(overrides, None)
    return batch


def _job_config(config: DictConfig, overrides: list[str]) -> DictConfig:
    from hydra import compose

    return compose(str(config.hydra.job.config_name), overrides=list(overrides))


class FinalCheck(Callback):
    """Looks up every job's α₀ before Hydra makes a folder; exit status 2 if one is missing.

    Added by ``+experiment=final`` (``hydra.callbacks.final``) for ``-m`` sweeps; a single run
    is checked by :class:`.launch.Preflight` (:func:`.launch.check_before_run`). With a sweeper
    other than the basic one only the primary config is checked (each job's own lookup still
    fails clearly)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        target = str(config.hydra.sweeper.get("_target_", ""))
        if not target.endswith("BasicSweeper"):
            self._check([config])
            return
        self._check([_job_config(config, job) for job in sweep_jobs(config)])

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Warn in the job's own log, and keep the choice beside its results."""
        try:
            row = check_final(config)
        except ConfigError:
            return  # (checked before the sweep; the job's own lookup says it again)
        if row is not None:
            out = Path(str(config.hydra.runtime.output_dir))
            (out / RECORD_NAME).write_text(json.dumps(row, indent=2) + "\n")

    @staticmethod
    def _check(configs: list[DictConfig]) -> None:
        problems = []
        for cfg in configs:
            try:
                check_final(cfg)
            except ConfigError as err:
                if str(err) not in problems:
                    problems.append(str(err))
        if problems:
            for p in problems:
                print(f"ConfigError: {p}", file=sys.stderr)
            raise SystemExit(ExitCode.BAD_INPUT)  # before anything is written


def record(run_dir: Path) -> dict[str, Any]:
    """A final job's α₀ choice as it started (``final_alpha.json``); ``{}`` if none."""
    path = Path(run_dir) / RECORD_NAME
    return json.loads(path.read_text()) if path.is_file() else {}


__all__ = ["FinalCheck", "best_row", "check_final", "final_alpha0", "is_final", "read_best",
           "record", "study_label", "sweep_jobs"]  # fmt: skip

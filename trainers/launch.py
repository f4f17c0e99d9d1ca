"""How ``homing-train`` starts and ends a run: its folder, the checks before anything is written,
and its exit codes.

``resume=<folder or checkpoint>`` continues in the checkpoint's own folder (``hydra.run.dir`` is
chosen by the ``resume_run_dir`` resolver in conf/config.yaml), and Hydra does not rewrite that
folder's ``.hydra/`` record (``resume_hydra_subdir``): it still says how the run was started.
:class:`Preflight`, a Hydra callback, checks the config and the resume before Hydra makes the
folder, so a rejected command leaves no trace.
"""

from __future__ import annotations

import functools
import json
import signal
import sys
import threading
from enum import IntEnum
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from torch_homing.config import ConfigError, TrainConfig, validate
from torch_homing.trainers.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    check_fingerprint,
    config_fingerprint,
    load_checkpoint,
    resume_folder,
)


class ExitCode(IntEnum):
    """``homing-train``'s exit status (one run; a ``-m`` sweep exits 0 and records each job's
    status in its ``results.json``). Hydra itself exits 1 on a misspelt key or group option,
    and so does an unexpected error (a bug: its traceback is printed)."""

    FINISHED = 0
    # a value out of range, a resume that does not match, no checkpoint there, a damaged
    # checkpoint, a run folder another process writes, a sweep with a bad job
    BAD_INPUT = 2
    # SIGINT/SIGTERM (in training, evaluation or while writing) or stop_after_episodes:
    # resume=<folder> continues it
    INTERRUPTED = 3
    DIVERGED = 4  # θ became non-finite; results.json says so and resume=auto will not rerun it
    IO_ERROR = 5  # the disk is full, a folder is read-only or not a folder: the path is named


class Interrupted(Exception):
    """SIGINT/SIGTERM outside the training loop (the evaluation, the writing of the results)."""


class StopSignals:
    """SIGINT and SIGTERM over a whole run, so that every signal ends it with a named exit.

    In the training loop (:attr:`deferred`) a signal is only recorded: the loop checkpoints at
    its next step. Elsewhere the first one raises :class:`Interrupted`. Once a stop is under
    way, a second signal is reported and otherwise ignored, so the stop finishes its work.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: str | None = None
        self.deferred = False
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, _frame) -> None:
        name = signal.Signals(signum).name
        if self.received is not None:
            print(f"{name}: already stopping after {self.received}; please wait",
                  file=sys.stderr)  # fmt: skip
            return
        self.received = name
        if not self.deferred:
            raise Interrupted(name)

    def __enter__(self) -> StopSignals:
        self.received, self.deferred = None, False
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}


#: the signals of the run in progress (signals are the process's, so there is one)
STOP = StopSignals()


def source_commit() -> str:
    """The git commit of the code this run imports (``-dirty`` with uncommitted changes), or
    ``"unknown"`` outside a checkout: recorded in results.json beside every table's numbers."""
    import subprocess

    source = Path(__file__).resolve().parent
    try:
        run = functools.partial(subprocess.run, cwd=source, capture_output=True, text=True,
                                timeout=10, check=True)  # fmt: skip
        commit = run(["git", "rev-parse", "HEAD"]).stdout.strip()
        dirty = run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def finished_status(run_dir: Path) -> str | None:
    """``finished`` or ``diverged`` if the folder's run has ended for good, else None."""
    path = Path(run_dir) / "results.json"
    status = json.loads(path.read_text()).get("status") if path.is_file() else None
    return status if status in ("finished", "diverged") else None


@functools.cache
def schema_defaults() -> dict[str, Any]:
    """The schema's default of every key: what a checkpoint written before a key existed used."""
    return config_fingerprint(OmegaConf.to_container(OmegaConf.structured(TrainConfig)))


def resume_run_dir(resume: str | None, default: str) -> str:
    """``hydra.run.dir``: the resumed checkpoint's folder, else the usual dated folder."""
    folder = resume_folder(resume)
    return str(folder) if folder is not None else default


def resume_hydra_subdir(resume: str | None, output_dir: str | None) -> str | None:
    """``hydra.output_subdir``: None (Hydra writes no ``.hydra/``) when this job continues a
    checkpoint in its own folder, so the record of how the run was started stays as it was."""
    if output_dir is None:
        return ".hydra"
    out = Path(output_dir).resolve()
    folder = resume_folder(resume)
    if folder is not None and folder.resolve() == out:
        return None
    if resume == "auto" and (out / CHECKPOINT_NAME).is_file():
        return None
    return ".hydra"


def register_resolvers() -> None:
    """The resolvers conf/config.yaml's ``hydra:`` section uses (and the final comparison's)."""
    from torch_homing.trainers import final  # noqa: F401  (registers final_alpha0)

    for name, fn in (("resume_run_dir", resume_run_dir),
                     ("resume_hydra_subdir", resume_hydra_subdir)):  # fmt: skip
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


def check_before_run(config: DictConfig) -> None:
    """Every check that needs no env: ranges and choices, and a resume's checkpoint and settings.

    Raises:
        ConfigError: a value out of its range or choices, or a final comparison's α₀ not in
            its study's table.
        CheckpointError: no checkpoint where ``resume`` points, or one saved with other settings.
    """
    from torch_homing.trainers.final import check_final

    check_final(config)  # a final comparison's α₀ from its study's table (before validate reads it)
    validate(config)
    task_keys = [k for k in config if k != "hydra"]
    task = OmegaConf.to_container(OmegaConf.masked_copy(config, task_keys), resolve=True)
    resume = task.get("resume")
    if resume is None:
        return
    if resume == "auto":
        run_dir = Path(str(OmegaConf.select(config, "hydra.run.dir")))
        if not (run_dir / CHECKPOINT_NAME).is_file() or finished_status(run_dir):
            return  # a fresh start, or nothing to do
        resume = run_dir
    payload = load_checkpoint(resume)
    check_fingerprint(resume, payload, config_fingerprint(task), schema_defaults())


class Preflight(Callback):
    """Runs :func:`check_before_run` before Hydra makes the run folder or writes ``.hydra/``:
    a rejected command exits with :attr:`ExitCode.BAD_INPUT` and writes nothing."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            check_before_run(config)
        except (ConfigError, CheckpointError) as err:
            print(f"{type(err).__name__}: {err}", file=sys.stderr)
            raise SystemExit(ExitCode.BAD_INPUT) from None

"""How ``homing-train`` starts and ends a run: its folder, the checks before anything is written,
and its exit codes.

``resume=<folder or checkpoint>`` continues in the checkpoint's own folder (``hydra.run.dir`` is
chosen by the ``resume_run_dir`` resolver in conf/config.yaml), and Hydra does not rewrite that
folder's ``.hydra/`` record (``resume_hydra_subdir``): it still says how the run was started.
:class:`Preflight`, a Hydra callback, checks the config and the resume before Hydra makes the
folder, so a rejected command leaves no trace.
"""

from __future__ import annotations

import errno
import functools
import importlib.util
import json
import os
import signal
import sys
import threading
import warnings
from enum import IntEnum
from pathlib import Path
from typing import Any

from hydra import compose
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict

from torch_homing.config import (
    ConfigError,
    TrainConfig,
    renamed_choices,
    upgrade_renamed_keys,
    validate,
)
from torch_homing.trainers import vector
from torch_homing.trainers.atomic import FolderBusy, RunIOError, RunLock, check_free
from torch_homing.trainers.checkpoint import (
    CHECKPOINT_NAME,
    CheckpointError,
    check_fingerprint,
    config_fingerprint,
    load_checkpoint,
    resume_folder,
)
from torch_homing.trainers.final import RECORD_NAME, check_final


class ExitCode(IntEnum):
    """``homing-train``'s exit status (one run; a ``-m`` sweep exits 0 and records each job's
    status in its ``results.json``). Hydra itself exits 1 on a misspelt key or group option,
    and so does an unexpected error (a bug: its traceback is printed)."""

    FINISHED = 0
    # a value out of range, a resume that does not match, no checkpoint there, a damaged
    # checkpoint, a job folder another process writes, a sweep with a bad job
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
    Re-entrant: the outermost ``with`` installs the handlers and puts the old ones back.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: str | None = None
        self.deferred = False
        self._previous: dict[int, Any] = {}
        self._depth = 0

    def _handle(self, signum: int, _frame) -> None:
        name = signal.Signals(signum).name
        if self.received is not None:
            print(f"{name}: already stopping after {self.received}; please wait", file=sys.stderr)
            return
        self.received = name
        if not self.deferred:
            raise Interrupted(name)

    def __enter__(self) -> StopSignals:
        if self._depth == 0:
            self.received, self.deferred = None, False
            if threading.current_thread() is threading.main_thread():
                self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        self._depth += 1
        return self

    def __exit__(self, *exc) -> None:
        self._depth -= 1
        if self._depth == 0:
            for s, handler in self._previous.items():
                # after a stop the process is exiting with its code: a late second signal is
                # reported and ignored, not left to kill it with -2 / -15
                signal.signal(s, self._late if self.received is not None else handler)
            self._previous = {}

    def _late(self, signum: int, _frame) -> None:
        name = signal.Signals(signum).name
        print(f"{name}: already stopped after {self.received}; exiting", file=sys.stderr)


#: the signals of the run in progress (signals are the process's, so there is one)
STOP = StopSignals()


def source_commit() -> str:
    """The git commit of the code this run imports (``-dirty`` with uncommitted changes), or
    ``"unknown"`` outside a checkout: recorded in results.json beside every table's numbers."""
    import subprocess

    source = Path(__file__).resolve().parent
    try:
        run = functools.partial(
            subprocess.run, cwd=source, capture_output=True, text=True, timeout=10, check=True
        )
        commit = run(["git", "rev-parse", "HEAD"]).stdout.strip()
        dirty = run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def read_results(run_dir: Path) -> dict[str, Any]:
    """The folder's ``results.json`` ({} if none); a :class:`CheckpointError` naming the file
    where it is cut or damaged."""
    path = Path(run_dir) / "results.json"
    if not path.is_file():
        return {}
    try:
        results = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as err:
        raise CheckpointError(
            f"{path} is cut or damaged ({err}): it records how the run ended; delete it to "
            "resume from the checkpoint (resume=auto then continues the run)"
        ) from None
    if not isinstance(results, dict):
        raise CheckpointError(f"{path} holds no record of a run: delete it to resume")
    return results


def finished_status(run_dir: Path) -> str | None:
    """``finished`` or ``diverged`` if the folder's run has ended for good, else None."""
    status = read_results(run_dir).get("status")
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
    """The resolvers conf/config.yaml's ``hydra:`` section uses (importing :mod:`.final`
    registers the final comparison's)."""
    for name, fn in (
        ("resume_run_dir", resume_run_dir),
        ("resume_hydra_subdir", resume_hydra_subdir),
    ):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


def check_machine(config: DictConfig) -> None:
    """What the config asks of this machine and its packages, before any folder exists: the
    env id and its arguments' names, a CUDA GPU, the logger's package.

    Raises:
        ConfigError: naming each problem and its fix.
    """
    problems = []
    device = str(config.device)
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            problems.append(f"device={device}: no CUDA GPU is visible: use device=cpu")
    backend = str(config.logger.backend)
    if backend in ("wandb", "mlflow") and importlib.util.find_spec(backend) is None:
        problems.append(
            f"logger={backend} needs the {backend} package: pip install "
            f"'torch-homing[{backend}]', or choose logger=tensorboard"
        )
    try:
        vector.check_env(config.env, str(config.vector))
    except ValueError as err:
        problems.append(str(err))
    if problems:
        raise ConfigError("bad config: " + "; ".join(problems))


def check_writable(folder: str | Path) -> None:
    """A :class:`~.atomic.RunIOError` where ``folder`` cannot be made or written (a part of its
    path is a file, a folder without write permission, a read-only file system), before Hydra
    tries to make it."""
    existing = Path(folder).absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        code = errno.ENOTDIR
    elif os.statvfs(existing).f_flag & os.ST_RDONLY:  # (before access(), which says EACCES)
        code = errno.EROFS
    elif not os.access(existing, os.W_OK | os.X_OK):
        code = errno.EACCES
    else:
        return
    raise RunIOError(code, os.strerror(code), str(existing))


#: the folders a run makes inside its folder: a file in one's place fails only deep in the run
RUN_SUBFOLDERS = ("samples", "plots", "tb", "csv_logs", "catchment")


def check_subfolders(run_dir: Path) -> None:
    """A :class:`~.atomic.RunIOError` (EEXIST) where a file stands in a subfolder's place."""
    for name in RUN_SUBFOLDERS:
        path = Path(run_dir) / name
        if path.exists() and not path.is_dir():
            raise RunIOError(errno.EEXIST, os.strerror(errno.EEXIST), str(path))


def check_fresh(run_dir: Path) -> None:
    """A fresh run (no ``resume=``) into a folder that holds another run's data is refused,
    naming it: it would be replaced, or written under the other run's ``.hydra/`` record."""
    held = [n for n in (CHECKPOINT_NAME, "episodes.csv", "results.json") if (run_dir / n).exists()]
    if held:
        raise ConfigError(
            f"{run_dir} already holds a run ({', '.join(held)}): resume={run_dir} continues "
            "it (resume=auto in a sweep), or give this run a new folder (hydra.run.dir=...)"
        )


def check_before_run(config: DictConfig, run_dir: str | Path | None = None) -> None:
    """Every check before anything is written: ranges and choices, what the machine must
    offer, the job folder (writable, and no other process writing it), and a resume's
    checkpoint and settings.

    Args:
        run_dir: the job's folder (None: ``hydra.run.dir``).

    Raises:
        ConfigError: a value out of its range or choices, a final comparison's α₀ not in its
            study's table, an env id or argument the env does not take, no GPU, no package.
        CheckpointError: no checkpoint where ``resume`` points, one saved with other settings,
            or a damaged one.
        FolderBusy: another process writes the job folder.
        RunIOError: the job folder cannot be written.
    """
    check_final(config)  # a final comparison's α₀ from its study's table (before validate reads it)
    upgrade_renamed_keys(config)
    validate(config)
    check_machine(config)
    task_keys = [k for k in config if k != "hydra"]
    task = OmegaConf.to_container(OmegaConf.masked_copy(config, task_keys), resolve=True)
    run_dir = Path(str(OmegaConf.select(config, "hydra.run.dir") if run_dir is None else run_dir))
    check_writable(run_dir)
    resume = task.get("resume")
    if resume is not None and resume != "auto":
        run_dir = resume_folder(resume) or run_dir
    check_free(run_dir)
    check_subfolders(run_dir)
    if resume is None:
        check_fresh(run_dir)
        return
    if resume == "auto":
        if not (run_dir / CHECKPOINT_NAME).is_file() or finished_status(run_dir):
            return  # a fresh start, or nothing to do
        resume = run_dir
    payload = load_checkpoint(resume)
    check_fingerprint(resume, payload, config_fingerprint(task), schema_defaults())


class SweepError(ValueError):
    """A ``-m`` sweep with a job that would be refused: no job starts."""


def sweep_jobs(config: DictConfig) -> list[list[str]] | None:
    """Each job's overrides, as Hydra's basic sweeper expands the command line and
    ``hydra.sweeper.params`` (None: another sweeper, which expands them its own way)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    if OmegaConf.select(config, "hydra.sweeper._target_") != (
        f"{BasicSweeper.__module__}.{BasicSweeper.__name__}"
    ):
        return None
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    arguments = [f"{k}={v}" for k, v in params.items()]
    arguments += OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
    overrides = OverridesParser.create().parse_overrides(arguments)
    return [job for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]


def check_sweep(config: DictConfig) -> int:
    """Compose every job of a ``-m`` sweep as its launcher will and run
    :func:`check_before_run` on each, before the first starts; the number of jobs checked.

    Raises:
        SweepError: naming each refused job's overrides and why (no job has started).
        RunIOError: the sweep folder cannot be written.
    """
    from hydra.core.global_hydra import GlobalHydra

    jobs = sweep_jobs(config)
    if jobs is None:
        return 0
    check_writable(str(config.hydra.sweep.dir))
    loader = GlobalHydra.instance().config_loader()
    refused = []
    for num, overrides in enumerate(jobs):
        try:
            job = loader.load_sweep_config(config, list(overrides))
            with open_dict(job):
                job.hydra.job.num = job.hydra.job.id = num
            folder = Path(str(job.hydra.sweep.dir)) / str(job.hydra.sweep.subdir)
            check_before_run(job, folder)
        except Exception as err:  # ours (ConfigError, ...), or Hydra's: a misspelt key
            refused.append(f"job {num} ({' '.join(overrides)}): {type(err).__name__}: {err}")
    if refused:
        raise SweepError(
            f"{len(refused)} of {len(jobs)} jobs of this sweep would be refused, so none "
            "started and nothing was written:\n  " + "\n  ".join(refused)
        )
    return len(jobs)


class Preflight(Callback):
    """Runs :func:`check_before_run` (a ``-m`` sweep: :func:`check_sweep`, on every job)
    before Hydra makes a folder or writes ``.hydra/``: a rejected command exits with
    :attr:`ExitCode.BAD_INPUT` (a folder that cannot be written: :attr:`ExitCode.IO_ERROR`)
    and writes nothing."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        _warn_renamed(config)
        _refuse_or_go(check_before_run, config)
        _stop_if_dry_run(config, 1)
        _refuse_or_go(hold_job_folder, config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        _warn_renamed(config)
        _stop_if_dry_run(config, _refuse_or_go(check_sweep, config))


def _stop_if_dry_run(config: DictConfig, jobs: int) -> None:
    """``dry_run=true``: every check has passed; exit 0 before anything is written (``jobs``:
    those checked, 0 where a sweeper other than the basic one expands them itself)."""
    if OmegaConf.select(config, "dry_run"):
        where = f"{jobs} job(s)" if jobs else "the sweep's jobs (its sweeper expands them)"
        print(f"dry_run: {where} would start; nothing was run or written")
        raise SystemExit(ExitCode.FINISHED)


def hold_job_folder(config: DictConfig) -> None:
    """Take the job folder's lock before Hydra writes its ``.hydra/`` record or ``train.log``,
    so that of two runs started on one folder only one writes there (the other is refused
    with :class:`~.atomic.FolderBusy` and writes nothing); then check again, under the lock,
    that a fresh run does not land on another run's data."""
    run_dir = Path(str(OmegaConf.select(config, "hydra.run.dir")))
    RunLock.hand_over(run_dir)  # the run's own `with RunLock` takes it over
    if OmegaConf.select(config, "resume") is None:
        check_fresh(run_dir)


def _warn_renamed(config: DictConfig) -> None:
    """A warning for each config choice named by its 0.2.0 name (it still works)."""
    choices = OmegaConf.select(config, "hydra.runtime.choices") or {}
    overrides = OmegaConf.select(config, "hydra.overrides.task") or []
    for message in renamed_choices(choices, list(overrides)):
        warnings.warn(message, FutureWarning, stacklevel=2)


def _refuse_or_go(check, config: DictConfig):
    try:
        return check(config)
    except RunIOError as err:
        print(f"I/O error: {err}", file=sys.stderr)
        raise SystemExit(ExitCode.IO_ERROR) from None
    except (ConfigError, CheckpointError, FolderBusy, SweepError) as err:
        print(f"{type(err).__name__}: {err}", file=sys.stderr)
        raise SystemExit(ExitCode.BAD_INPUT) from None


class FinalCheck(Callback):
    """Looks up every job's α₀ before Hydra makes a folder (exit status 2 if one is missing),
    and keeps each job's choice beside its results (:data:`.final.RECORD_NAME`).

    Added by ``+experiment=final`` (``hydra.callbacks.final``) for ``-m`` sweeps; a single run
    is checked by :class:`Preflight` (:func:`check_before_run`). With a sweeper other than the
    basic one only the primary config is checked (each job's own lookup still fails clearly)."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        jobs = sweep_jobs(config)
        if jobs is None:
            self._check([config])
            return
        name = str(config.hydra.job.config_name)
        self._check([compose(name, overrides=list(job)) for job in jobs])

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

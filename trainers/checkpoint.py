"""Checkpoints that lose nothing: written atomically, read safely, checked before use, and
holding every env's simulation state (:func:`get_states`), so a resumed run goes on exactly.

A checkpoint proves its integrity: it is torch's own zip file (``torch.load`` reads it as
ever) with one more record, the SHA-256 of every other record (:data:`DIGEST_RECORD`), checked
with each record's CRC-32 on load; a changed byte is a :class:`CheckpointError` naming the
file and the previous checkpoint (``checkpoint.previous.pt``, kept by each save) if that one
verifies.

A resumed run must compute what the saved one would have: its fingerprint is the whole resolved
config, less :data:`RESUMABLE` — the keys that say where and how a run executes or reports,
never what it computes.
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from torch_homing.config import RENAMED_KEYS
from torch_homing.trainers.atomic import named, write_atomic

if TYPE_CHECKING:
    from gymnasium.vector import VectorEnv

#: 2: every checkpoint carries its digest record (a file of format 2 without one is refused);
#: 1: written before digests or beside them (loads, checked by its CRCs where it has none)
FORMAT_VERSION = 2
FORMATS_READ = (1, 2)
CHECKPOINT_NAME = "checkpoint.pt"
PREVIOUS_NAME = "checkpoint.previous.pt"  # the one before, kept by each save
DIGEST_RECORD = ".data/torch_homing_sha256"  # inside torch's archive folder of the zip
# May differ on resume (a key here covers its sub-keys). device is here because resuming a GPU
# run on a CPU node (or back) is a real need; the numbers then differ by rounding only.
RESUMABLE = (
    "resume",
    "checkpoint_every",
    "stop_after_episodes",
    "progress",
    "logger",
    "vector",
    "vector_workers",
    "pipeline",
    "torch_threads",
    "device",
    "dry_run",
)
_ABSENT = "<absent>"


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: missing, corrupt, or from another configuration."""


def _records_digest(archive: zipfile.ZipFile) -> tuple[str | None, str]:
    """The digest record's text (None: none) and the SHA-256 of every other record, read
    through ``zipfile`` (which checks each record's CRC-32: ``zipfile.BadZipFile`` if one
    differs)."""
    saved, digest = None, hashlib.sha256()
    for info in archive.infolist():
        data = archive.read(info)
        if info.filename.endswith("/" + DIGEST_RECORD):
            saved = data.decode("ascii", "replace").strip()
            continue
        digest.update(f"{info.filename}\0{len(data)}\0".encode())
        digest.update(data)
    return saved, digest.hexdigest()


def serialize(payload: dict[str, Any]) -> bytes:
    """``torch.save(payload)`` with the SHA-256 of its records added as :data:`DIGEST_RECORD`."""
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    with zipfile.ZipFile(buffer, "a") as archive:
        prefix = archive.infolist()[0].filename.split("/", 1)[0]
        archive.writestr(f"{prefix}/{DIGEST_RECORD}", _records_digest(archive)[1])
    return buffer.getvalue()


def save_checkpoint(path: Path, payload: dict[str, Any]) -> Path:
    """Write ``payload`` to ``path`` atomically: a crash mid-write leaves the old file intact.

    The file is written next to its destination, flushed to disk, then renamed over it; the
    checkpoint it replaces stays as :data:`PREVIOUS_NAME`.

    Raises:
        RunIOError: the disk is full, the folder is read-only, ... (the path named).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise named(err, path.parent) from err
    data = serialize({"format_version": FORMAT_VERSION, **payload})
    if _verifies(path):  # keep the one it replaces (a hard link: no copy, and atomic)
        previous = path.with_name(PREVIOUS_NAME)
        link = previous.with_name(f".{PREVIOUS_NAME}.link.tmp")
        try:
            link.unlink(missing_ok=True)
            os.link(path, link)
            os.replace(link, previous)
        except OSError:  # a file system without hard links: no previous copy
            link.unlink(missing_ok=True)
    return write_atomic(path, data)


def resolve_checkpoint(path: str | Path) -> Path:
    """Accept a checkpoint file or a job folder that holds one."""
    path = Path(path).expanduser()
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(
            f"no checkpoint at {path}: pass resume=<job folder> or resume=<file.pt> "
            "of an earlier run"
        )
    return path


def resume_folder(resume: str | Path | None) -> Path | None:
    """The job folder ``resume=<path>`` continues in: the folder, or a checkpoint file's folder.

    None for no resume, ``auto`` (the run's own folder), or a path that does not exist.
    """
    if resume is None or str(resume) == "auto":
        return None
    path = Path(resume).expanduser()
    if path.is_file():
        return path.parent
    return path if path.is_dir() else None


def config_fingerprint(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every resolved config value as ``{"dotted.key": value}``, less the :data:`RESUMABLE` keys."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if name in RESUMABLE:
            continue
        if isinstance(value, Mapping) and value:
            flat.update(config_fingerprint(value, f"{name}."))
        else:
            flat[name] = list(value) if isinstance(value, (list, tuple)) else value
    return flat


def fingerprint_diffs(
    saved: Mapping[str, Any], current: Mapping[str, Any], defaults: Mapping[str, Any]
) -> list[str]:
    """``"key: old → new"`` for each setting that differs. A key the saved run did not have
    (added since) matches when this run keeps its default."""
    diffs = []
    for key, value in current.items():
        old = saved.get(key, _ABSENT)
        if old == value or (old is _ABSENT and defaults.get(key, _ABSENT) == value):
            continue
        diffs.append(
            f"{key}: {old!r} → {value!r}"
            if old is not _ABSENT
            else f"{key}: (not in the checkpoint) → {value!r}"
        )
    return diffs


def saved_fingerprint(payload: Mapping[str, Any]) -> dict[str, Any]:
    """The fingerprint of a loaded checkpoint, also for those written before it covered the
    whole config (they saved the resolved config too, and the shapes in ``fingerprint``)."""
    saved = config_fingerprint(payload.get("config", {}))
    for old, new in RENAMED_KEYS.items():  # a key renamed since: compared under its new name
        if saved.get(old) is not None:
            saved[new] = saved.pop(old)
    shapes = payload.get("fingerprint", {})
    saved.update({k: shapes[k] for k in ("n_features", "n_actions") if k in shapes})
    return saved


def saved_overrides(path: str | Path) -> list[str] | None:
    """The command-line overrides a checkpoint's run was started with (its Hydra record)."""
    record = resolve_checkpoint(path).parent / ".hydra" / "overrides.yaml"
    if not record.is_file():
        return None
    from omegaconf import OmegaConf

    return [str(o) for o in OmegaConf.load(record)]


def check_fingerprint(
    path: str | Path,
    payload: Mapping[str, Any],
    fingerprint: Mapping[str, Any],
    defaults: Mapping[str, Any] | None = None,
) -> None:
    """A :class:`CheckpointError` listing every changed setting (old → new) and the overrides
    the checkpoint's run was saved with, unless this run's ``fingerprint`` matches."""
    saved = saved_fingerprint(payload)
    diffs = fingerprint_diffs(saved, fingerprint, defaults or {})
    if not diffs:
        return
    # the saved values as overrides (a default changed since the checkpoint was written, say)
    back = [
        f"{key}={_as_override(saved[key])}"
        for key, value in fingerprint.items()
        if key in saved and saved[key] != value and key not in ("n_features", "n_actions")
    ]
    overrides = saved_overrides(path)
    saved_with = (
        "it was started with the overrides: " + (" ".join(overrides) or "(none)")
        if overrides is not None
        else "its job folder has no .hydra/overrides.yaml; the saved values are listed above"
    )
    raise CheckpointError(
        f"checkpoint {resolve_checkpoint(path)} does not match this configuration:\n  "
        + "\n  ".join(diffs)
        + f"\n{saved_with}\nresume with the same settings (only "
        + ", ".join(RESUMABLE[1:])
        + " may change), or start a new run without resume="
        + (f"\nto continue it with its own values, add: {' '.join(back)}" if back else "")
    )


def _as_override(value: Any) -> str:
    """A saved config value as a Hydra command-line value."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_as_override(v) for v in value) + "]"
    return str(value)


def verify(path: str | Path) -> bool:
    """A :class:`CheckpointError` unless every record of the checkpoint at ``path`` has its
    CRC-32 and their SHA-256 is the one saved with them; returns whether it holds a digest
    record (a format-1 file written before digests is checked by its CRCs only; a format-2
    file without one is refused by :func:`load_checkpoint`). A file that is not a zip (cut
    short, foreign) is left to ``torch.load``'s own error."""
    path = resolve_checkpoint(path)
    try:
        with zipfile.ZipFile(path) as archive:
            saved, digest = _records_digest(archive)
    except zipfile.BadZipFile as err:
        if "not a zip file" in str(err):
            return False  # cut short or foreign: torch.load says so
        why = f"a record fails its check ({err})"
    except (OSError, EOFError, ValueError) as err:
        why = f"its records cannot be read ({type(err).__name__}: {err})"
    else:
        if saved is None or saved == digest:
            return saved is not None
        why = f"its SHA-256 is {digest[:16]}…, not the {saved[:16]}… it was saved with"
    raise CheckpointError(
        f"checkpoint {path} is damaged: {why}; a byte changed after it was "
        f"written. {_last_good(path)}"
    )


def _verifies(path: Path) -> bool:
    try:
        verify(path)
    except CheckpointError:
        return False
    return True


def _last_good(path: Path) -> str:
    """Which copy to resume from instead of a damaged ``path``."""
    previous = path.with_name(PREVIOUS_NAME)
    if previous != path and _verifies(previous):
        return (
            f"The previous checkpoint, {previous}, verifies: resume={previous} goes on "
            "from there (the episodes after it are played again)"
        )
    return "No good copy is kept: start afresh without resume= (or restore the file)"


def load_checkpoint(
    path: str | Path,
    fingerprint: Mapping[str, Any] | None = None,
    defaults: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Load with ``weights_only=True`` (no code runs from the file) and check it fits this run.

    Args:
        path: the checkpoint file or its job folder.
        fingerprint: this run's :func:`config_fingerprint` (plus ``n_features``, ``n_actions``);
            any difference is a :class:`CheckpointError` naming it. None: no check.
        defaults: the schema defaults, for keys the saved run did not have yet.
    """
    path = resolve_checkpoint(path)
    has_digest = verify(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated or foreign files
        raise CheckpointError(
            f"checkpoint {path} is corrupt, cut short or not a torch-homing checkpoint "
            f"({type(err).__name__}: {err}). {_last_good(path)}"
        ) from err
    version = payload.get("format_version") if isinstance(payload, dict) else None
    if version not in FORMATS_READ:
        raise CheckpointError(
            f"checkpoint {path} has format version {version!r}, expected one of "
            f"{FORMATS_READ}: it was not written by this version of torch-homing"
        )
    if version >= 2 and not has_digest:
        raise CheckpointError(
            f"checkpoint {path} is damaged: its format ({version}) writes a digest record and "
            f"it has none, so a record was removed after it was written. {_last_good(path)}"
        )
    if fingerprint is not None:
        check_fingerprint(path, payload, fingerprint, defaults)
    return payload


def _to_safe(value: Any) -> Any:
    """numpy → torch so a checkpoint loads with ``weights_only=True``."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value.copy())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _to_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_to_safe(v) for v in value)
    return value


def get_states(envs: VectorEnv) -> list[Any]:
    """Every sub-env's full simulation state (``sim_state``), checkpoint-safe."""
    return [_to_safe(s) for s in envs.get_attr("sim_state")]


def set_states(envs: VectorEnv, states: list[Any]) -> None:
    """Restore :func:`get_states`; a ValueError where an env has no restorable state."""
    if len(states) != envs.num_envs:
        raise ValueError(f"checkpoint holds {len(states)} env states, this run has {envs.num_envs}")
    envs.set_attr("sim_state", list(states))

"""Files a run writes whole or not at all, and I/O errors that name their path and cause.

Every JSON and CSV file ``homing-train`` writes in one go (``results.json``, the evaluation's
files, a sample episode, ``episodes.csv`` when a run starts) is written beside its destination
as ``.<name>.<random>.tmp``, flushed to disk and renamed over it: a reader sees the old file or
the new one, never half of one. A writer killed mid-write leaves only such a temp file, which
:func:`remove_stale_temps` clears when the run folder's next writer starts.
"""

from __future__ import annotations

import csv
import errno
import io
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

TEMP_SUFFIX = ".tmp"
#: the causes an I/O error is named by (and ``homing-train`` exits with ``ExitCode.IO_ERROR``)
IO_ERRNOS = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "the file system is read-only",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "the path is a folder, not a file",
    errno.EIO: "the device reported an I/O error",
}


class RunIOError(OSError):
    """An I/O error of a run's files, with the path and a cause a person can act on."""

    def __str__(self) -> str:
        return describe_io_error(self)


def is_io_error(err: BaseException) -> bool:
    """Whether ``err`` is a disk or permission problem (not a bug, not bad input)."""
    return isinstance(err, OSError) and err.errno in IO_ERRNOS


def describe_io_error(err: OSError) -> str:
    """``cannot write <path>: the disk is full (ENOSPC: No space left on device)`` and a fix."""
    cause = IO_ERRNOS.get(err.errno, err.strerror or "an I/O error")
    code = errno.errorcode.get(err.errno, "?") if err.errno else "?"
    path = err.filename if err.filename is not None else "(the run folder)"
    fix = {
        errno.ENOSPC: "free space there, or set hydra.run.dir (hydra.sweep.dir) to another disk",
        errno.EDQUOT: "free space there, or set hydra.run.dir (hydra.sweep.dir) to another disk",
        errno.EROFS: "set hydra.run.dir (hydra.sweep.dir) to a writable folder",
    }.get(err.errno, "make the folder writable, or set hydra.run.dir (hydra.sweep.dir) to another")
    return f"cannot write {path}: {cause} ({code}: {err.strerror}); {fix}"


def named(err: OSError, path: str | Path) -> RunIOError:
    """``err`` as a :class:`RunIOError` naming ``path`` where it named none."""
    return RunIOError(err.errno, err.strerror, str(err.filename or path))


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temp file and a rename (see the module's docstring).

    Raises:
        RunIOError: the disk is full, the folder is read-only, ... (the path named).
    """
    path = Path(path)
    payload = data.encode() if isinstance(data, str) else data
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    except OSError as err:
        raise named(err, path) from err
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise named(err, path) from err
        raise
    return path


def write_csv_atomic(path: str | Path, columns: Sequence[str], rows: Iterable[dict]) -> Path:
    """A CSV table (a header of ``columns``, then ``rows``; other keys left out), atomically."""
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(columns), extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return write_atomic(path, text.getvalue())


def remove_stale_temps(
    folder: str | Path, subfolders: tuple[str, ...] = ("samples",)
) -> list[Path]:
    """Delete the temp files a killed writer left in ``folder`` (and its ``subfolders``).

    Call it only while holding the folder's lock (:mod:`.runlock`): a live writer's temp file
    is not stale.
    """
    removed = []
    for where in (Path(folder), *(Path(folder) / s for s in subfolders)):
        for tmp in where.glob(f".*{TEMP_SUFFIX}"):
            if tmp.is_file():
                tmp.unlink(missing_ok=True)
                removed.append(tmp)
    return removed

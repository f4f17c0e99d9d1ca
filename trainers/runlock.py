"""One writer per run folder: an OS file lock (``fcntl.flock``) on ``<run>/.lock``.

A run holds the lock for its whole life; the OS releases it on any exit, SIGKILL included, so a
stale lock cannot outlive its process. A second ``homing-train`` on the same folder (two
``resume=<dir>``, or a sweep restarted with ``resume=auto`` while the first still runs) is refused
with :class:`FolderBusy`, naming the holder's pid, and changes nothing in the folder.
"""

from __future__ import annotations

import fcntl
import os
import socket
from pathlib import Path

from torch_homing.trainers.atomic import named

LOCK_NAME = ".lock"


class FolderBusy(RuntimeError):
    """Another process holds the run folder's lock."""


def _holder(path: Path) -> str:
    try:
        text = path.read_text().strip()
    except OSError:
        text = ""
    return text or "an unknown process"


def _busy(folder: Path, path: Path) -> FolderBusy:
    return FolderBusy(
        f"run folder {folder} is in use by {_holder(path)}: one homing-train writes a folder at "
        "a time; wait for it to end (or stop it: it checkpoints on SIGTERM), then run this again"
    )


def check_free(folder: str | Path) -> None:
    """Raise :class:`FolderBusy` if a live process holds ``folder``'s lock; write nothing (a
    folder with no lock file yet is free)."""
    folder = Path(folder)
    path = folder / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return  # no lock file (or no folder): no run has held it
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise _busy(folder, path) from None
    finally:
        os.close(fd)  # (releases the probe's shared lock)


class RunLock:
    """``with RunLock(folder):`` — hold ``folder``'s lock, or raise :class:`FolderBusy`.

    The lock file records ``pid <n> on <host>`` of its holder and is left in place afterwards
    (deleting it would let a third process lock a file the second still holds).
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise named(err, self.path) from err
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _busy(self.folder, self.path) from None
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
        except OSError as err:
            self.__exit__()
            raise named(err, self.path) from err
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = None

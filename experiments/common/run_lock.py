"""An exclusive lock on a run folder, so that two commands never write one folder at the same time.

``<folder>/.lock`` is held with ``fcntl.flock`` for the life of the command and holds the owner's pid and host (empty
once released cleanly). The kernel drops a flock when its process ends in any way (exit, crash, kill -9), so a lock
left behind by a dead process is simply free: the next command takes it over and, finding the dead owner's line in
the file, says so in one line.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from pathlib import Path

from experiments.common.run_config import ConfigError

LOCK_NAME = ".lock"


class FolderLock:
    """Held lock on ``folder`` (created if missing). ``release()`` (or the end of the process) frees it."""

    def __init__(self, folder: Path, key: str = "run_dir", log=print):
        self.folder = Path(folder)
        self.created_folder = not self.folder.exists()
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / LOCK_NAME
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = self._read_owner()
            os.close(self._fd)
            self._fd = None
            raise ConfigError(
                f"{key}={str(folder)!r} is in use by another command ({owner}); allowed: another "
                f"{key}, or wait until that one ends"
            ) from None
        previous = self._read_owner()
        if previous:
            log(f"note: {key}={str(folder)!r} was locked by {previous}, which is no longer running; taking it over")
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%F %T')}".encode(), 0)

    def _read_owner(self) -> str:
        assert self._fd is not None  # called while the file is open
        try:
            return os.pread(self._fd, 200, 0).decode(errors="replace").strip()
        except OSError:
            return ""

    def release(self, remove_empty_folder: bool = False) -> None:
        """Frees the lock (an empty lock file means: released cleanly). The file itself stays: removing it would let
        a process that opened it just before take a lock on a file no one else sees. With ``remove_empty_folder``
        the folder is removed if this lock created it and nothing else was written there."""
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)
        finally:
            os.close(self._fd)  # closing the last descriptor frees the flock
            self._fd = None
        if remove_empty_folder and self.created_folder and [p.name for p in self.folder.iterdir()] == [LOCK_NAME]:
            self.path.unlink(missing_ok=True)
            try:
                self.folder.rmdir()
            except OSError:
                pass

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

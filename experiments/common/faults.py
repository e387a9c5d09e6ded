"""A full disk during training: recognised anywhere in an exception's chain, reported in one line with the space a
checkpoint needs, and the noise of orbax's abandoned background writes (asyncio / absl log records, tensorstore
callbacks into a closed event loop) dropped, so that the one line is all the user reads.

``install()`` puts the filters in place (the training command calls it; importing this module changes nothing).
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from ppo.logger import CorruptLog

MARKS = ("No space left on device", "RESOURCE_EXHAUSTED", "Event loop is closed")


class DiskFullNoise(logging.Filter):
    """Drops the log records of orbax's background writes failing on a full disk (asyncio's "Task exception was never
    retrieved", absl's errors): the command reports a full disk in its own one line."""

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and record.exc_info[1] is not None:
            text += f" {record.exc_info[1]!r}"
        return not any(mark in text for mark in MARKS)


_installed: list[bool] = []


def install() -> None:
    """The log filters on ``asyncio`` and ``absl`` and an unraisable hook that drops the same noise raised in
    tensorstore's callbacks (every other unraisable exception is printed as usual). Once per process."""
    if _installed:
        return
    _installed.append(True)
    for name in ("asyncio", "absl"):
        logging.getLogger(name).addFilter(DiskFullNoise())
    default = sys.unraisablehook

    def unraisable(info) -> None:
        if info.exc_value is not None and any(mark in repr(info.exc_value) for mark in MARKS):
            return
        default(info)

    sys.unraisablehook = unraisable


def is_disk_full(e: BaseException | None) -> bool:
    """ENOSPC anywhere in the exception's chain (orbax wraps the OSError) or its message."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, OSError) and e.errno == errno.ENOSPC or "No space left on device" in str(e):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def checkpoint_mib(run_dir: Path) -> float:
    """Size of the largest finished checkpoint step (the space the next one needs; 0 when none was written)."""
    sizes = [
        sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
        for p in (run_dir / "checkpoints").glob("*")
        if p.name.isdigit()
    ]
    return max(sizes, default=0) / 2**20


def disk_full_message(run_dir: Path) -> str:
    """The one line of a full disk: where, how much is free, what a checkpoint of this run needs."""
    free = shutil.disk_usage(run_dir).free / 2**20
    return (
        f"no space left on device in run_dir={str(run_dir)!r} ({free:.1f} MiB free; a checkpoint of this run needs "
        f"about {checkpoint_mib(run_dir):.1f} MiB); the checkpoints written before are kept"
    )


def exit_code(e: Exception, run_dir: Path, log: Callable[[str], None], command: str) -> int | None:
    """The exit code of a training run that raised ``e``, its one line logged: 2 for an unreadable log or no
    checkpoint that restores (bad input only the run finds), 1 for a full disk (a failure of the run, not of its
    input; as the command ``command`` itself the process exits at once: orbax's abandoned writes would print their
    tracebacks at the interpreter's exit); None for anything else (a bug: the caller raises it)."""
    if isinstance(e, (CorruptLog, FileNotFoundError)):
        log(f"error: {str(e).splitlines()[0]}")
        return 2
    if not is_disk_full(e):
        return None
    log(f"error: {disk_full_message(run_dir)}")
    if _is_main_command(command):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    return 1


def _is_main_command(command: str) -> bool:
    """This process is ``python -m <command>`` (not a sweep or a test calling it in-process)."""
    import experiments

    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return experiments.AS_COMMAND and spec is not None and spec.name == command

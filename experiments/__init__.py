import os as _os
import signal as _signal
import sys as _sys

# A command run as ``python -m experiments.<name>`` stops on Ctrl-C (SIGTERM) from its first instant with one line
# and exit 130 (143): until a command installs its own handler (the trainer's checkpointing stop), and after it
# restores it, this one ends the process at once. (Python's default, a KeyboardInterrupt, can land in a callback of
# JAX's garbage collection, where it is printed and swallowed, and the command goes on.) ``experiments.common.cli``
# sets the line for its command; imported as a library (``sys.argv[0]`` is not ``-m``), nothing is installed.
INTERRUPTED = ["interrupted"]
# every command (``python -m <name>``): each declares its keys once (``experiments.common.options``)
COMMANDS = tuple(
    f"experiments.{name}"
    for name in (
        "train", "brax_train", "evaluate", "export", "baseline", "compare_runs", "play", "render", "sweep",
        "paper.behaviour", "paper.claims", "paper.curves", "paper.noise", "paper.radial", "paper.table", "paper.walk",
        "bench.env", "bench.hang", "bench.kernel", "bench.exploration", "bench.physics", "bench.play", "bench.train",
        "bench.compile", "bench.slim_wheels",
    )
)  # fmt: skip
AS_COMMAND = _sys.argv[:1] == ["-m"]  # run as ``python -m experiments.<name>`` (not imported by a library or a test)


def _stop_now(signum, frame):  # the signal handler's signature
    _os.write(2, (INTERRUPTED[0] + "\n").encode())
    _os._exit(128 + signum)


if AS_COMMAND:
    for _signum in (_signal.SIGINT, _signal.SIGTERM):
        _signal.signal(_signum, _stop_now)
    # XLA's C++ log lines off (its "Very slow compile? If you want to file a bug ..." alarm after 2 min of a compile
    # reads like a crash report; the commands say themselves what compiles and how long it usually takes): 3 drops
    # C++ INFO, WARNING and ERROR lines, which XLA reads when JAX first loads it, so before any import of jax here.
    # Errors still reach the user as Python exceptions; a value of the user's own wins (0: every line).
    _os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")

from envs.quiet_mjx import import_mjx as _import_mjx  # noqa: E402 -- MJX without its "Failed to import warp" lines

_import_mjx()

"""The shared frame of every command (``run``): ``key=value`` arguments parsed by ``experiments.common.run_config``, bad
input reported in one line with exit code 2 before anything is written; and the helpers of the paper's commands
(``experiments.paper.*``) and the benchmarks (``experiments.bench.*``): an output folder, lists, CSV / PNG / JSON.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import ml_collections

import experiments
from experiments.common import models as model_lib
from experiments.common import options as opts
from experiments.common import run_config as cfg_lib
from experiments.common.run_config import ConfigError


def run(
    doc: str | None,
    options: type | tuple[type, ...],
    prepare: Callable[[ml_collections.ConfigDict], Any],
    execute: Callable[[ml_collections.ConfigDict, Any], int],
    argv: Sequence[str] | None = None,
    *,
    defaults: Callable[[], ml_collections.ConfigDict] | None = None,
    parse: Callable[[list[tuple[str, str]]], Any] | None = None,
    interrupted: str = "interrupted",
) -> int:
    """The frame of every command. ``options``: the command's declaration (``experiments.common.options``), or
    several; ``--help`` prints ``doc`` and each key with its default, meaning and what is allowed; the key=value pairs
    are applied to the declared defaults (``defaults()`` where the command scales them, e.g. training on a CPU; or
    ``parse(pairs)``, which returns the command's arguments) and every key is checked against its rule; then
    ``prepare(args)`` checks what no single key can say (raising ``ConfigError``) and writes nothing, and
    ``execute(args, prepared)`` does the work. A ``ConfigError`` anywhere is one line and exit code 2; Ctrl-C is the
    line ``interrupted`` and exit code 130."""
    argv = list(sys.argv[1:] if argv is None else argv)
    experiments.INTERRUPTED[0] = interrupted  # the line of a signal that stops the command outright
    declarations = options if isinstance(options, tuple) else (options,)
    get_defaults = defaults or (lambda: opts.defaults(declarations[0]))
    if any(a in ("-h", "--help") for a in argv):
        print(doc)
        print("keys (key=default  -- meaning [allowed]):")
        docs = {k: v for d in declarations for k, v in opts.docs(d).items()}
        for key, value in help_keys(get_defaults()):
            print(f"  {key}={value}" + (f"  -- {docs[key]}" if key in docs else ""))
        return 0
    try:
        pairs = cfg_lib.split_args(argv)
        args = parse(pairs) if parse is not None else parsed(declarations, pairs, get_defaults())
        check(declarations, args)
        prepared = prepare(args)
        return execute(args, prepared)  # a check that only the work can make (e.g. a model's sizes) ends it alike
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(interrupted, file=sys.stderr)
        return 130


def parsed(
    declarations: tuple[type, ...], pairs: Sequence[tuple[str, str]], defaults: ml_collections.ConfigDict
) -> ml_collections.ConfigDict:
    """``defaults`` with the ``key=value`` pairs applied, each parsed by its declared rule (``ConfigError`` for a
    value of the wrong type, naming the rule); ranges are ``check``'s."""
    declared_rules = {k: r for d in declarations for k, r in opts.rules(d).items()}
    return cfg_lib.apply_overrides(defaults, pairs, declared_rules)


def check(declarations: tuple[type, ...], args: ml_collections.ConfigDict) -> None:
    """Every declared key's rule (``ConfigError``, one line, for the first value outside its rule)."""
    try:
        for declaration in declarations:
            opts.check(declaration, args)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def as_pairs(args: Sequence[str], keys: dict[str, Any]) -> list[tuple[str, str]]:
    """A Python call's arguments as the command line's pairs: ``key=value`` strings, then keyword values
    (``config.typed``; ``env={"push.force": (900, 900)}`` by dotted name)."""
    pairs = cfg_lib.split_args(list(args))
    for key, value in keys.items():
        if key == "env" and isinstance(value, dict):
            pairs += [(f"env.{k}", cfg_lib.typed(v)) for k, v in value.items()]
        else:
            pairs.append((key, cfg_lib.typed(value)))
    return pairs


def help_keys(defaults: ml_collections.ConfigDict) -> list[tuple[str, str]]:
    """(key, default as typed on the command line) of every key, ``env.<option>`` last."""
    out = []
    for key, value in defaults.items():
        if key == "env":
            out.append(("env.<option>", "<value>"))
        elif isinstance(value, bool):
            out.append((key, str(value).lower()))
        elif isinstance(value, tuple):
            out.append((key, ",".join(str(v) for v in value)))
        else:
            out.append((key, str(value)))
    return out


def start(args: ml_collections.ConfigDict, out: Path) -> Path:
    """After ``prepare``: the compilation cache on, the output folder created."""
    cfg_lib.enable_compilation_cache(args.compilation_cache)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _require_writable(folder: Path, key: str, path: str) -> None:
    """Refuses ``key=path`` unless ``folder``, or the nearest folder above it that exists, lets a folder be made in
    it."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    writable = probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)
    if writable:  # os.access cannot see every case (/proc, read-only mounts): make and remove an empty folder
        try:
            os.rmdir(tempfile.mkdtemp(dir=probe))
        except OSError:
            writable = False
    if not writable:
        raise ConfigError(
            f"{key}={path!r} cannot be written ({probe} is not a writable folder); "
            "allowed: a path in a folder you can write"
        )


def out_dir(path: str, key: str = "out") -> Path:
    """The output folder (created by ``execute``, not here); it, or the nearest folder above it that exists, must be
    writable."""
    if not path:
        raise ConfigError(f"{key}=<folder> is required")
    target = Path(path).absolute()
    _require_writable(target, key, path)
    if target.exists() and not target.is_dir():
        raise ConfigError(f"{key}={path!r} is a file; allowed: a folder")
    return target


def out_file(path: str, key: str = "out") -> Path:
    """An output file (written by ``execute``, which creates its folder, not here): not a folder, and its folder, or
    the nearest one above it that exists, writable."""
    target = Path(path).absolute()
    if target.is_dir():
        raise ConfigError(f"{key}={path!r} is a folder; allowed: a file")
    _require_writable(target.parent, key, path)
    return target


def split_list(key: str, raw: object, allowed: Sequence[str] | None = None) -> list[str]:
    """``a,b,c`` -> ['a', 'b', 'c'] (at least one item, none empty: ``a,,b``, ``,a`` and ``a,`` are refused; each
    in ``allowed`` where given)."""
    items = [p.strip() for p in str(raw).split(",")]
    if not any(items):
        raise ConfigError(f"{key}={raw!r} is empty; allowed: a comma-separated list")
    if not all(items):
        raise ConfigError(f"{key}={raw!r} has an empty item; allowed: a comma-separated list, one item between commas")
    for item in items:
        if allowed is not None and item not in allowed:
            raise ConfigError(f"{key}: {item!r} is unknown; allowed: {', '.join(allowed)}")
    return items


def float_list(key: str, raw: str) -> list[float]:
    try:
        return [float(p) for p in split_list(key, raw)]
    except ValueError:
        raise ConfigError(f"{key}={raw!r} is not a comma-separated list of numbers") from None


def load_models(args: ml_collections.ConfigDict, key: str = "paths") -> list[model_lib.Model]:
    """The comma-separated ``paths`` (runs or ``baseline``), each with ``seed_index`` where it has several seeds."""
    return [model_lib.load(p, args.seed_index) for p in split_list(key, args[key])]


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def stored_evaluations(store: Path) -> dict[str, dict]:
    """The evaluations a command wrote to ``store`` (one JSON line each, by key); a line cut short by a killed
    process is left out (its evaluation is played again)."""
    done = {}
    for line in store.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and "key" in rec:
            done[rec["key"]] = rec
    return done


def append_evaluations(store: Path, records: list[dict]) -> None:
    """Appends ``records`` to ``store``, one JSON line each, on a line of their own after one a killed process cut
    short (``stored_evaluations`` leaves that one out)."""
    cut = store.is_file() and store.stat().st_size > 0 and not store.read_bytes().endswith(b"\n")
    with open(store, "a") as f:
        f.write(("\n" if cut else "") + "".join(json.dumps(r) + "\n" for r in records))


def emit(summary: dict[str, Any], out: Path | None = None, name: str = "summary.json") -> None:
    """One JSON line on stdout (and the same in ``out/name``)."""
    line = json.dumps(summary)
    if out is not None:
        (out / name).write_text(line + "\n")
    print(line)


def pyplot():
    """matplotlib with the Agg backend (no display needed); imported on first use: most commands never plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt

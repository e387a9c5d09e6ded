"""The realtime factor of ``experiments.play``: simulated over wall-clock seconds of its loop, without the window.

Usage::

    python -m experiments.bench.play [paths=baseline,policies/<name>] [scenarios=l1] [seconds=10]

For each path and scenario: ``experiments.play headless=true`` (one env, the training env's MJX step jitted on the
CPU, as fast as it plays, the compile excluded) with the scenario's push schedule off, so that every row plays the
same ``seconds`` without a fall; prints one row per run (the policy rate, the factor) and a JSON line. A window adds
its rendering on top (``experiments.play`` reports the factor of the windowed loop in its own JSON line).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import sys

import ml_collections

from experiments import play
from experiments.common import cli, options
from ppo.settings import names, setting


@dataclasses.dataclass(frozen=True)
class Options:
    paths: str = options.paths()
    scenarios: str = setting("l1", names(options.ROBOT), "the scenarios, one row each")
    seconds: float = setting(10.0, options.POSITIVE, "simulated seconds per row")


def defaults():
    return options.defaults(Options)


def prepare(args: ml_collections.ConfigDict):
    paths = cli.split_list("paths", args.paths)
    scenarios = cli.split_list("scenarios", args.scenarios)
    for path in paths:  # every path and scenario checked before the first compile
        for scenario in scenarios:
            play.prepare(play.cfg_lib.apply_overrides(play.defaults(), _argv(path, scenario, args.seconds)))
    return paths, scenarios


def _argv(path: str, scenario: str, seconds: float) -> list[tuple[str, str]]:
    return [("path", path), ("scenario", scenario), ("headless", "true"), ("seconds", str(seconds)),
            ("events", "0:schedule")]  # fmt: skip


def execute(args: ml_collections.ConfigDict, prepared) -> int:
    paths, scenarios = prepared
    rows = []
    print(f"{'path':<40} {'scenario':<8} {'policy Hz':>9} {'sim s':>6} {'wall s':>7} {'realtime x':>10}")
    for path in paths:
        for scenario in scenarios:
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                code = play.main([f"{k}={v}" for k, v in _argv(path, scenario, args.seconds)])
            if code != 0:
                return code
            r = json.loads(out.getvalue().strip().splitlines()[-1])
            hz = round(r["episode_length"] / r["episode_s"]) if r["episode_s"] else None
            rows.append({**{k: r[k] for k in ("path", "scenario", "sim_s", "wall_s", "realtime_factor")}, "hz": hz})
            print(
                f"{path:<40} {scenario:<8} {hz:>9} {r['sim_s']:>6.1f} {r['wall_s']:>7.2f} {r['realtime_factor']:>10.2f}"
            )
    print(json.dumps({"rows": rows}))
    return 0


def main(argv=None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())

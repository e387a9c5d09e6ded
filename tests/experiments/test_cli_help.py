"""Every experiment command lists its keys in --help, accepts each of them at its listed default, and is in the
README's Use table."""

import importlib
from pathlib import Path

import pytest

import experiments
from experiments.bench import env as bench_env
from experiments.bench import kernel as bench_kernel
from experiments.bench import physics as bench_physics
from experiments.bench import train as bench_train
from experiments.common import cli
from experiments.common import run_config as cfg_lib

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
COMMANDS = tuple(importlib.import_module(name) for name in experiments.COMMANDS)


@pytest.mark.parametrize("module", COMMANDS, ids=lambda m: m.__name__)
def test_help_lists_every_key_and_each_listed_default_is_accepted(module, capsys):
    assert module.main(["--help"]) == 0
    text = capsys.readouterr().out
    defaults = module.defaults()
    listed = cli.help_keys(defaults)
    for key, value in listed:
        assert f"  {key}={value}" in text
        if key != "env.<option>":
            parsed = cfg_lib.apply_overrides(defaults, [(key, value)])
            assert parsed[key] == defaults[key], key
    assert f"python -m {module.__name__}" in README


@pytest.mark.parametrize(
    "module, argv, needle",
    [
        (bench_kernel, ["batches=0"], "batches='0' is out of range"),
        (bench_physics, ["scenes=flat,moon"], "scenes='flat,moon' has 'moon', which is unknown"),
        (bench_env, ["scenario=toy"], "scenario='toy' is unknown; allowed: one of l1, l2, t1, walk, rotate"),
        (bench_train, ["sym_ratio=2"], "sym_ratio=2.0 is out of range"),
        (bench_train, ["envs=8,12", "num_minibatches=8"], "num_minibatches=8 does not divide envs=12"),
        (bench_train, ["--envs", "8"], "is not key=value"),
    ],
    ids=lambda v: getattr(v, "__name__", None),
)
def test_benchmarks_refuse_bad_input_in_one_line(module, argv, needle, capsys):
    assert module.main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and needle in err[0], err

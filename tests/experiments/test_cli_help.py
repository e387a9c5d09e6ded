"""Every experiment command lists its keys in --help, accepts each of them at its listed default, and is in the
README's Use table."""

from pathlib import Path

import pytest

from experiments import behaviour, cli, noise, radial, render, sweep, table, walk
from experiments import config as cfg_lib

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
COMMANDS = (behaviour, noise, radial, render, sweep, table, walk)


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

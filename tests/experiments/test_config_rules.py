"""Every range rule of ``experiments.common.config.RULES`` (the declarations of ``ppo.config``) rejects an
out-of-range value through the training CLI: exit 2, one line naming the key (generated from the table, so a new key
cannot skip it); nothing is written."""

import dataclasses

import pytest

from experiments import train as train_cli
from experiments.common import config as cfg_lib
from ppo.config import PPOConfig, RunOptions, anything, is_bool

CANDIDATES = (-1, 0, -0.5, 0.5, 1.5, 2**40, "zzz", "0,0", "", -2)


def _bad_value(key: str) -> str:
    """The first candidate of the key's type that its rule rejects."""
    ok, _ = cfg_lib.RULES[key]
    default = cfg_lib.default_config("cpu")[key]
    for raw in CANDIDATES:
        try:
            value = cfg_lib.parse_value(key, str(raw), default)
        except cfg_lib.ConfigError:
            continue
        if not ok(value):
            return str(raw)
    raise AssertionError(f"no candidate violates the rule of {key}")


# every rule that can reject a value its type allows (booleans and free strings are checked by parsing alone)
CHECKED = sorted(key for key, (ok, _) in cfg_lib.RULES.items() if ok not in (anything, is_bool))


@pytest.mark.parametrize("key", CHECKED)
def test_each_rule_rejects_an_out_of_range_value(key, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    raw = _bad_value(key)
    assert train_cli.main([f"{key}={raw}", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key}=" in err, err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("key", CHECKED)
def test_the_dataclass_refuses_the_same_values(key):
    """PPOConfig and RunOptions check their own fields with the same rule (a library user gets the CLI's message)."""
    value = cfg_lib.parse_value(key, _bad_value(key), cfg_lib.default_config("cpu")[key])
    cls = PPOConfig if key in {f.name for f in dataclasses.fields(PPOConfig)} else RunOptions
    with pytest.raises(ValueError, match=f"^{key}="):
        cls(**{key: value})


def test_a_config_saved_without_some_keys_reads_back_with_a_note(capsys):
    """A config.json that lacks keys (written by an older version) keeps its own values and takes the defaults for
    the rest, naming them in one line."""
    config = cfg_lib.from_saved({"scenario": "l2", "learning_rate": 1e-4, "hidden_sizes": [32]}, backend="cpu")
    assert (config.scenario, config.learning_rate, config.hidden_sizes) == ("l2", 1e-4, (32,))
    assert config.mirror_logprob == cfg_lib.default_config("cpu").mirror_logprob
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    missing = err[0].split(" has no ")[1].split(";")[0].split(", ")
    assert "mirror_logprob" in missing and not {"scenario", "learning_rate", "hidden_sizes"} & set(missing)


def test_a_saved_configs_action_repeat_defaults_to_the_papers_200_hz():
    assert cfg_lib.saved_action_repeat({"env": {"action_repeat": 4, "obs_noise": 1.2}}) == 4
    assert cfg_lib.saved_action_repeat({"env": {}}) == cfg_lib.saved_action_repeat({}) == 1

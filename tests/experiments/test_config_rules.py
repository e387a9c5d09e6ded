"""Every range rule of ``experiments.common.config.RULES`` rejects an out-of-range value through the training CLI: exit 2,
one line naming the key (generated from the table, so a new key cannot skip it); nothing is written."""

import pytest

from experiments.common import config as cfg_lib
from experiments import train as train_cli
from ppo import train as _train

CANDIDATES = (-1, 0, -0.5, 0.5, 1.5, 2**40, "zzz", "0,0", "")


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


@pytest.mark.parametrize("key", sorted(cfg_lib.RULES))
def test_each_rule_rejects_an_out_of_range_value(key, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    raw = _bad_value(key)
    assert train_cli.main([f"{key}={raw}", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{key}=" in err, err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("key", sorted(_train.FIELD_RULES))
def test_the_dataclass_refuses_the_same_values(key):
    """PPOConfig checks its own fields with the same table (a library user gets the CLI's message)."""
    value = cfg_lib.parse_value(key, _bad_value(key), cfg_lib.default_config("cpu")[key])
    with pytest.raises(ValueError, match=f"^{key}="):
        _train.PPOConfig(**{key: value})


def test_a_config_saved_under_the_old_key_names_reads_back():
    """Runs saved before the CLI used PPOConfig's field names (``lr``, ``lr_end``, ``minibatches``, ``epochs``)
    resume and evaluate with those values, and a run saved before ``mirror_logprob`` existed gets the value it
    trained with."""
    old = {"scenario": "l1", "lr": 1e-4, "lr_end": 2e-5, "minibatches": 2, "epochs": 3, "num_envs": 16}
    config = cfg_lib.from_saved(old, backend="cpu")
    assert (config.learning_rate, config.final_learning_rate, config.num_minibatches, config.num_epochs) == (
        1e-4, 2e-5, 2, 3)
    assert config.mirror_logprob == cfg_lib.LEGACY_VALUES["mirror_logprob"]
    ppo = cfg_lib.ppo_config(config)
    assert (ppo.learning_rate, ppo.num_minibatches, ppo.num_epochs, ppo.num_envs) == (1e-4, 2, 3, 16)
    assert not {"lr", "lr_end", "minibatches", "epochs"} & set(config.keys())

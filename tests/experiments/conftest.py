"""``toy_registry``: ``envs.registry`` replaced by the PPO tests' point-mass scenarios (``toy``, ``toy_nan``) and the
working directory moved to a fresh tmp dir, so the CLIs train in seconds."""

import sys
import types
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ppo"))
import toy_env  # noqa: E402


@pytest.fixture
def toy_registry(monkeypatch, tmp_path):
    registry = types.ModuleType("envs.registry")
    registry.SCENARIOS = toy_env.ToyRegistry.SCENARIOS
    registry.make_env = toy_env.ToyRegistry.make_env
    monkeypatch.setitem(sys.modules, "envs.registry", registry)
    monkeypatch.chdir(tmp_path)
    return tmp_path

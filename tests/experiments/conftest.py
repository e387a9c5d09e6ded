"""``workdir``: the working directory moved to a fresh tmp dir, so that a CLI's default outputs (``runs/...``,
``results/...``) land there; the CLI tests train the ``toy`` scenario (``envs.toy``) in seconds."""

import pytest


@pytest.fixture
def workdir(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    return tmp_path

"""Shared fixtures: every test gets its own runs dir, so nothing touches ./runs."""

from __future__ import annotations

import pytest
from outputs_runs import copy_runs


@pytest.fixture(autouse=True)
def isolated_runs_dir(tmp_path, monkeypatch):
    runs = tmp_path / "runs"
    monkeypatch.setenv("V2F_RUNS_DIR", str(runs))
    return runs


@pytest.fixture
def runs(tmp_path_factory, isolated_runs_dir):
    """A private copy of the tiny trained toy runs: (runs dir, PPO_CCS id, PPO id)."""
    return copy_runs(tmp_path_factory, isolated_runs_dir)

"""Shared fixtures: every test gets its own runs dir, so nothing touches ./runs.

``V2F_MODULE_REPORT=1 pytest -m "not slow"`` ends with the v2f_cli modules none of
whose functions the selected tests ran in this process (see ``module_report.py``).
"""

from __future__ import annotations

import os

import pytest
from outputs_runs import copy_runs

if os.environ.get("V2F_MODULE_REPORT"):
    pytest_plugins = ["module_report"]


@pytest.fixture(autouse=True)
def isolated_runs_dir(tmp_path, monkeypatch):
    runs = tmp_path / "runs"
    monkeypatch.setenv("V2F_RUNS_DIR", str(runs))
    return runs


@pytest.fixture
def runs(tmp_path_factory, isolated_runs_dir):
    """A private copy of the tiny trained toy runs: (runs dir, PPO_CCS id, PPO id)."""
    return copy_runs(tmp_path_factory, isolated_runs_dir)

"""Shared fixtures: every test gets its own runs dir, so nothing touches ./runs."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def isolated_runs_dir(tmp_path, monkeypatch):
    runs = tmp_path / "runs"
    monkeypatch.setenv("V2F_RUNS_DIR", str(runs))
    return runs

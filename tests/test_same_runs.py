"""bench.same_runs: two runs of one seed hold the same snapshots; another seed's do not,
and the snapshots that moved are named."""

from __future__ import annotations

import shutil

import torch
from learner_helpers import TINY, train

from bench.same_runs import compare_runs
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint
from v2f_cli.registry.schema import SNAPSHOT


def test_a_seed_repeats_and_a_moved_snapshot_is_named(tmp_path):
    first, _, _ = train(TINY, tmp_path / "a")
    again, _, _ = train(TINY, tmp_path / "b")
    other, _, _ = train(TINY | {"seed": 1}, tmp_path / "c")
    same = compare_runs(first.path, again.path)
    assert same["same_snapshots"] and same["same_summary"] and same["snapshots"] > 1
    assert not compare_runs(first.path, other.path)["same_snapshots"]
    # one weight of one snapshot nudged by a float's last bit
    copy = tmp_path / "copy"
    shutil.copytree(again.path, copy)
    path = copy / "policies" / "final.pt"
    tensors, meta = load_checkpoint(path, SNAPSHOT)
    name = next(iter(tensors["model"]))
    tensors["model"][name] = torch.nextafter(tensors["model"][name], torch.tensor(1e9))
    save_checkpoint(path, tensors, meta, SNAPSHOT)
    moved = compare_runs(first.path, copy)
    assert not moved["same_snapshots"] and moved["different"] == ["final.pt"]
    assert moved["same_summary"]

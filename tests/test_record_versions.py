"""One era of records: run.json, checkpoints, snapshots and sweep records carry a
schema version; one of another version (or of none) is refused in one line that names
both versions and what to do, never read as if it were today's."""

from __future__ import annotations

import json

import pytest
import torch
from learner_helpers import TINY, train
from outputs_runs import one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.errors import UserError
from v2f_cli.learn.trainer_state import TrainerState, load_trainer_checkpoint
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint
from v2f_cli.registry.schema import CHECKPOINT, RUN_RECORD, SNAPSHOT, SWEEP_RECORD

runner = CliRunner()
NONE = "none (written before records had one)"  # how a refusal shows no version


def set_json_version(path, version) -> None:
    """Rewrite a JSON record as another v2f would have: with ``version`` (None: none)."""
    data = json.loads(path.read_text())
    del data["schema_version"]
    if version is not None:
        data["schema_version"] = version
    path.write_text(json.dumps(data))


def set_blob_version(path, version) -> None:
    """Rewrite a checkpoint or snapshot file with ``version`` (None: without one)."""
    blob = torch.load(path, weights_only=True)
    del blob["schema_version"]
    if version is not None:
        blob["schema_version"] = version
    torch.save(blob, path)


def refusal(line: str, kind, found: str) -> None:
    """The one line names the version found, the one this v2f reads, and the remedy."""
    assert f"is a {kind.name} of schema version {found};" in line, line
    assert f"this v2f reads version {kind.version}: {kind.remedy}" in line, line


def test_every_kind_is_written_with_its_version(runs):
    root, ccs, _ = runs
    run = root / ccs
    assert json.loads((run / "run.json").read_text())["schema_version"] == RUN_RECORD.version
    for path, kind in [(run / "checkpoints" / "last.pt", CHECKPOINT)] + [
        (p, SNAPSHOT) for p in (run / "policies").glob("*.pt")
    ]:
        assert torch.load(path, weights_only=True)["schema_version"] == kind.version


@pytest.mark.parametrize(
    ("version", "shown"), [(None, NONE), (RUN_RECORD.version + 1, str(RUN_RECORD.version + 1))]
)
def test_eval_explain_and_show_refuse_a_run_record_of_another_version(runs, version, shown):
    root, ccs, _ = runs
    set_json_version(root / ccs / "run.json", version)
    for command in (["eval", ccs], ["explain", ccs], ["ccs", ccs], ["runs", "show", ccs]):
        line = one_error_line(runner.invoke(app, command))
        assert str(root / ccs / "run.json") in line
        refusal(line, RUN_RECORD, shown)


def test_runs_list_shows_a_run_of_another_version_as_one_warning(runs):
    root, ccs, ppo = runs
    set_json_version(root / ccs / "run.json", None)
    result = runner.invoke(app, ["runs", "list"])
    assert result.exit_code == 0, result.output
    assert ppo in result.stdout and ccs not in result.stdout
    (warning,) = result.stderr.strip().splitlines()
    assert warning.startswith("warning: ") and str(root / ccs / "run.json") in warning
    refusal(warning, RUN_RECORD, NONE)
    listed = json.loads(runner.invoke(app, ["runs", "list", "--format", "json"]).stdout)
    assert [r["id"] for r in listed] == [ppo]
    set_json_version(root / ppo / "run.json", None)  # nothing left to read
    assert "No runs this v2f can read" in runner.invoke(app, ["runs", "list"]).stdout


def test_compare_warns_of_a_run_it_cannot_read_and_compares_the_rest(runs):
    root, ccs, ppo = runs
    set_json_version(root / ccs / "run.json", None)
    result = runner.invoke(app, ["compare", "--format", "json"])
    assert result.exit_code == 0, result.output
    assert [[r["run"] for r in c["runs"]] for c in json.loads(result.stdout)["columns"]] == [[ppo]]
    (warning,) = result.stderr.strip().splitlines()
    assert warning.startswith("warning: ") and str(root / ccs / "run.json") in warning


def test_eval_refuses_a_snapshot_of_another_version(runs):
    root, ccs, _ = runs
    path = root / ccs / "policies" / "final.pt"
    set_blob_version(path, None)
    line = one_error_line(runner.invoke(app, ["eval", ccs, "--policy", "final"]))
    assert str(path) in line
    refusal(line, SNAPSHOT, NONE)


@pytest.fixture
def stopped(tmp_path):
    """A toy run stopped after 3 iterations, to resume."""
    folder, _, result = train(TINY, tmp_path / "runs", stop_after=3)
    assert result.status == "interrupted"
    return folder


def resume(folder):
    return runner.invoke(app, ["train", "--resume", str(folder.path)])


def test_resume_refuses_a_run_record_of_another_version(stopped):
    set_json_version(stopped.record_path, None)
    refusal(one_error_line(resume(stopped)), RUN_RECORD, NONE)


@pytest.mark.parametrize(
    ("version", "shown"), [(None, NONE), (CHECKPOINT.version + 1, str(CHECKPOINT.version + 1))]
)
def test_resume_refuses_a_checkpoint_of_another_version(stopped, version, shown):
    set_blob_version(stopped.last_checkpoint, version)
    line = one_error_line(resume(stopped))
    assert str(stopped.last_checkpoint) in line
    refusal(line, CHECKPOINT, shown)


def test_resume_refuses_a_trainer_state_that_is_not_whole(stopped):
    """No field is filled in: a state without one, or with one it does not know, is
    refused (a checkpoint of today's version always has them all)."""
    tensors, meta = load_checkpoint(stopped.last_checkpoint, CHECKPOINT)
    assert set(meta) == set(TrainerState.model_fields)
    for broken, field in [
        ({k: v for k, v in meta.items() if k != "waiting"}, "waiting"),
        (meta | {"picker": meta["schedule"]}, "picker"),
    ]:
        save_checkpoint(stopped.last_checkpoint, tensors, broken, CHECKPOINT)
        line = one_error_line(resume(stopped))
        assert "holds no trainer state this v2f reads" in line and f"({field}:" in line


def test_a_trainer_state_round_trips_whole(stopped):
    """What restore reads is what the checkpoint holds, typed (the waiting part-way
    policies and the ranking as models, not dicts)."""
    _, meta = load_checkpoint(stopped.last_checkpoint, CHECKPOINT)
    _, state = load_trainer_checkpoint(stopped.last_checkpoint)
    assert state.model_dump() == meta and state.iteration == 3


def test_a_sweep_record_of_another_version_is_refused(tmp_path):
    from v2f_cli.sweep.record import load_record, open_or_create, record_path
    from v2f_cli.sweep.spec import load_spec

    spec_file = tmp_path / "toy.toml"
    spec_file.write_text('envs = ["toy"]\nseeds = [0]\nsteps = 512\n[[methods]]\nalgo = "ppo"\n')
    runs = tmp_path / "runs"
    record = open_or_create(runs, load_spec(spec_file))
    path = record_path(runs, record.id)
    assert load_record(path).schema_version == SWEEP_RECORD.version
    set_json_version(path, None)
    with pytest.raises(UserError) as err:
        load_record(path)
    refusal(str(err.value), SWEEP_RECORD, NONE)
    result = runner.invoke(app, ["sweep", "list", "--runs-dir", str(runs)])
    assert result.exit_code == 0 and record.id not in result.stdout
    refusal(result.stderr.strip(), SWEEP_RECORD, NONE)
    line = one_error_line(runner.invoke(app, ["sweep", "show", record.id, "--runs-dir", str(runs)]))
    refusal(line, SWEEP_RECORD, NONE)

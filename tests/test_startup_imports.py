"""The command line starts without the heavy stack: importing v2f_cli.cli, and running
the commands that only read (help, envs, the registry), loads neither torch nor
Gymnasium nor MuJoCo (nor scipy or matplotlib). Each check runs in a fresh Python
process, because this test session has long imported all of them."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from v2f_cli.registry.runs import create_run

HEAVY = ["torch", "gymnasium", "mujoco", "scipy", "matplotlib"]
MARK = "LOADED-MODULES "

RUN_COMMAND = f"""
import json, sys
sys.argv = ["v2f", *json.loads(sys.argv[1])]
import v2f_cli.cli
try:
    v2f_cli.cli.main()
except SystemExit as exit:
    code = exit.code
else:
    code = 0
loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}))
print("\\n{MARK}" + json.dumps({{"code": code, "loaded": loaded}}))
"""


def loaded_by(code: str, *args: str) -> dict:
    """Run ``code`` in a fresh interpreter; its last line says what it loaded."""
    out = subprocess.run(
        [sys.executable, "-c", code, json.dumps(list(args))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith(MARK), out.stdout
    return json.loads(last[len(MARK) :])


def test_the_check_can_fail():
    """The same probe sees torch when a command does import it."""
    probe = RUN_COMMAND.replace("import v2f_cli.cli", "import v2f_cli.cli, torch")
    assert "torch" in loaded_by(probe, "--version")["loaded"]


def test_importing_the_cli_loads_no_heavy_module():
    code = (
        "import sys, json, v2f_cli.cli\n"
        f"print({MARK!r} + json.dumps({{'code': 0, 'loaded': "
        f"sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))}}))"
    )
    assert loaded_by(code)["loaded"] == []


@pytest.mark.parametrize(
    "args",
    [["--help"], ["envs"], ["envs", "--format", "json"], ["train", "--help"], ["ccs", "--help"]],
)
def test_read_only_commands_load_no_heavy_module(args):
    result = loaded_by(RUN_COMMAND, *args)
    assert result["code"] in (0, None)
    assert result["loaded"] == []


def test_registry_commands_load_no_heavy_module(tmp_path):
    runs = tmp_path / "runs"
    empty = loaded_by(RUN_COMMAND, "runs", "list", "--runs-dir", str(runs))
    assert empty["code"] in (0, None) and empty["loaded"] == []
    folder, record = create_run(
        runs, {"env": "toy", "algo": "ppo-ccs", "label": "PPO_CCS", "seed": 0, "config": {}}
    )
    for args in (["runs", "list"], ["runs", "show", record.id]):
        result = loaded_by(RUN_COMMAND, *args, "--runs-dir", str(runs))
        assert result["code"] in (0, None) and result["loaded"] == [], args


def test_print_config_loads_no_heavy_module():
    result = loaded_by(RUN_COMMAND, "train", "ant", "--steps", "5000", "--print-config")
    assert result["code"] in (0, None) and result["loaded"] == []

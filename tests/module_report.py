"""Which v2f_cli modules a test selection exercises: a pytest plugin, loaded by
conftest.py when ``V2F_MODULE_REPORT`` is set (coverage.py is not a dependency).

A module counts as exercised when a function or method defined in it ran while the
tests ran, in this process: importing it (collection imports every test file's
imports, slow ones included) or running its top-level code does not count, and
neither do subprocesses (``python -m v2f_cli``). The report names the modules left
over; ``make test`` is meant to leave none that define a function.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import pytest

import v2f_cli

PACKAGE = Path(v2f_cli.__file__).parent
TOP_LEVEL = "<module>"
ran: set[str] = set()


def _record(frame, event, arg):
    """A global trace function: notes the file of each function called, and asks for
    no line events (returning None keeps the cost to one call per function call)."""
    code = frame.f_code
    if code.co_name != TOP_LEVEL and code.co_filename.startswith(str(PACKAGE)):
        ran.add(code.co_filename)


def all_modules() -> dict[str, str]:
    """Every module file of the package, by its dotted name."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        found[str(path)] = ".".join(parts).removesuffix(".__init__")
    return found


def defines_a_function(path: str) -> bool:
    text = Path(path).read_text()
    return "def " in text


@pytest.hookimpl(wrapper=True)
def pytest_runtestloop(session):
    threading.settrace(_record)
    sys.settrace(_record)
    try:
        return (yield)
    finally:
        sys.settrace(None)
        threading.settrace(None)


def pytest_terminal_summary(terminalreporter):
    modules = all_modules()
    missed = [name for path, name in modules.items() if path not in ran]
    with_code = [
        name for path, name in modules.items() if path not in ran and defines_a_function(path)
    ]
    write = terminalreporter.write_line
    terminalreporter.section("v2f_cli modules")
    write(f"{len(modules) - len(missed)} of {len(modules)} modules ran a function in-process")
    write("never ran a function, though they define one: " + (", ".join(with_code) or "none"))
    others = sorted(set(missed) - set(with_code))
    write("define no function (constants, classes, re-exports): " + (", ".join(others) or "none"))

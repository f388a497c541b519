"""The MCAP run log: typed round trip, schema per channel, and crash recovery."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from mcap.reader import make_reader

from v2f_cli.errors import UserError
from v2f_cli.registry.mcap_log import Record, RunLogWriter, read_log


class Point(Record):
    x: float
    names: list[str]


class Other(Record):
    y: int


def test_round_trip_and_schemas(tmp_path):
    path = tmp_path / "log.mcap"
    with RunLogWriter(path) as log:
        for i in range(5):
            log.write("/point", Point(step=i * 10, x=i / 3, names=["a", "b"]))
        log.write("/other", Other(step=60, y=7))
    got = list(read_log(path))
    assert [(m.topic, m.step) for m in got] == [("/point", i * 10) for i in range(5)] + [
        ("/other", 60)
    ]
    assert got[1].data == {"step": 10, "x": 1 / 3, "names": ["a", "b"]}
    assert [m.step for m in read_log(path, ["/other"])] == [60]
    # A finished file is a normal indexed MCAP with a JSON Schema per channel (what Foxglove reads).
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: json.loads(s.data) for s in summary.schemas.values()}
    assert set(schemas) == {"Point", "Other"}
    assert schemas["Point"]["properties"]["step"]["type"] == "integer"
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}
    assert summary.statistics.message_count == 6


def test_topic_type_cannot_change(tmp_path):
    with RunLogWriter(tmp_path / "log.mcap") as log:
        log.write("/t", Other(step=0, y=1))
        with pytest.raises(TypeError, match="carries Other"):
            log.write("/t", Point(step=1, x=0.0, names=[]))


def test_close_is_idempotent(tmp_path):
    log = RunLogWriter(tmp_path / "log.mcap")
    log.close()
    log.close()


def test_every_truncation_point_reads_what_came_before(tmp_path):
    path = tmp_path / "log.mcap"
    log = RunLogWriter(path)
    for i in range(30):
        log.write("/t", Other(step=i, y=i))
        if i % 3 == 2:
            log.flush()
    data = path.read_bytes()
    previous = 0
    for cut in range(0, len(data) + 1, 7):
        (tmp_path / "cut.mcap").write_bytes(data[:cut])
        n = len(list(read_log(tmp_path / "cut.mcap")))
        assert n >= previous  # more bytes never lose records
        previous = n
    assert previous == 30
    log.close()


def test_corruption_in_the_middle_is_reported(tmp_path):
    path = tmp_path / "log.mcap"
    with RunLogWriter(path) as log:
        for i in range(200):
            log.write("/t", Point(step=i, x=float(i), names=["x" * 50]))
            if i % 20 == 0:
                log.flush()
    data = bytearray(path.read_bytes())
    data[200:260] = b"\xff" * 60
    path.write_bytes(bytes(data))
    with pytest.raises(UserError, match="corrupt"):
        list(read_log(path))


def test_missing_log_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="no run log"):
        list(read_log(tmp_path / "nope.mcap"))


CHILD = textwrap.dedent(
    """
    import sys, time
    from v2f_cli.registry.mcap_log import Record, RunLogWriter

    class Tick(Record):
        t: float

    log = RunLogWriter(sys.argv[1], flush_seconds=0.2)
    i = 0
    while True:
        log.write("/tick", Tick(step=i, t=time.time()))
        print(i, flush=True)
        i += 1
        time.sleep(0.005)
    """
)


def test_sigkill_loses_at_most_the_last_seconds(tmp_path):
    path = tmp_path / "log.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True
    )
    written = -1
    deadline = time.monotonic() + 30
    # Let it write for a while (past several flush periods), then kill without warning.
    start = None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        written = int(line)
        if start is None:
            start = time.monotonic()
        if time.monotonic() - start > 1.5:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for line in proc.stdout:  # what it printed before dying
        written = int(line)
    steps = [m.step for m in read_log(path)]
    assert written > 100
    assert steps == list(range(len(steps)))  # a prefix, in order, nothing garbled
    lost_seconds = (written - steps[-1]) * 0.005
    assert steps[-1] > 0 and lost_seconds < 1.0, (written, steps[-1])

"""The MCAP run log: typed round trip, schema per channel, and crash recovery."""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from v2f_cli.errors import UserError
from v2f_cli.registry.mcap_log import Record, RunLogWriter, append_to_log, read_log


class Point(Record):
    x: float
    names: list[str]


class Other(Record):
    y: int


class UnchunkedWriter(RunLogWriter):
    """The layout an mcap without ``Writer.flush()`` gets: every record straight to the file."""

    chunked = False


needs_flush = pytest.mark.skipif(
    not RunLogWriter.chunked, reason="this mcap has no Writer.flush(): the log writes unchunked"
)
LAYOUTS = [pytest.param(RunLogWriter, id="chunked", marks=needs_flush), UnchunkedWriter]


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


@pytest.mark.parametrize("writer_cls", LAYOUTS)
def test_every_truncation_point_reads_what_came_before(tmp_path, writer_cls):
    path = tmp_path / "log.mcap"
    log = writer_cls(path)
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


def _stream_messages(data: bytes) -> list[Message]:
    """The messages mcap's StreamReader returns from ``data`` before it stops at a cut."""
    out = []
    try:
        for record in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(record, Message):
                out.append(record)
    except Exception:  # a record cut short: what came before is the answer
        pass
    return out


@pytest.mark.parametrize("writer_cls", LAYOUTS)
def test_mcap_readers_read_the_log(tmp_path, writer_cls):
    """mcap's own readers, not only ours: the indexed reader reads a finished log,
    the stream reader every flushed message of a log cut where a kill would cut it."""
    path = tmp_path / "log.mcap"
    log = writer_cls(path, flush_seconds=1e9)
    flushed = None
    for i in range(40):
        log.write("/point", Point(step=i, x=i / 7, names=["n" * (i % 5)]))
        if i % 2:
            log.write("/other", Other(step=i, y=-i))
        if i == 29:
            log.flush()
            flushed = path.read_bytes()  # what a SIGKILL right now would leave
    log.close()

    with open(path, "rb") as f:
        reader = make_reader(f)
        got = [(c.topic, s.name, json.loads(m.data)["step"]) for s, c, m in reader.iter_messages()]
        summary = reader.get_summary()
    points = [("/point", "Point", i) for i in range(40)]
    others = [("/other", "Other", i) for i in range(1, 40, 2)]
    assert sorted(got, key=lambda t: (t[0], t[2])) == sorted(others + points)
    assert summary.statistics.message_count == 60
    if writer_cls.chunked:  # compressed chunks, as every log before this writer
        assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    else:
        assert not summary.chunk_indexes

    # Up to the flush (30 points, 15 others), whatever follows is lost or cut off.
    assert len(_stream_messages(flushed)) == 45
    for cut in (len(flushed) - 1, len(flushed) - 9, len(flushed) // 2):
        assert len(_stream_messages(flushed[:cut])) <= 45
    assert [m.step for m in read_log(tmp_path / "log.mcap", ["/point"])] == list(range(40))


def _old_log(path, n: int, *, finish: bool = True) -> bytes:
    """A log as v2f wrote it before: mcap's chunked zstd writer, chunks ended by size."""
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=2048, compression=CompressionType.ZSTD)
        writer.start(profile="v2f", library="v2f")
        channels = {}
        for model, topic in ((Point, "/point"), (Other, "/other")):
            schema = writer.register_schema(
                name=model.__name__,
                encoding="jsonschema",
                data=json.dumps(model.model_json_schema()).encode(),
            )
            channels[topic] = writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema
            )
        for i in range(n):
            topic, record = (
                ("/point", Point(step=i, x=i, names=["x" * 40]))
                if i % 3
                else (
                    "/other",
                    Other(step=i, y=i),
                )
            )
            writer.add_message(
                channels[topic],
                log_time=1000 + i,
                publish_time=1000 + i,
                data=record.model_dump_json().encode(),
                sequence=i + 1,
            )
        if finish:
            writer.finish()
        f.flush()
    return path.read_bytes()


def test_logs_written_before_the_change_read_copy_and_append(tmp_path):
    old = tmp_path / "old.mcap"
    _old_log(old, 300)
    assert [m.step for m in read_log(old)] == list(range(300))

    # copy_from (resume's path), then typed writes to a copied topic reuse its channel.
    copy = tmp_path / "copy.mcap"
    with RunLogWriter(copy) as log:
        log.copy_from(old, keep=lambda topic, step: step < 200)
        log.write("/point", Point(step=200, x=0.0, names=[]))
    got = list(read_log(copy))
    assert [m.step for m in got] == list(range(201))
    assert [m.log_time for m in got[:200]] == [1000 + i for i in range(200)]
    with open(copy, "rb") as f:
        assert make_reader(f).get_summary().statistics.channel_count == 2

    # append_to_log (v2f eval's path) on the old file itself.
    append_to_log(old, [("/other", Other(step=300, y=1)), ("/eval", Other(step=300, y=2))])
    got = list(read_log(old))
    assert [m.step for m in got] == list(range(301)) + [300]
    assert [m.topic for m in got[-2:]] == ["/other", "/eval"]
    with open(old, "rb") as f:
        assert len(list(make_reader(f).iter_messages())) == 302

    # An old log cut by a kill (no summary, the last chunk cut short) reads and copies too.
    cut = tmp_path / "cut.mcap"
    data = _old_log(tmp_path / "unfinished.mcap", 300, finish=False)
    cut.write_bytes(data[: len(data) - 100])
    steps = [m.step for m in read_log(cut)]
    assert 0 < len(steps) < 300 and steps == list(range(len(steps)))
    with RunLogWriter(tmp_path / "from_cut.mcap") as log:
        log.copy_from(cut)
    assert [m.step for m in read_log(tmp_path / "from_cut.mcap")] == steps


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

    path, mode, layout = sys.argv[1:]
    RunLogWriter.chunked = layout == "chunked"
    # timer: the writer's own flush every 0.2 s; every: flush() after each write;
    # never: no flush at all, so what reaches the file is what mcap writes by itself.
    log = RunLogWriter(path, flush_seconds=0.2 if mode == "timer" else 1e9)
    i = 0
    while True:
        log.write("/tick", Tick(step=i, t=time.time()))
        if mode == "every":
            log.flush()
        print(i, flush=True)
        i += 1
        time.sleep(0.005)
    """
)


def _kill_while_writing(path, mode: str, layout: str, seconds: float) -> tuple[int, list[int]]:
    """Run a writer for ``seconds`` of writing, SIGKILL it, and read its log back:
    the last step it printed (after writing it) and the steps the log holds."""
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), mode, layout], stdout=subprocess.PIPE, text=True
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
        if time.monotonic() - start > seconds:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for line in proc.stdout:  # what it printed before dying
        written = int(line)
    steps = [m.step for m in read_log(path)]
    assert steps == list(range(len(steps)))  # a prefix, in order, nothing garbled
    return written, steps


@pytest.mark.parametrize("layout", [pytest.param("chunked", marks=needs_flush), "unchunked"])
def test_sigkill_loses_at_most_the_last_seconds(tmp_path, layout):
    written, steps = _kill_while_writing(tmp_path / "log.mcap", "timer", layout, 1.5)
    assert written > 100
    lost_seconds = (written - steps[-1]) * 0.005
    assert steps[-1] > 0 and lost_seconds < 1.0, (written, steps[-1])


@pytest.mark.parametrize("layout", [pytest.param("chunked", marks=needs_flush), "unchunked"])
def test_sigkill_keeps_everything_flushed(tmp_path, layout):
    """After ``flush()`` every record written so far survives the kill."""
    written, steps = _kill_while_writing(tmp_path / "log.mcap", "every", layout, 0.7)
    assert written > 50 and steps[-1] >= written  # printed after its flush: on disk


@needs_flush
def test_sigkill_without_flush_loses_the_open_chunk(tmp_path):
    """The kills above are a real test: without a flush the open chunk dies with the
    process and the log is empty, as with mcap's writer left to itself."""
    written, steps = _kill_while_writing(tmp_path / "log.mcap", "never", "chunked", 0.7)
    assert written > 50 and steps == []

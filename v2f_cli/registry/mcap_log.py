"""The run log: typed records in an MCAP file that Foxglove opens as it is.

Each topic is one channel with JSON messages and the JSON Schema of the
pydantic model that produced them. Every record carries the global step.

Crash safety. mcap's writer keeps the open chunk in memory until it reaches
``chunk_size``, so a process killed before ``finish()`` leaves an empty file
(mcap's default writer, killed after 3 s and 2,100 messages, left 0 bytes).
Training writes a few KB per iteration, so we end the open chunk at least
every ``flush_seconds`` (and whenever the learner calls
:meth:`RunLogWriter.flush`, once per iteration) with mcap's public
``Writer.flush()``, which writes the chunk in progress and flushes the file: a
SIGKILL loses at most the records of those last seconds. ``read_log`` uses
mcap's stream reader, which returns every complete record of a truncated file.

Why ``Writer.flush()`` and not the other public means. An unchunked writer
(``use_chunking=False``) also puts every record straight into the file, but
stores it uncompressed and without message indexes (see
``bench/results/log.json`` for the sizes). A small ``chunk_size`` bounds
nothing in time: a chunk is written only once it is full, so at a kill the
records of a part-filled chunk, however long it took to fill, are still only
in memory. ``Writer.flush()`` keeps the file as it was (zstd chunks, indexed
summary) and makes the loss window the timer alone. An mcap without it (it is
recent) gets the unchunked writer instead, so the window holds either way.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from pydantic import BaseModel

from v2f_cli.errors import StorageError, UserError
from v2f_cli.registry.storage import remove_quietly


class Record(BaseModel):
    """Base of every logged record: the global environment step it belongs to."""

    step: int


@dataclass(frozen=True)
class LogMessage:
    topic: str
    step: int
    log_time: int
    data: dict[str, Any]


class RunLogWriter:
    """Append typed records to an MCAP file; schemas are registered on first use."""

    #: zstd chunks, ended on each flush by mcap's public ``Writer.flush()``; an
    #: mcap without it writes unchunked, every record straight to the file.
    chunked: bool = callable(getattr(Writer, "flush", None))

    def __init__(
        self,
        path: str | Path,
        *,
        flush_seconds: float = 2.0,
        chunk_size: int = 256 * 1024,
        profile: str = "v2f",
    ):
        self.path = Path(path)
        self._failed = False
        self._closed = False
        with self._storage():
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            self._writer = Writer(
                self._file,
                chunk_size=chunk_size,
                compression=CompressionType.ZSTD,
                use_chunking=self.chunked,
            )
            self._writer.start(profile=profile, library="v2f")
        # topic -> (channel id, the model, or the schema name of a copied channel)
        self._channels: dict[str, tuple[int, type[BaseModel] | str]] = {}
        self._flush_seconds = flush_seconds
        self._last_flush = time.monotonic()
        self._sequence = 0

    @contextmanager
    def _storage(self):
        """A failed write (full disk, I/O error, size limit) becomes a StorageError that
        names the log; the file keeps every record written before it."""
        try:
            yield
        except OSError as err:
            self._failed = True
            raise StorageError(self.path, err) from None

    def write(self, topic: str, record: Record, *, log_time: int | None = None) -> None:
        if self._closed:
            raise RuntimeError("the run log is closed")
        channel_id = self._channel_for(topic, type(record))
        now = time.time_ns() if log_time is None else log_time
        self._sequence += 1
        with self._storage():
            self._writer.add_message(
                channel_id,
                log_time=now,
                publish_time=now,
                data=record.model_dump_json().encode(),
                sequence=self._sequence,
            )
        if time.monotonic() - self._last_flush >= self._flush_seconds:
            self.flush()

    def _channel_for(self, topic: str, model: type[BaseModel]) -> int:
        known = self._channels.get(topic)
        if known is not None:
            channel_id, known_model = known
            if isinstance(known_model, str):  # copied from another log: match by name
                if known_model == model.__name__:
                    return channel_id
                raise TypeError(f"topic {topic} carries {known_model}, not {model.__name__}")
            if known_model is not model:
                raise TypeError(
                    f"topic {topic} carries {known_model.__name__}, not {model.__name__}"
                )
            return channel_id
        with self._storage():
            schema_id = self._writer.register_schema(
                name=model.__name__,
                encoding="jsonschema",
                data=json.dumps(model.model_json_schema()).encode(),
            )
            channel_id = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema_id
            )
        self._channels[topic] = (channel_id, model)
        return channel_id

    def copy_from(self, path: str | Path, keep: Callable[[str, int], bool] | None = None) -> None:
        """Copy every schema, channel and message of another log as it is (a truncated
        log up to its cut); with ``keep(topic, step)``, only the messages it accepts.
        Later typed writes to a copied topic reuse its channel when the model's name
        matches the copied schema's."""
        with self._storage():
            self._copy_records(Path(path), keep)
        self.flush()

    def _copy_records(self, path: Path, keep: Callable[[str, int], bool] | None) -> None:
        topics: dict[int, str] = {}
        schema_ids: dict[int, int] = {}
        schema_names: dict[int, str] = {}
        channel_ids: dict[int, int] = {}
        for record in _raw_records(path):
            if isinstance(record, Schema):
                schema_ids[record.id] = self._writer.register_schema(
                    name=record.name, encoding=record.encoding, data=record.data
                )
                schema_names[record.id] = record.name
            elif isinstance(record, Channel):
                if record.topic in self._channels:
                    channel_ids[record.id] = self._channels[record.topic][0]
                    continue
                new_id = self._writer.register_channel(
                    topic=record.topic,
                    message_encoding=record.message_encoding,
                    schema_id=schema_ids.get(record.schema_id, 0),
                    metadata=dict(record.metadata),
                )
                channel_ids[record.id] = new_id
                self._channels[record.topic] = (new_id, schema_names.get(record.schema_id, ""))
                topics[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                if keep is not None:
                    step = int(json.loads(record.data).get("step", 0))
                    if not keep(topics.get(record.channel_id, ""), step):
                        continue
                self._sequence += 1
                self._writer.add_message(
                    channel_ids[record.channel_id],
                    log_time=record.log_time,
                    publish_time=record.publish_time,
                    data=record.data,
                    sequence=self._sequence,
                )

    def flush(self, durable: bool = False) -> None:
        """End the open chunk and push it to the OS, so a kill cannot lose it;
        ``durable`` also waits until it is on disk (fsync), so an OS crash cannot."""
        if self._closed or self._failed:
            return
        with self._storage():
            if self.chunked:
                self._writer.flush()  # writes the chunk in progress, then flushes the file
            else:
                self._file.flush()  # unchunked: records are in the file's buffer already
            if durable:
                os.fsync(self._file.fileno())
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and index (idempotent). After a failed write the file is
        only closed: it keeps what was written, as a killed writer's log does."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self._failed:
                with self._storage():
                    self._writer.finish()
                    self._file.close()
        finally:
            self._close_file_quietly()

    def abort(self) -> None:
        """Close without writing anything more (for a file about to be thrown away)."""
        self._closed = True
        self._close_file_quietly()

    def _close_file_quietly(self) -> None:
        with suppress(OSError):
            self._file.close()

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
    """Every complete message of a log, in file order; a truncated file is read up to its cut."""
    wanted = set(topics) if topics is not None else None
    path = Path(path)
    if not path.exists():
        raise UserError(f"no run log at {path}")
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False)
        records = reader.records
        try:
            for record in records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    data = json.loads(record.data)
                    yield LogMessage(channel.topic, int(data.get("step", 0)), record.log_time, data)
        except Exception as err:  # struct, zstd, CRC and mcap errors all mean a bad record
            # A kill mid-write leaves a partial record at the very end, and the reader
            # fails there: everything before it counts. A failure short of the end
            # means the file is damaged in the middle.
            if f.tell() >= path.stat().st_size:
                return
            raise UserError(f"run log {path} is corrupt: {err}") from None


def _raw_records(path: Path) -> Iterator[object]:
    """The mcap records of a log, in file order, up to the cut of a truncated file."""
    with open(path, "rb") as f:
        try:
            yield from StreamReader(f, skip_magic=False).records
        except Exception as err:  # as in read_log: a bad record short of the end is damage
            if f.tell() >= path.stat().st_size:
                return
            raise UserError(f"run log {path} is corrupt: {err}") from None


def append_to_log(path: str | Path, records: Iterable[tuple[str, Record]]) -> None:
    """Add ``(topic, record)`` pairs to a finished log.

    A finished MCAP file ends in its summary and cannot be appended to, so the
    whole log is rewritten: every schema, channel and message of the old file is
    copied as it is (same schemas, same log times, same order), the new records
    follow through the usual typed path, and the new file replaces the old one
    atomically. A crash in between leaves the old log untouched. A lock file
    keeps two writers (two ``v2f eval`` at once) from losing each other's records.
    """
    path = Path(path)
    if not path.exists():
        raise UserError(f"no run log at {path}")
    tmp = path.with_name(path.name + ".append")
    with _locked(path.with_name(path.name + ".lock")):

        def fill(writer: RunLogWriter) -> None:
            writer.copy_from(path)
            for topic, record in records:
                writer.write(topic, record)

        replace_log(path, tmp, fill, close=True)


def replace_log(
    target: Path, tmp: Path, fill: Callable[[RunLogWriter], None], *, close: bool
) -> RunLogWriter:
    """Write a new log at ``tmp`` with ``fill``, then rename it over ``target``: the old
    log stays whole until the new one holds its records. ``close``: finish the file
    before the rename (else the writer goes on writing to ``target``). A failure leaves
    ``target`` as it was, removes ``tmp`` and raises (a failed write as StorageError)."""
    try:
        writer = RunLogWriter(tmp)
    except StorageError:
        remove_quietly(tmp)
        raise
    try:
        fill(writer)
        if close:
            writer.close()
        else:
            writer.flush()
        os.replace(tmp, target)
    except OSError as err:  # the rename
        writer.abort()
        remove_quietly(tmp)
        raise StorageError(target, err) from None
    except BaseException:
        writer.abort()
        remove_quietly(tmp)
        raise
    writer.path = target
    return writer


class _locked:
    """An exclusive advisory lock on ``path`` (created if missing) while in the block."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> None:
        import fcntl

        try:
            self._file = open(self.path, "a")  # noqa: SIM115 - closed in __exit__
        except OSError as err:
            raise StorageError(self.path, err) from None
        fcntl.flock(self._file, fcntl.LOCK_EX)

    def __exit__(self, *exc) -> None:
        import fcntl

        fcntl.flock(self._file, fcntl.LOCK_UN)
        self._file.close()

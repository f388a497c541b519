"""The run log: typed records in an MCAP file that Foxglove opens as it is.

Each topic is one channel with JSON messages and the JSON Schema of the
pydantic model that produced them. Every record carries the global step.

Crash safety. mcap's writer keeps the open chunk in memory until it reaches
``chunk_size`` (1 MiB by default), so a process killed before ``finish()``
leaves an empty file. Training writes a few KB per iteration, so we close the
open chunk at least every ``flush_seconds`` (and whenever the learner calls
:meth:`RunLogWriter.flush`, once per iteration) and flush the file: a SIGKILL
loses at most the records of those last seconds. ``read_log`` uses mcap's
stream reader, which returns every complete record of a truncated file.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from pydantic import BaseModel

from v2f_cli.errors import UserError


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

    def __init__(
        self,
        path: str | Path,
        *,
        flush_seconds: float = 2.0,
        chunk_size: int = 256 * 1024,
        profile: str = "v2f",
    ):
        self.path = Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=profile, library="v2f")
        self._channels: dict[str, tuple[int, type[BaseModel]]] = {}
        self._flush_seconds = flush_seconds
        self._last_flush = time.monotonic()
        self._sequence = 0
        self._closed = False

    def write(self, topic: str, record: Record, *, log_time: int | None = None) -> None:
        if self._closed:
            raise RuntimeError("the run log is closed")
        channel_id = self._channel_for(topic, type(record))
        now = time.time_ns() if log_time is None else log_time
        self._sequence += 1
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
            if known_model is not model:
                raise TypeError(
                    f"topic {topic} carries {known_model.__name__}, not {model.__name__}"
                )
            return channel_id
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

    def flush(self) -> None:
        """Close the open chunk and push it to the OS, so a kill cannot lose it."""
        if self._closed:
            return
        # mcap has no public "end this chunk now"; its finish() path calls this.
        finalize = getattr(self._writer, "_Writer__finalize_chunk", None)
        if finalize is not None:
            finalize()
        self._file.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and index (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._writer.finish()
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


def read_topic(path: str | Path, topic: str) -> list[LogMessage]:
    return list(read_log(path, [topic]))

"""An MCAP writer whose message path is one struct pack: the recorder's hot loop.

`mcap.writer.Writer` builds a `Message` dataclass and writes it field by field through a
`RecordBuilder` (4.5-5.8 us a message here against this writer's 1.4-2.9 us, bench_logs); at 1 kHz
with six topics that was most of the recording's CPU and, in lockstep, GIL time the plant loop
waits for. This writer packs a message record's header with one `struct.Struct` into the open chunk
(a bytearray) and keeps the chunk's message index as arrays of (log time, offset), written as one
pack of the entries (the library writes each entry by two calls in Python); every other record
(header, schema, channel, metadata, chunk, chunk index, statistics, summary offsets, footer) is
written by the `mcap` library's own record classes, so the file layout is the library's (zstd
chunks, CRCs of the uncompressed chunks and of the summary, repeated schemas and channels,
statistics and chunk, metadata and message indexes, summary offsets); a chunk zstd would not
shrink is stored raw. Held to `mcap.writer.Writer`
by tests/test_recorder.py: the same calls give a file the library reads back identically.

Schema and channel records are written to the data section as they are registered (outside
chunks), so a forward scan of a file cut short finds them before any message.
"""
import array
from collections import defaultdict
import struct
import sys
from typing import BinaryIO, Sequence
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC as MAGIC
import zstandard

from .mcap import MESSAGE_FIELDS, MESSAGE_INDEX_HEAD, MESSAGE_RECORD

_FOOTER_PREFIX = struct.Struct('<BQQQ')

__all__ = ['FastMcapWriter']


class FastMcapWriter:
    """Chunked (zstd) MCAP writer, `mcap.writer.Writer`'s API as far as the recorder uses it.

    `start`, `add_metadata`, `register_schema`, `register_channel`, `add_message`, `flush`,
    `finish`, with the library's keywords. It does not close `stream`.
    """

    # The open chunk: its bytes, message index per channel, message count and time span.
    _chunk: bytearray
    _index: dict[int, array.array]  # per channel: log time, offset, log time, offset...
    _chunk_messages: int
    _chunk_start: int
    _chunk_end: int

    def __init__(self, stream: BinaryIO, chunk_size: int = 1 << 20) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._builder = RecordBuilder()
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: defaultdict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        self._new_chunk()

    # ----------------------------------------------------------------- records
    def _write(self, *records: McapRecord) -> int:
        """Write records to the stream; return the offset of the first."""
        offset = self._stream.tell()
        for record in records:
            record.write(self._builder)
        self._stream.write(self._builder.end())
        return offset

    def start(self, profile: str = '', library: str = '') -> None:
        """Write the magic and the header record."""
        self._stream.write(MAGIC)
        self._write(Header(profile=profile, library=library))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (after the open chunk) and index it."""
        self._finish_chunk()
        offset = self._write(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset,
                                                    length=self._stream.tell() - offset,
                                                    name=name))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a schema record; return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._finish_chunk()
        self._write(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str]) -> int:
        """Write a channel record; return its id (1, 2, ...)."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        self._channels.append(channel)
        self._finish_chunk()
        self._write(channel)
        return channel.id

    # ----------------------------------------------------------------- messages
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Append a message record to the open chunk (closed at `chunk_size` bytes)."""
        chunk = self._chunk
        records = self._index.get(channel_id)
        if records is None:
            records = self._index[channel_id] = array.array('Q')
        records.append(log_time)
        records.append(len(chunk))
        chunk += MESSAGE_RECORD.pack(Opcode.MESSAGE, MESSAGE_FIELDS + len(data), channel_id,
                               sequence, log_time, publish_time)
        chunk += data
        self._counts[channel_id] += 1
        if self._chunk_messages == 0 or log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index = {}
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0

    def _finish_chunk(self) -> None:
        """Write the open chunk (if it holds messages), its message indexes, its chunk index."""
        if self._chunk_messages == 0:
            return
        data = bytes(self._chunk)
        compressed = zstandard.compress(data)
        # A small chunk (the last, or one a flush closes) may not shrink: store it raw.
        compression = 'zstd' if len(compressed) < len(data) else ''
        if not compression:
            compressed = data
        if self._message_count == 0 or self._chunk_start < self._start_time:
            self._start_time = self._chunk_start
        self._end_time = max(self._end_time, self._chunk_end)
        self._message_count += self._chunk_messages
        chunk_start = self._write(Chunk(compression=compression, data=compressed,
                                        message_start_time=self._chunk_start,
                                        message_end_time=self._chunk_end,
                                        uncompressed_crc=zlib.crc32(data),
                                        uncompressed_size=len(data)))
        index_start = self._stream.tell()
        offsets, indexes = {}, bytearray()
        for channel_id, records in self._index.items():
            offsets[channel_id] = index_start + len(indexes)
            if sys.byteorder != 'little':
                records.byteswap()
            size = 8 * len(records)
            indexes += MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, size + 6, channel_id, size)
            indexes += records
        self._stream.write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_start, chunk_length=index_start - chunk_start,
            message_index_offsets=offsets,
            message_index_length=self._stream.tell() - index_start, compression=compression,
            compressed_size=len(compressed), uncompressed_size=len(data)))
        self._new_chunk()

    def flush(self) -> None:
        """Close the open chunk and flush the stream (no fsync)."""
        self._finish_chunk()
        self._stream.flush()

    # ----------------------------------------------------------------- summary
    def finish(self) -> None:
        """Close the file's records: data end, summary, summary offsets, footer, magic.

        The summary repeats the schemas and channels and holds the statistics and the chunk and
        metadata indexes; an empty group gets no summary offset.
        """
        self._finish_chunk()
        self._write(DataEnd(data_section_crc=0))
        summary_start = self._stream.tell()
        statistics = Statistics(
            message_count=self._message_count, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_time, message_end_time=self._end_time,
            channel_message_counts=dict(self._counts))
        groups: list[tuple[int, Sequence[McapRecord]]] = [
            (Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes)]
        summary = RecordBuilder()
        offsets = []
        for opcode, records in groups:
            if not records:  # no summary offset for an empty group (checkers reject it)
                continue
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode,
                                         group_start=summary_start + group_start,
                                         group_length=summary.count - group_start))
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(_FOOTER_PREFIX.pack(Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                             offset_start), zlib.crc32(data))
        self._stream.write(data)
        self._write(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                           summary_crc=crc))
        self._stream.write(MAGIC)

"""MCAP record layouts shared by the log writer and the log reader (opcodes from `mcap`).

The writer packs a message record's header with `MESSAGE_RECORD` in one call
(`mcapwriter.FastMcapWriter`); the reader walks a decompressed chunk's records and reads its
message indexes with the same structs (`friction_osc_ros.logs`). Every other record is the
`mcap` library's.
"""
import struct
from typing import Any, BinaryIO, Optional
import zlib

from mcap.exceptions import McapError
from mcap.opcode import Opcode
import numpy as np

#: A message record: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_RECORD = struct.Struct('<BQHIQQ')
#: Every record starts with its opcode and the length of what follows.
RECORD_PREFIX = struct.Struct('<BQ')
#: A message record's length counts its fields after the prefix, then the data.
MESSAGE_FIELDS = MESSAGE_RECORD.size - RECORD_PREFIX.size
#: Byte offsets in a message record: its length, its log time, its data.
LENGTH_AT = 1
LOG_TIME_AT = RECORD_PREFIX.size + struct.calcsize('<HI')
DATA_AT = MESSAGE_RECORD.size
_MESSAGE_HEAD = struct.Struct('<' + MESSAGE_RECORD.format[3:])  # after the prefix
#: A chunk record up to its compression string: opcode, length, start and end time,
#: uncompressed size, uncompressed CRC.
_CHUNK_HEAD = struct.Struct('<BQQQQI')
_UINT32 = struct.Struct('<I')
#: The most a chunk may claim to decompress to, against its compressed size: far above what
#: robotics messages compress by (zstd gives 3-20x on ours), far below a zstd bomb (64 MiB of
#: zeros in a few hundred kB); plus a floor for small chunks.
MAX_COMPRESSION_RATIO = 200
MIN_CHUNK_ALLOWANCE = 1 << 20
#: A message index record's head: opcode, length, channel id, length of its entries.
MESSAGE_INDEX_HEAD = struct.Struct('<BQHI')
MESSAGE_INDEX_ENTRY = np.dtype([('log_time', '<u8'), ('offset', '<u8')])


def chunk_records(f: BinaryIO, index: Any, decompressor: Any) -> bytes:
    """The decompressed records of the chunk at `index` (a ChunkIndex); raises on any damage."""
    f.seek(index.chunk_start_offset)
    raw = f.read(index.chunk_length)
    if len(raw) != index.chunk_length:
        raise EOFError(f'chunk truncated ({len(raw)} of {index.chunk_length} bytes)')
    opcode, _, _, _, size, crc = _CHUNK_HEAD.unpack_from(raw, 0)
    if opcode != Opcode.CHUNK:
        raise McapError(f'no chunk record at byte {index.chunk_start_offset}')
    o = _CHUNK_HEAD.size
    (n,) = _UINT32.unpack_from(raw, o)
    compression = raw[o + 4:o + 4 + n].decode()
    o += 4 + n + 8  # records length (u64) follows
    body = raw[o:]
    if compression and size > MAX_COMPRESSION_RATIO * len(body) + MIN_CHUNK_ALLOWANCE:
        raise McapError(f'chunk claims {size} bytes from {len(body)} compressed (more than '
                        f'{MAX_COMPRESSION_RATIO}x: refused, a decompression bomb)')
    if compression == 'zstd':
        records = decompressor.decompress(body, max_output_size=size)
    elif compression == 'lz4':
        import lz4.frame
        records = lz4.frame.decompress(body)
    elif compression == '':
        records = body
    else:
        raise McapError(f'unsupported chunk compression {compression!r}')
    if len(records) != size:
        raise McapError(f'chunk decompressed to {len(records)} bytes, expected {size}')
    if crc and zlib.crc32(records) != crc:
        raise McapError('chunk CRC mismatch')
    return records


def walk_messages(records: bytes, wanted: dict[int, tuple[str, str]]
                  ) -> list[tuple[str, str, int, bytes]]:
    """(topic, schema, log time, data) of the wanted channels' messages in a chunk's records."""
    out = []
    o, end = 0, len(records)
    while o < end:
        opcode, length = RECORD_PREFIX.unpack_from(records, o)
        o += RECORD_PREFIX.size
        if o + length > end:
            raise McapError('record runs past the end of its chunk')
        if opcode == Opcode.MESSAGE:
            channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(records, o)
            target = wanted.get(channel_id)
            if target is not None:
                out.append((target[0], target[1], log_time,
                            records[o + MESSAGE_FIELDS:o + length]))
        o += length
    return out


def channel_offsets(f: BinaryIO, index: Any, wanted: dict
                    ) -> Optional[dict[int, np.ndarray]]:
    """Record offsets in the chunk of each wanted channel, sorted, from its message indexes.

    None when the file has no message indexes (then the records are walked).
    """
    if not index.message_index_offsets:
        return None
    out = {}
    for channel_id, position in index.message_index_offsets.items():
        if channel_id not in wanted:
            continue
        f.seek(position)
        head = f.read(MESSAGE_INDEX_HEAD.size)
        opcode, _, cid, length = MESSAGE_INDEX_HEAD.unpack(head)
        if opcode != Opcode.MESSAGE_INDEX or cid != channel_id:
            raise McapError(f'bad message index at byte {position}')
        entries = np.frombuffer(f.read(length), dtype=MESSAGE_INDEX_ENTRY)
        out[channel_id] = np.sort(entries['offset'].astype(np.int64))
    return out


def check_offsets(records: bytes, offsets: dict[int, np.ndarray]) -> None:
    """Raise unless every message-index offset is a message of its channel in the chunk.

    A summary that points at the wrong chunk must not crash the reader.
    """
    buf = np.frombuffer(records, dtype=np.uint8)
    for channel_id, where in offsets.items():
        if not len(where):
            continue
        if where[0] < 0 or where[-1] + DATA_AT > len(records):
            raise McapError(f'message index of channel {channel_id} points outside its chunk')
        ids = buf[where[:, None] + np.arange(RECORD_PREFIX.size, RECORD_PREFIX.size + 2)]
        if (buf[where] != Opcode.MESSAGE).any() or (
                ids.copy().view('<u2').ravel() != channel_id).any():
            raise McapError(f'message index of channel {channel_id} does not match its chunk')


def unique_chunks(summary: Any) -> tuple[list[Any], int]:
    """The summary's chunk indexes, one per chunk offset, in file order; and how many more.

    An inconsistent summary must not make messages read twice.
    """
    seen: dict[int, Any] = {}
    for index in summary.chunk_indexes:
        seen.setdefault(index.chunk_start_offset, index)
    chunks = sorted(seen.values(), key=lambda c: c.chunk_start_offset)
    return chunks, len(summary.chunk_indexes) - len(chunks)

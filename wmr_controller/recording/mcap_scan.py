"""A tolerant, bounded, linear scan of an MCAP file's data section.

Unlike a summary-driven reader this walks the records front to back, so a file without a
summary (writer killed), cut mid-chunk, or with a damaged record still gives everything
before the damage. Every declared length is checked against what is left of the file (or
of the chunk) before anything is allocated, and decompression is bounded by the chunk's
declared size, itself capped. Damage ends the scan with a reason instead of an exception.
"""

import io
import os
import struct
import zlib
from dataclasses import dataclass, field

from .errors import DamagedRecordError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_ATTACHMENT, OP_STATISTICS, OP_METADATA, OP_DATA_END = 0x06, 0x09, 0x0B, 0x0C, 0x0F
_RECORD_PREFIX = struct.Struct("<BQ")
_MESSAGE_PREFIX = struct.Struct("<HIQQ")
_CHUNK_PREFIX = struct.Struct("<QQQI")
MAX_CHUNK_BYTES = 1 << 30  # never inflate a chunk beyond 1 GiB...
MAX_CHUNK_RATIO = 4096  # ...nor beyond this many times its compressed size (+ 16 MiB)
MAX_RECORD_BYTES = MAX_CHUNK_BYTES + (1 << 20)  # no record is read whole beyond this


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ScanState:
    """What the scan found so far and, if it stopped early, why."""

    schemas: dict[int, SchemaInfo] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    messages: int = 0
    finished: bool = False  # DataEnd seen: the file was closed properly
    footer_intact: bool = False  # and it still ends with the closing magic
    stop_reason: str | None = None
    stop_offset: int = 0
    skipped: list[str] = field(default_factory=list)  # damaged chunks skipped over
    channel_message_counts: dict[int, int] | None = None  # from a summary's Statistics


class _Cursor:
    """Bounds-checked reads from one record's bytes."""

    def __init__(self, data: bytes):
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise DamagedRecordError(f"field of {n} bytes overruns its record")
        chunk = self.data[self.pos : self.pos + n]
        self.pos += n
        return chunk

    def u16(self) -> int:
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        return int.from_bytes(self.take(8), "little")

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8", errors="replace")

    def string_map(self) -> dict[str, str]:
        inner = _Cursor(self.take(self.u32()))
        pairs = {}
        while inner.pos < len(inner.data):
            key = inner.string()
            pairs[key] = inner.string()
        return pairs


def parse_header(body: bytes) -> tuple[str, str]:
    """(profile, library) of a Header record body."""
    c = _Cursor(body)
    return c.string(), c.string()


def parse_metadata(body: bytes) -> tuple[str, dict[str, str]]:
    """(name, key -> value) of a Metadata record body."""
    c = _Cursor(body)
    return c.string(), c.string_map()


def parse_attachment(body: bytes) -> tuple[int, int, str, str, bytes]:
    """(log_time, create_time, name, media_type, data) of an Attachment record body."""
    c = _Cursor(body)
    log_time, create_time = c.u64(), c.u64()
    name, media_type = c.string(), c.string()
    return log_time, create_time, name, media_type, bytes(c.take(c.u64()))


def parse_schema(body: bytes) -> SchemaInfo:
    c = _Cursor(body)
    return SchemaInfo(c.u16(), c.string(), c.string(), bytes(c.take(c.u32())))


def parse_channel(body: bytes) -> ChannelInfo:
    c = _Cursor(body)
    return ChannelInfo(c.u16(), c.u16(), c.string(), c.string(), c.string_map())


def parse_statistics_counts(body: bytes) -> dict[int, int]:
    """channel id -> message count of a Statistics record body."""
    c = _Cursor(body)
    c.take(8 + 2 + 4 + 4 + 4 + 4 + 8 + 8)  # totals, then first and last message time
    inner = _Cursor(c.take(c.u32()))
    counts = {}
    while inner.pos < len(inner.data):
        channel_id = inner.u16()
        counts[channel_id] = inner.u64()
    return counts


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)).read(size + 1)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    raise DamagedRecordError(f"unsupported chunk compression {compression!r}")


def chunk_records(body: bytes) -> bytes:
    """The decompressed, CRC-checked records of a Chunk record body."""
    c = _Cursor(body)
    _start, _end, size, crc = _CHUNK_PREFIX.unpack(c.take(_CHUNK_PREFIX.size))
    compression = c.string()
    compressed = c.take(c.u64())
    if size > min(MAX_CHUNK_BYTES, MAX_CHUNK_RATIO * len(compressed) + (16 << 20)):
        raise DamagedRecordError(f"implausible uncompressed chunk size {size}")
    try:
        records = _decompress(compression, compressed, size)
    except DamagedRecordError:
        raise
    except Exception as exc:  # zstd/lz4 raise their own error types on corrupt frames
        raise DamagedRecordError(f"chunk does not decompress: {exc}") from None
    if len(records) != size:
        raise DamagedRecordError(f"chunk inflates to {len(records)} bytes, declared {size}")
    if crc and zlib.crc32(records) != crc:
        raise DamagedRecordError("chunk CRC mismatch")
    return records


def iter_records(data: bytes):
    """(opcode, body) of each record in an in-memory record sequence (a chunk's records)."""
    pos = 0
    while pos < len(data):
        if len(data) - pos < _RECORD_PREFIX.size:
            raise DamagedRecordError("chunk ends inside a record header")
        opcode, length = _RECORD_PREFIX.unpack_from(data, pos)
        pos += _RECORD_PREFIX.size
        if length > len(data) - pos:
            raise DamagedRecordError(f"record declares {length} bytes, chunk has {len(data) - pos}")
        yield opcode, data[pos : pos + length]
        pos += length


def scan_file(stream, file_size: int, state: ScanState):
    """Yield (opcode, body) for every data-section record, chunks expanded.

    Stops at DataEnd (``state.finished``) or at the first damage (``state.stop_reason``).
    """
    if stream.read(len(MAGIC)) != MAGIC:
        state.stop_reason = "not an MCAP file (bad magic)"
        return
    offset = len(MAGIC)
    while True:
        prefix = stream.read(_RECORD_PREFIX.size)
        if not prefix:
            state.stop_reason, state.stop_offset = "file ends without summary/footer", offset
            return
        if len(prefix) < _RECORD_PREFIX.size:
            state.stop_reason, state.stop_offset = "file ends inside a record header", offset
            return
        opcode, length = _RECORD_PREFIX.unpack(prefix)
        if opcode == 0x00:  # reserved, never written: zeros (a preallocated or damaged region)
            state.stop_reason, state.stop_offset = "zero bytes where a record starts", offset
            return
        remaining = file_size - offset - _RECORD_PREFIX.size
        if length > remaining or length > MAX_RECORD_BYTES:
            limit = f"{remaining} remain" if length > remaining else f"limit {MAX_RECORD_BYTES}"
            state.stop_reason = f"record (opcode 0x{opcode:02x}) declares {length} bytes, {limit}"
            state.stop_offset = offset
            return
        body = stream.read(length)
        if len(body) != length:
            state.stop_reason, state.stop_offset = "file shrank while reading", offset
            return
        if opcode == OP_DATA_END or opcode == OP_FOOTER:
            state.finished = True
            stream.seek(max(0, file_size - len(MAGIC)))
            state.footer_intact = file_size >= 2 * len(MAGIC) and stream.read(len(MAGIC)) == MAGIC
            return
        if opcode == OP_CHUNK:
            try:
                yield from iter_records(chunk_records(body))
            except DamagedRecordError as exc:
                state.skipped.append(f"chunk at byte {offset}: {exc}")
        else:
            yield opcode, body
        offset += _RECORD_PREFIX.size + length


def parse_message(body: bytes) -> tuple[int, int, int, int, bytes]:
    """(channel_id, sequence, log_time, publish_time, data) of a Message record body."""
    if len(body) < _MESSAGE_PREFIX.size:
        raise DamagedRecordError("message record too short")
    channel_id, sequence, log_time, publish_time = _MESSAGE_PREFIX.unpack_from(body, 0)
    return channel_id, sequence, log_time, publish_time, body[_MESSAGE_PREFIX.size :]


def note_definition(state: ScanState, opcode: int, body) -> None:
    """Keep a Channel or Schema record in ``state``; other records are not definitions."""
    if opcode == OP_CHANNEL:
        channel = parse_channel(body)
        state.channels[channel.id] = channel
    elif opcode == OP_SCHEMA:
        schema = parse_schema(body)
        state.schemas[schema.id] = schema


def read_summary(file_path) -> ScanState | None:
    """Schemas and channels from the summary section; None if there is no usable one."""
    footer_size = 9 + 20 + len(MAGIC)
    try:
        with open(file_path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            if size < len(MAGIC) + footer_size:
                return None
            stream.seek(size - footer_size)
            footer = stream.read(footer_size)
            if footer[0] != OP_FOOTER or footer[-8:] != MAGIC:
                return None
            summary_start = int.from_bytes(footer[9:17], "little")
            if not len(MAGIC) < summary_start < size - footer_size:
                return None
            if size - footer_size - summary_start > MAX_RECORD_BYTES:
                return None  # implausibly large: scan the data section instead
            stream.seek(summary_start)
            summary = stream.read(size - footer_size - summary_start)
        state = ScanState()
        for opcode, body in iter_records(summary):
            if opcode == OP_STATISTICS:
                state.channel_message_counts = parse_statistics_counts(body)
            else:
                note_definition(state, opcode, body)
        return state
    except (OSError, DamagedRecordError):
        return None

"""Read messages back from a bag folder or a single ``.mcap`` file, tolerating damage.

``BagReader(path)`` iterates ``BagMessage(topic, type_name, data, log_time_ns,
publish_time_ns)`` in file order (for a recording: receive order). A truncated or damaged
file gives every message before the damage and one warning saying where and why it
stopped; it never raises for bad content. Only a path with no bag at all, or a bag it
cannot read by design (message-compressed), raises ``BagReadError``.

File-compressed bags (rosbag2 ``compression_mode: FILE``: ``<name>.mcap.zstd`` or
``.mcap.lz4``, recognised by their magic bytes) read like plain ones: each file is inflated
once, on first use, into a private temporary folder (``$TMPDIR``), removed by ``close()``
(or when the reader is garbage collected). Inflation stops short of filling that disk.
"""

import logging
import os
import shutil
import tempfile
import weakref
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

from . import mcap_scan
from .bag_metadata import METADATA_FILE_NAME, read_metadata_file
from .errors import BagReadError
from .mcap_scan import ChannelInfo, DamagedRecordError, ScanState

# First bytes of a zstd frame and of an LZ4 frame: a whole file compressed by rosbag2.
COMPRESSED_MAGIC = {b"\x28\xb5\x2f\xfd": "zstd", b"\x04\x22\x4d\x18": "lz4"}
COMPRESSED_SUFFIXES = {".zstd": "zstd", ".lz4": "lz4"}
INFLATE_BLOCK_BYTES = 1 << 20
DISK_RESERVE_BYTES = 256 << 20  # never leave less than this free while inflating

_logger = logging.getLogger(__name__)


class BagMessage(NamedTuple):
    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class TopicInfo(NamedTuple):
    topic: str
    type_name: str
    message_encoding: str
    metadata: dict[str, str]
    message_count: int = 0  # from the summary statistics, else counted by a scan


def compression_of(path) -> tuple[str, str]:
    """(compression_mode, compression_format) of a bag folder per its metadata.yaml, lower
    case: ('', '') for none or no readable metadata, ('file', 'zstd'), ('message', 'zstd')."""
    path = Path(path)
    if not (path.is_dir() and (path / METADATA_FILE_NAME).exists()):
        return "", ""
    try:
        info = read_metadata_file(path)
    except (ValueError, OSError):
        return "", ""
    mode = str(info.get("compression_mode") or "").strip().lower()
    return ("" if mode == "none" else mode), str(info.get("compression_format") or "").lower()


def find_mcap_files(path) -> list[Path]:
    """The MCAP files (plain or file-compressed) of a bag folder (per metadata.yaml when it is
    readable) or [path]."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagReadError(f"no bag at {path}")
    files: list[Path] = []
    if (path / METADATA_FILE_NAME).exists():
        try:
            names = read_metadata_file(path).get("relative_file_paths") or []
            files = [path / str(name) for name in names if (path / str(name)).is_file()]
        except (ValueError, OSError, TypeError):  # unreadable metadata, or unusable names
            files = []
    if not files:
        files = sorted(
            p
            for pattern in ("*.mcap", *(f"*.mcap{suffix}" for suffix in COMPRESSED_SUFFIXES))
            for p in path.glob(pattern)
        )
    if not files:
        raise BagReadError(f"no .mcap file in {path}")
    return files


def file_compression(file_path: Path) -> str:
    """'zstd' or 'lz4' for a whole-file-compressed MCAP file (by its magic bytes), else ''."""
    try:
        with open(file_path, "rb") as stream:
            return COMPRESSED_MAGIC.get(stream.read(4), "")
    except OSError:
        return ""


def _decompressing_stream(compression: str, stream):
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().stream_reader(stream, read_across_frames=True)
    import lz4.frame

    return lz4.frame.LZ4FrameFile(stream, mode="rb")


def _declared_size(compression: str, source: Path) -> int | None:
    """The decompressed size a zstd frame header declares (single-frame files), else None."""
    if compression != "zstd":
        return None  # an LZ4 frame reports its own truncation
    import zstandard

    try:
        with open(source, "rb") as raw:
            size = zstandard.frame_content_size(raw.read(18))
    except (OSError, zstandard.ZstdError):
        return None
    return size if size >= 0 else None


_ZSTD_MAGIC = 0xFD2FB528
_ZSTD_SKIPPABLE = range(0x184D2A50, 0x184D2A60)


def zstd_stream_end(source: Path) -> str | None:
    """None when ``source`` is whole zstd frames to its last byte, else where it stops being
    one (a file cut short). Walks the frame and block headers only (RFC 8878): a stream whose
    header declares no content size (rosbag2 compresses streaming) is checked too."""
    size = source.stat().st_size
    with open(source, "rb") as raw:

        def take(n: int) -> bytes:
            data = raw.read(n)
            if len(data) < n:
                raise EOFError
            return data

        try:
            while raw.tell() < size:
                frame_start = raw.tell()
                magic = int.from_bytes(take(4), "little")
                if magic in _ZSTD_SKIPPABLE:
                    raw.seek(int.from_bytes(take(4), "little"), os.SEEK_CUR)
                    continue
                if magic != _ZSTD_MAGIC:
                    return f"no zstd frame at byte {frame_start}"
                descriptor = take(1)[0]
                single_segment = descriptor >> 5 & 1
                fcs = (1 if single_segment else 0, 2, 4, 8)[descriptor >> 6]
                raw.seek((0 if single_segment else 1) + (0, 1, 2, 4)[descriptor & 3] + fcs, 1)
                last = False
                while not last:
                    header = int.from_bytes(take(3), "little")
                    last, kind, length = header & 1, header >> 1 & 3, header >> 3
                    raw.seek(1 if kind == 1 else length, os.SEEK_CUR)
                if descriptor >> 2 & 1:
                    raw.seek(4, os.SEEK_CUR)
                if raw.tell() > size:
                    raise EOFError
        except EOFError:
            return f"the zstd frame at byte {frame_start} is cut short ({size} bytes in the file)"
    return None


def inflate_file(source: Path, compression: str, target: Path) -> str | None:
    """Decompress ``source`` into ``target``; None, or why it stopped early (damaged or cut
    stream, disk nearly full: ``target`` then holds what was inflated so far)."""
    if compression == "zstd" and (cut := zstd_stream_end(source)) is not None:
        problem = _inflate(source, compression, target)
        return problem or f"zstd stream ends early: {cut}; inflated what it holds"
    return _inflate(source, compression, target)


def _inflate(source: Path, compression: str, target: Path) -> str | None:
    declared = _declared_size(compression, source)
    with open(source, "rb") as raw, open(target, "wb") as out:
        free = shutil.disk_usage(target.parent).free - DISK_RESERVE_BYTES
        written = 0
        try:
            with _decompressing_stream(compression, raw) as inflated:
                while block := inflated.read(INFLATE_BLOCK_BYTES):
                    if written + len(block) > free:
                        return f"stopped inflating after {written} bytes: {target.parent} is full"
                    out.write(block)
                    written += len(block)
        except Exception as exc:  # zstd/lz4 raise their own error types on corrupt frames
            return f"{compression} stream damaged after {written} bytes: {exc}"
    if declared is not None and written < declared:
        return f"{compression} stream ends after {written} of {declared} bytes (cut short)"
    return None


class BagReader:
    """Iterable over the messages of a bag; see module docstring.

    ``on_warning`` receives each warning text (default: this module's logger; it may be
    replaced at any time); ``warnings`` keeps them all, ``incomplete`` those that say a file
    did not read to its end (cut, damaged, not inflated whole).
    """

    def __init__(self, path, on_warning: Callable[[str], None] | None = None):
        self.path = Path(path)
        mode, compression = compression_of(self.path)
        if mode == "message":
            raise BagReadError(
                f"{self.path}: message-compressed bag (compression_mode MESSAGE, "
                f"{compression or 'unknown format'}) is not supported, as in rosbag2 Jazzy "
                "for MCAP storage; record with MCAP chunk compression or compression_mode FILE"
            )
        self.files = find_mcap_files(self.path)
        self.warnings: list[str] = []
        self.incomplete: list[str] = []
        self.on_warning = on_warning or _logger.warning
        self.message_count = 0
        self._inflated: dict[Path, Path] = {}  # file-compressed file -> its inflated copy
        self._temporary: str | None = None
        self._cleanup = None

    def _warn(self, text: str, lost: bool = True) -> None:
        self.warnings.append(text)
        if lost:
            self.incomplete.append(text)
        self.on_warning(text)

    def close(self) -> None:
        """Remove the inflated copies of file-compressed files (if any)."""
        if self._cleanup is not None:
            self._cleanup()
        self._inflated.clear()
        self._temporary = self._cleanup = None

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def _plain_file(self, file_path: Path) -> Path:
        """``file_path`` itself, or for a file-compressed one its inflated copy."""
        if file_path in self._inflated:
            return self._inflated[file_path]
        compression = file_compression(file_path)
        if not compression:
            return file_path
        if self._temporary is None:
            self._temporary = tempfile.mkdtemp(prefix="wmr_bag_")
            self._cleanup = weakref.finalize(
                self, shutil.rmtree, self._temporary, ignore_errors=True
            )
        target = Path(self._temporary) / f"{len(self._inflated)}_{file_path.stem}"
        try:
            problem = inflate_file(file_path, compression, target)
        except OSError as exc:
            problem = f"cannot inflate: {exc.strerror or exc}"
        if problem:
            self._warn(f"{file_path}: {problem}")
        self._inflated[file_path] = target
        return target

    def __iter__(self) -> Iterator[BagMessage]:
        for file_path in self.files:
            yield from self._read_file(file_path)

    def _read_file(self, file_path: Path) -> Iterator[BagMessage]:
        plain_path = self._plain_file(file_path)
        # Channels from an intact summary let messages after a damaged chunk be used.
        state = mcap_scan.read_summary(plain_path) or ScanState()
        try:
            stream = open(plain_path, "rb")
        except OSError as exc:
            self._warn(f"{file_path}: cannot open: {exc.strerror}")
            return
        unknown_channels: set[int] = set()
        with stream:
            size = os.fstat(stream.fileno()).st_size
            try:
                for opcode, body in mcap_scan.scan_file(stream, size, state):
                    if opcode == mcap_scan.OP_MESSAGE:
                        channel_id, _, log_time, publish_time, data = mcap_scan.parse_message(body)
                        channel = state.channels.get(channel_id)
                        if channel is None:
                            unknown_channels.add(channel_id)
                            continue
                        state.messages += 1
                        self.message_count += 1
                        yield BagMessage(
                            channel.topic,
                            self._type_of(state, channel),
                            data,
                            log_time,
                            publish_time,
                        )
                    else:
                        mcap_scan.note_definition(state, opcode, body)
            except (DamagedRecordError, OSError) as exc:
                state.stop_reason = state.stop_reason or str(exc)
        for text in state.skipped:
            self._warn(f"{file_path}: skipped damaged {text}")
        if unknown_channels:
            self._warn(
                f"{file_path}: skipped messages of undeclared channels {sorted(unknown_channels)}",
                lost=False,
            )
        if state.finished and not state.footer_intact:
            self._warn(
                f"{file_path}: summary/footer damaged; recovered {state.messages} messages",
                lost=False,
            )
        if not state.finished:
            where = f" at byte {state.stop_offset} of {size}" if state.stop_offset else ""
            self._warn(
                f"{file_path}: {state.stop_reason or 'incomplete'}{where}; "
                f"recovered {state.messages} messages"
            )

    @staticmethod
    def _type_of(state: ScanState, channel: ChannelInfo) -> str:
        schema = state.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ""

    def topics(self) -> dict[str, TopicInfo]:
        """Topics of the bag with their message counts, read from the summary when it has
        statistics, else by a full scan. Counts add up over the files of the bag."""
        found: dict[str, TopicInfo] = {}
        for file_path in self.files:
            plain_path = self._plain_file(file_path)
            state = mcap_scan.read_summary(plain_path)
            counts = state.channel_message_counts if state is not None else None
            if state is None or counts is None:
                state, counts = ScanState(), {}
                try:
                    with open(plain_path, "rb") as stream:
                        size = os.fstat(stream.fileno()).st_size
                        for opcode, body in mcap_scan.scan_file(stream, size, state):
                            if opcode == mcap_scan.OP_MESSAGE and len(body) >= 2:
                                channel_id = int.from_bytes(body[:2], "little")  # its first field
                                counts[channel_id] = counts.get(channel_id, 0) + 1
                            else:
                                mcap_scan.note_definition(state, opcode, body)
                except (DamagedRecordError, OSError):
                    pass
            for channel in state.channels.values():
                known = found.get(channel.topic)
                count = counts.get(channel.id, 0) + (known.message_count if known else 0)
                found[channel.topic] = TopicInfo(
                    channel.topic,
                    known.type_name if known else self._type_of(state, channel),
                    known.message_encoding if known else channel.message_encoding,
                    known.metadata if known else channel.metadata,
                    count,
                )
        return found

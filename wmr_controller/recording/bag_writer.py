"""Write a rosbag2-layout bag folder with one chunked, compressed MCAP file.

Layout: ``<folder>/<folder name>_0.mcap`` and ``<folder>/metadata.yaml``. The MCAP file uses
profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages and channel metadata
``offered_qos_profiles`` / ``topic_type_hash`` as the rosbag2 MCAP storage plugin writes
them. Every finished chunk goes straight to the OS (no user-space buffer), so after the
writing process is killed everything up to the last finished chunk can be read back.

While it writes, the folder holds the writer's lock and its verdict is ``recording``
(``bag_state``); ``close(verdict)`` records the verdict and removes the lock. With
``file_compression='zstd'`` (rosbag2's ``compression_mode: FILE``) the closed file is
compressed whole into ``<name>.mcap.zstd``, which replaces it.
"""

import os
import time
from importlib import metadata as importlib_metadata
from pathlib import Path

from mcap import writer as mcap_writer

from . import qos_profiles, schemas
from .bag_metadata import BagSummary, TopicRecord, write_metadata_file
from .bag_state import COMPLETE, RECORDING, BagLock, Verdict, with_verdict
from .errors import BagWriteError
from .options import COMPRESSION_NAMES, DEFAULT_CHUNK_SIZE, FILE_COMPRESSION_NAMES

CLOSED = Verdict(COMPLETE)  # what close() records unless told otherwise
COMPRESSIONS = {name: mcap_writer.CompressionType[name.upper()] for name in COMPRESSION_NAMES}


def _library_string() -> str:
    try:
        ours = importlib_metadata.version("wmr_controller")
    except importlib_metadata.PackageNotFoundError:
        ours = "dev"
    return f"wmr_controller.recording/{ours}; {mcap_writer.LIBRARY_IDENTIFIER}"


class _UnbufferedSink:
    """The output stream handed to mcap.Writer: each write is an ``os.write``.

    mcap.Writer only writes to its stream when a record outside a chunk or a whole chunk is
    finished, so this puts each chunk into the OS page cache the moment it is closed.
    """

    def __init__(self, fd: int):
        self.fd = fd
        self.position = 0
        self.write_calls = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self.fd, view)
            view = view[written:]
        self.position += len(data)
        self.write_calls += 1
        return len(data)

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        pass


class BagWriter:
    """A bag folder being written. Use as a context manager or call ``close()``.

    ``compression`` is 'zstd', 'lz4' or 'none' (per MCAP chunk); ``chunk_size`` is the
    uncompressed chunk size in bytes, which bounds what a crash can lose.
    ``metadata_interval_s`` is how often, at most, metadata.yaml is refreshed after a chunk
    closes (0 = only at open and close). ``file_compression``: '' or 'zstd' (whole file, at
    close).
    """

    def __init__(
        self,
        folder,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        metadata_interval_s: float = 1.0,
        custom_data: dict[str, str] | None = None,
        file_compression: str = "",
    ):
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"compression must be one of {sorted(COMPRESSIONS)}, not {compression!r}"
            )
        if file_compression not in ("", *FILE_COMPRESSION_NAMES):
            raise ValueError(f"file_compression must be '' or zstd, not {file_compression!r}")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, not {chunk_size}")
        self.folder = Path(folder)
        self.mcap_path = self.folder / f"{self.folder.name}_0.mcap"
        self.file_compression = file_compression
        custom = with_verdict(dict(custom_data or {}), Verdict(RECORDING))
        self._summary = BagSummary(self.mcap_path.name, custom_data=custom)
        self._channels: dict[str, tuple[int, TopicRecord, list[int]]] = {}
        self._schema_ids: dict[str, int] = {}
        self._metadata_interval_s = metadata_interval_s
        self._last_metadata_time = -float("inf")  # first finished chunk refreshes it
        self._failure: str | None = None
        self._closed = False
        self._lock = None
        self._fd = self._create_file()
        self._sink = _UnbufferedSink(self._fd)
        self._mcap = mcap_writer.Writer(
            self._sink,
            chunk_size=chunk_size,
            compression=COMPRESSIONS[compression],
            index_types=mcap_writer.IndexType.ALL,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
        )
        self._guarded(self._mcap.start, "ros2", _library_string())
        self._guarded(self._write_rosbag2_metadata_record)
        self._guarded(write_metadata_file, self.folder, self._summary)

    def _create_file(self) -> int:
        try:
            if self.folder.exists() and any(self.folder.iterdir()):
                raise BagWriteError(f"bag folder {self.folder} already exists and is not empty")
            self.folder.mkdir(parents=True, exist_ok=True)
            self._lock = BagLock(self.folder)
            return os.open(self.mcap_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise BagWriteError(f"cannot create bag {self.mcap_path}: {exc.strerror}") from None

    def _guarded(self, function, *args):
        """Call ``function``; turn an OSError into a BagWriteError naming the MCAP file."""
        if self._failure is not None:
            raise BagWriteError(self._failure)
        try:
            return function(*args)
        except OSError as exc:
            where = exc.filename or self.mcap_path
            self._failure = f"cannot write {where}: {exc.strerror or exc}"
            raise BagWriteError(self._failure) from None

    def _write_rosbag2_metadata_record(self) -> None:
        # rosbag2 keeps its BagMetadata in the MCAP file too, which tells a reader that
        # the QoS strings in channel metadata use the version 9 encoding.
        import yaml

        text = yaml.safe_dump(self._summary.to_node(), sort_keys=False)
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": text})

    @property
    def message_count(self) -> int:
        return self._summary.message_count

    @property
    def summary(self) -> BagSummary:
        return self._summary

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos_profiles=(),
        type_description_hash: str | None = None,
    ) -> None:
        """Register a topic (schema + channel). Raises UnknownMessageTypeError."""
        if topic in self._channels:
            return
        schema_id = self._schema_ids.get(type_name)
        if schema_id is None:
            text = schemas.build_schema_text(type_name)
            schema_id = self._guarded(
                self._mcap.register_schema, type_name, "ros2msg", text.encode("utf-8")
            )
            self._schema_ids[type_name] = schema_id
        if type_description_hash is None:
            type_description_hash = schemas.type_description_hash(type_name)
        profiles = tuple(offered_qos_profiles)
        channel_metadata = {
            "offered_qos_profiles": qos_profiles.to_yaml_string(profiles),
            "topic_type_hash": type_description_hash,
        }
        channel_id = self._guarded(
            self._mcap.register_channel, topic, "cdr", schema_id, channel_metadata
        )
        record = TopicRecord(topic, type_name, profiles, type_description_hash)
        self._summary.topics[topic] = record
        self._channels[topic] = (channel_id, record, [0])

    def write(
        self, topic: str, type_name: str, cdr_bytes: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Append one CDR-serialized message. Raises BagWriteError naming the file."""
        entry = self._channels.get(topic)
        if entry is None:
            self.add_topic(topic, type_name)
            entry = self._channels[topic]
        channel_id, record, sequence = entry
        if record.type_name != type_name:
            raise ValueError(f"topic {topic} is recorded as {record.type_name}, not {type_name}")
        if self._closed:
            raise BagWriteError(f"bag {self.mcap_path} is already closed")
        sequence[0] = (sequence[0] + 1) & 0xFFFFFFFF
        writes_before = self._sink.write_calls
        self._guarded(
            self._mcap.add_message, channel_id, log_time_ns, cdr_bytes, publish_time_ns, sequence[0]
        )
        self._summary.count(record, log_time_ns)
        if self._sink.write_calls != writes_before and self._metadata_interval_s > 0:
            # A chunk was just finished: every message so far is on disk, so metadata.yaml
            # can describe exactly what a crash from now on would leave behind.
            now = time.monotonic()
            if now - self._last_metadata_time >= self._metadata_interval_s:
                self._last_metadata_time = now
                self._guarded(write_metadata_file, self.folder, self._summary)

    def close(self, verdict: Verdict = CLOSED) -> BagSummary:
        """Finish the MCAP file (last chunk, summary, footer), compress it whole if asked,
        write metadata.yaml with ``verdict`` and release the lock. A failed write leaves the
        lock behind: the bag then reads as not closed, for ``bag_reindex`` to make whole."""
        if self._closed:
            return self._summary
        self._closed = True
        self._summary.custom_data = with_verdict(self._summary.custom_data, verdict)
        try:
            if self._failure is None:
                self._guarded(self._write_rosbag2_metadata_record)
                self._guarded(self._mcap.finish)
                self._guarded(os.fsync, self._fd)
                if self.file_compression:
                    self._guarded(self._compress_file)
        finally:
            os.close(self._fd)
            try:
                write_metadata_file(self.folder, self._summary)
            except OSError as exc:
                if self._failure is None:
                    self._failure = str(exc)
                    raise BagWriteError(str(exc)) from None
        if self._failure is None:
            if self.file_compression:
                self._guarded(self.mcap_path.unlink)
            self._lock.release()
        return self._summary

    def _compress_file(self) -> None:
        """``<name>.mcap`` -> ``<name>.mcap.zstd`` (written aside, fsynced, renamed), named by
        the summary as rosbag2 names a FILE-compressed file; the plain file goes once
        metadata.yaml names the compressed one."""
        import zstandard

        target = self.mcap_path.with_name(f"{self.mcap_path.name}.{self.file_compression}")
        temporary = target.with_name(target.name + ".tmp")
        try:
            size = self.mcap_path.stat().st_size
            compressor = zstandard.ZstdCompressor(write_checksum=True, write_content_size=True)
            with open(self.mcap_path, "rb") as source, open(temporary, "wb") as out:
                compressor.copy_stream(source, out, size=size)
                out.flush()
                os.fsync(out.fileno())
            os.replace(temporary, target)
        except OSError:
            temporary.unlink(missing_ok=True)
            raise
        self._summary.file_name = target.name
        self._summary.compression_format = self.file_compression
        self._summary.compression_mode = "FILE"

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

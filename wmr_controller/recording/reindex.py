"""Rewrite a crashed or damaged bag into complete MCAP files and a fresh ``metadata.yaml``.

A recorder killed with SIGKILL leaves MCAP files without summary and footer (and often a
cut record at the end): only a tolerant reader opens them. ``reindex(bag)`` scans each file
front to back (``mcap_scan``: everything up to the damage), copies header, schemas,
channels, messages (times, sequence numbers and bytes unchanged), attachments and metadata
records into a new chunked, indexed MCAP file with summary and footer, and writes
``metadata.yaml`` (rosbag2 version 9) describing exactly what was recovered.

Safety: a rewritten file is first written beside the original (``<name>.reindex.tmp``), then
validated by an independent reader (``mcap.reader.make_reader``: the summary is there, its
statistics count every message, and reading the file back through its indexes gives the
same messages, compared by a digest), fsynced, and only then renamed over the original
(``os.replace``: atomic). With ``output`` the bag is written to a new folder instead and the
input is never touched. Files that are already complete and undamaged are kept as they are
(copied, with ``output``). Any failure raises ``ReindexError`` and leaves the input as it was.

A rewritten file loses only what the crash lost: the unfinished chunk at its end.
File- or message-compressed bags (rosbag2 ``compression_mode``) are refused.
"""

import hashlib
import os
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from . import bag_state, mcap_scan, qos_profiles
from .bag_metadata import BagSummary, TopicRecord, read_metadata_file, write_metadata_file
from .bag_reader import BagReadError, compression_of, file_compression, find_mcap_files
from .bag_writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE
from .errors import ReindexError

TEMPORARY_SUFFIX = ".reindex.tmp"
ROSBAG2_RECORD = "rosbag2"  # the MCAP metadata record in which rosbag2 keeps its BagMetadata
CUT_REASON = "its recorder did not close it: what it had not yet written is lost"


@dataclass
class FileReport:
    """What was done to one MCAP file of the bag."""

    name: str
    action: str  # 'rewritten' or 'kept' (already complete and undamaged)
    messages: int
    problem: str = ""  # where and why the original file stopped being readable
    cut: bool = False  # the file did not reach its end (its writer did not close it)


@dataclass
class _MultiFileSummary(BagSummary):
    """BagSummary over several files: ``files`` entries, one per MCAP file."""

    file_entries: list[dict] = field(default_factory=list)

    def to_node(self) -> dict:
        node = super().to_node()
        node["relative_file_paths"] = [entry["path"] for entry in self.file_entries]
        node["files"] = [dict(entry) for entry in self.file_entries]
        return node


class _Digest:
    """Order-sensitive digest of messages (channel topic, times, sequence, bytes)."""

    def __init__(self):
        self.hash, self.count = hashlib.blake2b(digest_size=16), 0

    def add(self, topic: str, log_time: int, publish_time: int, sequence: int, data) -> None:
        self.hash.update(struct.pack("<QQIQ", log_time, publish_time, sequence, len(data)))
        self.hash.update(topic.encode("utf-8", "replace") + b"\x00")
        self.hash.update(data)
        self.count += 1


@dataclass
class _FileContent:
    """What one scanned file holds, for metadata.yaml."""

    channels: dict[int, mcap_scan.ChannelInfo] = field(default_factory=dict)
    schemas: dict[int, mcap_scan.SchemaInfo] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)  # channel id -> messages
    first_ns: int | None = None
    last_ns: int | None = None
    rosbag2_record: str = ""  # serialized_metadata of the last "rosbag2" record seen

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def count(self, channel_id: int, log_time: int) -> None:
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        self.first_ns = log_time if self.first_ns is None else min(self.first_ns, log_time)
        self.last_ns = log_time if self.last_ns is None else max(self.last_ns, log_time)


def _scan(path: Path, state: mcap_scan.ScanState):
    """The records of a whole file (``mcap_scan.scan_file``); damage ends it, said in
    ``state``."""
    with open(path, "rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        try:
            yield from mcap_scan.scan_file(stream, size, state)
        except mcap_scan.DamagedRecordError as exc:
            state.stop_reason = state.stop_reason or str(exc)


def scan_state(path: Path) -> mcap_scan.ScanState:
    """Scan a whole file (definitions only kept); tells whether it is complete and intact."""
    state = mcap_scan.ScanState()
    try:
        for _record in _scan(path, state):
            pass
    except OSError as exc:
        state.stop_reason = state.stop_reason or str(exc)
    return state


def _is_complete(path: Path) -> tuple[bool, str]:
    """(whether the file is a complete, undamaged MCAP file that mcap's reader opens, why not)."""
    state = scan_state(path)
    if not state.finished:
        where = f" at byte {state.stop_offset}" if state.stop_offset else ""
        return False, f"{state.stop_reason or 'incomplete'}{where}"
    if state.skipped:
        return False, f"damaged {state.skipped[0]}"
    if not state.footer_intact:
        return False, "summary/footer damaged"
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as stream:
            if make_reader(stream).get_summary() is None:
                return False, "no summary"
    except Exception as exc:  # mcap raises its own error types for a damaged summary
        return False, f"summary unreadable: {exc}"
    return True, ""


def _read_content(path: Path) -> _FileContent:
    """Channels, schemas and message counts of a (complete) file, by a full scan."""
    content = _FileContent()
    for opcode, body in _scan(path, mcap_scan.ScanState()):
        _note(content, opcode, body)
    return content


def _note(content: _FileContent, opcode: int, body: bytes) -> None:
    if opcode == mcap_scan.OP_MESSAGE:
        channel_id, _sequence, log_time, _publish, _data = mcap_scan.parse_message(body)
        if channel_id in content.channels:
            content.count(channel_id, log_time)
    elif opcode == mcap_scan.OP_CHANNEL:
        channel = mcap_scan.parse_channel(body)
        content.channels.setdefault(channel.id, channel)
    elif opcode == mcap_scan.OP_SCHEMA:
        schema = mcap_scan.parse_schema(body)
        content.schemas.setdefault(schema.id, schema)
    elif opcode == mcap_scan.OP_METADATA:
        name, pairs = mcap_scan.parse_metadata(body)
        if name == ROSBAG2_RECORD:
            content.rosbag2_record = pairs.get("serialized_metadata", "")


class _Rewriter:
    """Copies the recoverable records of one MCAP file into a new, complete one."""

    def __init__(self, source: Path, target: Path, compression: str, chunk_size: int):
        self.source, self.target = source, target
        self.compression, self.chunk_size = compression, chunk_size
        self.content = _FileContent()
        self.digest = _Digest()
        self.problem = ""
        self.cut = False
        self.skipped_messages = 0

    def run(self) -> None:
        from mcap import writer as mcap_writer

        state = mcap_scan.ScanState()
        schema_ids: dict[int, int] = {0: 0}  # old id -> new id (0: no schema)
        channel_ids: dict[int, int] = {}
        header = ("", "")
        with open(self.source, "rb") as stream, open(self.target, "xb") as out:
            size = os.fstat(stream.fileno()).st_size
            writer = mcap_writer.Writer(
                out,
                chunk_size=self.chunk_size,
                compression=COMPRESSIONS[self.compression],
                index_types=mcap_writer.IndexType.ALL,
                use_chunking=True,
                use_statistics=True,
                use_summary_offsets=True,
            )
            started = False
            try:
                for opcode, body in mcap_scan.scan_file(stream, size, state):
                    if opcode == mcap_scan.OP_HEADER and not started:
                        header = mcap_scan.parse_header(body)
                        continue
                    if not started:
                        library = "; ".join(filter(None, [header[1], "reindexed: bag_reindex"]))
                        writer.start(header[0] or "ros2", library)
                        started = True
                    self._copy(writer, opcode, body, schema_ids, channel_ids)
            except mcap_scan.DamagedRecordError as exc:
                state.stop_reason = state.stop_reason or f"damaged record: {exc}"
            if not started:
                if state.stop_reason and "bad magic" in state.stop_reason:
                    raise ReindexError(f"{self.source}: not an MCAP file (bad magic)")
                writer.start(header[0] or "ros2", "reindexed: bag_reindex")
            if self.content.rosbag2_record or self.content.messages:
                text = self._record_text(cut=not state.finished)
                writer.add_metadata(ROSBAG2_RECORD, {"serialized_metadata": text})
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
        problems = [f"damaged {text}" for text in state.skipped]
        self.cut = not state.finished
        if not state.finished:
            where = f" at byte {state.stop_offset} of {size}" if state.stop_offset else ""
            problems.append(f"{state.stop_reason or 'incomplete'}{where}")
        elif not state.footer_intact:
            problems.append("summary/footer damaged")
        if self.skipped_messages:
            problems.append(f"{self.skipped_messages} messages of undeclared channels dropped")
        self.problem = "; ".join(problems)

    def _copy(self, writer, opcode, body, schema_ids, channel_ids) -> None:
        if opcode == mcap_scan.OP_MESSAGE:
            channel_id, sequence, log_time, publish_time, data = mcap_scan.parse_message(body)
            if channel_id not in channel_ids:
                self.skipped_messages += 1
                return
            writer.add_message(channel_ids[channel_id], log_time, data, publish_time, sequence)
            self.content.count(channel_id, log_time)
            topic = self.content.channels[channel_id].topic
            self.digest.add(topic, log_time, publish_time, sequence, data)
        elif opcode == mcap_scan.OP_SCHEMA:
            schema = mcap_scan.parse_schema(body)
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
                self.content.schemas[schema.id] = schema
        elif opcode == mcap_scan.OP_CHANNEL:
            channel = mcap_scan.parse_channel(body)
            if channel.id not in channel_ids and channel.schema_id in schema_ids:
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schema_ids[channel.schema_id],
                    dict(channel.metadata),
                )
                self.content.channels[channel.id] = channel
        elif opcode == mcap_scan.OP_ATTACHMENT:
            log_time, create_time, name, media_type, data = mcap_scan.parse_attachment(body)
            writer.add_attachment(create_time, log_time, name, media_type, data)
        elif opcode == mcap_scan.OP_METADATA:
            name, pairs = mcap_scan.parse_metadata(body)
            if name == ROSBAG2_RECORD:  # stale counts: replaced by a fresh one at the end
                self.content.rosbag2_record = pairs.get("serialized_metadata", "")
            else:
                writer.add_metadata(name, pairs)
        # message indexes and any other data-section record: rebuilt or not needed

    def _record_text(self, cut: bool) -> str:
        summary = _summary_of([(self.target.name.removesuffix(TEMPORARY_SUFFIX), self.content)])
        _carry_over(summary, self.content.rosbag2_record)
        _judge(summary, cut)
        return yaml.safe_dump(summary.to_node(), sort_keys=False)


def validate(path: Path, expected: _Digest) -> None:
    """Raise ReindexError unless mcap's own reader finds a summary counting every message
    and reads back, through the indexes and with CRCs checked, exactly the messages written."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ReindexError(f"{path}: validation failed: no summary statistics")
            if summary.statistics.message_count != expected.count:
                raise ReindexError(
                    f"{path}: validation failed: summary counts "
                    f"{summary.statistics.message_count} messages, {expected.count} written"
                )
            digest = _Digest()
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                digest.add(
                    channel.topic,
                    message.log_time,
                    message.publish_time,
                    message.sequence,
                    message.data,
                )
    except ReindexError:
        raise
    except Exception as exc:  # mcap's reader raises its own error types
        raise ReindexError(f"{path}: validation failed: {exc}") from None
    if digest.count != expected.count or digest.hash.digest() != expected.hash.digest():
        raise ReindexError(
            f"{path}: validation failed: read back {digest.count} messages that differ "
            f"from the {expected.count} written"
        )


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _summary_of(files: list[tuple[str, _FileContent]]) -> _MultiFileSummary:
    """The bag-level summary (topics with counts, times, file entries) of scanned files."""
    summary = _MultiFileSummary(files[0][0] if files else "")
    for name, content in files:
        for channel_id, channel in content.channels.items():
            record = summary.topics.get(channel.topic)
            if record is None:
                schema = content.schemas.get(channel.schema_id)
                try:
                    offered = qos_profiles.parse_qos_profiles(
                        channel.metadata.get("offered_qos_profiles", "")
                    )
                except ValueError:
                    offered = []
                record = TopicRecord(
                    channel.topic,
                    schema.name if schema is not None else "",
                    tuple(offered),
                    channel.metadata.get("topic_type_hash", ""),
                    0,
                    channel.message_encoding,
                )
                summary.topics[channel.topic] = record
            record.message_count += content.counts.get(channel_id, 0)
        if content.messages:
            if summary.message_count == 0:
                summary.starting_time_ns, summary.ending_time_ns = content.first_ns, content.last_ns
            else:
                summary.starting_time_ns = min(summary.starting_time_ns, content.first_ns)
                summary.ending_time_ns = max(summary.ending_time_ns, content.last_ns)
            summary.message_count += content.messages
        summary.file_entries.append(
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": content.first_ns or 0},
                "duration": {"nanoseconds": (content.last_ns or 0) - (content.first_ns or 0)},
                "message_count": content.messages,
            }
        )
    return summary


def _carry_over(summary: BagSummary, *sources) -> None:
    """custom_data and ros_distro from the first source (a metadata mapping or YAML) that
    has them."""
    for source in sources:
        info = source
        if isinstance(source, str):
            try:
                info = yaml.safe_load(source) if source.strip() else None
            except yaml.YAMLError:
                info = None
        if isinstance(info, dict) and "rosbag2_bagfile_information" in info:
            info = info["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            continue
        custom = info.get("custom_data")
        if isinstance(custom, dict):
            summary.custom_data = {str(k): str(v) for k, v in custom.items()}
        if info.get("ros_distro"):
            summary.ros_distro = str(info["ros_distro"])
        return


def _judge(summary: BagSummary, cut: bool) -> None:
    """The verdict of a reindexed bag: ``cut`` when a file had to be completed or its writer
    never closed it (verdict ``recording``), the old one otherwise."""
    old = bag_state.verdict_of(summary.custom_data)
    if cut or (old is not None and old.verdict == bag_state.RECORDING):
        verdict = bag_state.Verdict(bag_state.CUT, CUT_REASON)
        if old is not None and old.verdict != bag_state.RECORDING:
            verdict = bag_state.worst(verdict, old)
        summary.custom_data = bag_state.with_verdict(summary.custom_data, verdict)


def _refuse_in_use(bag: Path) -> None:
    locked = bag_state.lock_state(bag if bag.is_dir() else bag.parent)
    if locked is not None and locked[0] == bag_state.IN_USE:
        raise ReindexError(f"{bag} is {locked[1]}: stop the recorder first")


def _old_metadata(folder: Path):
    try:
        return read_metadata_file(folder)
    except (ValueError, OSError):
        return None


def reindex(
    bag,
    output=None,
    compression: str = "zstd",
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> list[FileReport]:
    """Make ``bag`` (a bag folder or one .mcap file) complete; see the module docstring.

    ``output``: a new bag folder to write instead (must not exist or be empty); the input
    is then left untouched. ``compression``/``chunk_size`` apply to rewritten files.
    Returns one FileReport per MCAP file; raises ReindexError.
    """
    if compression not in COMPRESSIONS:
        raise ReindexError(f"compression must be one of {sorted(COMPRESSIONS)}")
    if not 0 < chunk_size <= mcap_scan.MAX_CHUNK_BYTES:
        raise ReindexError(f"chunk size must be in [1, {mcap_scan.MAX_CHUNK_BYTES}]")
    bag = Path(bag)
    _refuse_in_use(bag)
    mode, _format = compression_of(bag)
    try:
        files = find_mcap_files(bag)
    except BagReadError as exc:
        raise ReindexError(str(exc)) from None
    compressed = [f.name for f in files if file_compression(f)]
    if mode or compressed:
        raise ReindexError(
            f"{bag}: compressed bag (compression_mode {mode or 'FILE'}): not supported, "
            "decompress its files first"
        )
    in_folder = bag.is_dir()
    folder = Path(output) if output is not None else (bag if in_folder else None)
    if output is not None:
        if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
            raise ReindexError(f"output {folder} exists and is not an empty folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ReindexError(f"cannot create {folder}: {exc.strerror or exc}") from None
    reports, contents = [], []
    for source in files:
        target_folder = folder if folder is not None else source.parent
        final = target_folder / source.name
        try:
            report, content = _reindex_file(source, final, compression, chunk_size)
        except OSError as exc:
            raise ReindexError(
                f"{source}: {exc.strerror or exc}{f' ({exc.filename})' if exc.filename else ''}"
            ) from None
        reports.append(report)
        contents.append((source.name, content))
    if folder is not None:
        summary = _summary_of(contents)
        _carry_over(
            summary,
            _old_metadata(bag) if in_folder else None,
            *(content.rosbag2_record for _, content in contents),
        )
        _judge(summary, any(r.cut for r in reports))
        try:
            write_metadata_file(folder, summary)
            if output is None:  # whole again: a lock its dead writer left goes
                (folder / bag_state.LOCK_FILE_NAME).unlink(missing_ok=True)
        except OSError as exc:
            raise ReindexError(str(exc)) from None
    return reports


def _reindex_file(
    source: Path, final: Path, compression: str, chunk_size: int
) -> tuple[FileReport, _FileContent]:
    complete, why = _is_complete(source)
    if complete:
        if final != source:
            temporary = final.with_name(final.name + TEMPORARY_SUFFIX)
            shutil.copyfile(source, temporary)
            os.replace(temporary, final)
        content = _read_content(final)
        return FileReport(source.name, "kept", content.messages), content
    temporary = final.with_name(final.name + TEMPORARY_SUFFIX)
    temporary.unlink(missing_ok=True)  # left by an earlier, interrupted run
    rewriter = _Rewriter(source, temporary, compression, chunk_size)
    before = _identity(source)
    try:
        rewriter.run()
        validate(temporary, rewriter.digest)
        if final == source:
            _check_unchanged(source, before, rewriter.content.messages)
        os.replace(temporary, final)
        _fsync_folder(final.parent)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    report = FileReport(
        source.name,
        "rewritten",
        rewriter.content.messages,
        rewriter.problem or why,
        rewriter.cut,
    )
    return report, rewriter.content


def _identity(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns


def _check_unchanged(source: Path, before: tuple[int, int, int], rewritten: int) -> None:
    """Before a rewrite replaces ``source``: it is the file that was read (same inode, size
    and time: nothing wrote to it meanwhile) and the rewrite holds at least every message a
    scan of it finds now. ReindexError otherwise; the source is then left as it is."""
    if _identity(source) != before:
        raise ReindexError(
            f"{source} changed while it was reindexed (is it still being recorded?): left as it was"
        )
    records = _scan(source, mcap_scan.ScanState())
    held = sum(1 for opcode, _ in records if opcode == mcap_scan.OP_MESSAGE)
    if held > rewritten:
        raise ReindexError(
            f"{source}: the rewrite holds {rewritten} messages, the file {held}: left as it was"
        )

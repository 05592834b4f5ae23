"""The loop's messages as CDR bytes, written and read with ``struct`` (the lockstep hot path).

rclpy converts every message it publishes or takes between C structs and Python objects; an
Odometry costs some 40 us to take and a 100-point JointTrajectory window over 1 ms. The nodes
publish pre-serialized bytes and subscribe raw, reading only the fields the loop needs. The
bytes are exactly the ROS 2 wire format (XCDR1 as rmw_fastrtps writes it: a 4-byte
encapsulation header, then each primitive aligned to its size counted from the end of that
header; strings as uint32 length with the NUL, sequences as uint32 count then the elements);
writers zero the padding, readers take either byte order. test/wire/test_cdr.py checks both
directions against rclpy's own (de)serialization.
"""

from __future__ import annotations

import struct

import numpy as np

from wmr_controller.common.constants import NS
from wmr_controller.common.errors import WmrError

LITTLE = b"\x00\x01\x00\x00"  # CDR_LE encapsulation
_I, _II, _D = struct.Struct("<I"), struct.Struct("<iI"), struct.Struct("<d")
_ZERO_COVARIANCE = bytes(36 * 8)


class CdrError(WmrError, ValueError):
    """Bytes that are not a message of the expected type (truncated, inconsistent)."""


# ---- writing ----------------------------------------------------------------------------------
class Writer:
    """Little-endian CDR into a bytearray; offsets count from after the encapsulation."""

    __slots__ = ("buf",)

    def __init__(self):
        self.buf = bytearray(LITTLE)

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += bytes(pad)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += _I.pack(value)

    def time(self, t_ns: int) -> None:
        """builtin_interfaces/Time (or Duration) from integer ns."""
        self.align(4)
        sec, nanosec = divmod(int(t_ns), NS)
        self.buf += _II.pack(sec, nanosec)

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def strings(self, texts) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, values) -> None:
        """A fixed-size float64 array (no count)."""
        if len(values):
            self.align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)

    def double_seq(self, values) -> None:
        self.u32(len(values))
        self.doubles(values)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        self.time(stamp_ns)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return bytes(self.buf)


class OdometryWriter:
    """nav_msgs/Odometry with fixed frames and zero covariances: only the stamp, the pose and
    the twist change from one message to the next (one struct.pack)."""

    def __init__(self, frame_id: str, child_frame_id: str):
        w = Writer()
        w.header(0, frame_id)
        w.string(child_frame_id)
        w.align(8)
        middle = bytes(w.buf[12:])  # the frames and the padding after the stamp
        n = len(middle)
        self._struct = struct.Struct(f"<4siI{n}s7d288s6d288s")
        self._middle = middle

    def encode(self, stamp_ns: int, position, orientation, linear, angular) -> bytes:
        """position (x, y, z), orientation (x, y, z, w), twist linear and angular (x, y, z)."""
        sec, nanosec = divmod(int(stamp_ns), NS)
        return self._struct.pack(
            LITTLE,
            sec,
            nanosec,
            self._middle,
            *position,
            *orientation,
            _ZERO_COVARIANCE,
            *linear,
            *angular,
            _ZERO_COVARIANCE,
        )


def clock_cdr(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    sec, nanosec = divmod(int(t_ns), NS)
    return LITTLE + _II.pack(sec, nanosec)


def joint_state_cdr(stamp_ns: int, frame_id: str, names, position, velocity, effort) -> bytes:
    """sensor_msgs/JointState."""
    return JointStateWriter(frame_id, names).encode(stamp_ns, position, velocity, effort)


class JointStateWriter:
    """sensor_msgs/JointState with a fixed frame and fixed joint names: the strings are
    written once, each message is one struct.pack of the stamp and the three sequences."""

    def __init__(self, frame_id: str, names):
        w = Writer()
        w.header(0, frame_id)
        w.strings(list(names))
        w.align(4)
        self._middle = bytes(w.buf[12:])  # after the stamp: frame, names, padding
        self._start = len(w.buf) - 4  # where the position count goes (4-aligned)
        self._structs: dict[tuple[int, int, int], struct.Struct] = {}

    def _struct(self, counts) -> struct.Struct:
        fmt, at = f"<4siI{len(self._middle)}s", self._start
        for n in counts:
            pad = -(at + 4) % 8 if n else 0
            fmt += f"I{pad}x{n}d"
            at += 4 + pad + 8 * n
        return struct.Struct(fmt)

    def encode(self, stamp_ns: int, position, velocity, effort) -> bytes:
        counts = (len(position), len(velocity), len(effort))
        packer = self._structs.get(counts)
        if packer is None:
            packer = self._structs[counts] = self._struct(counts)
        sec, nanosec = divmod(int(stamp_ns), NS)
        return packer.pack(
            LITTLE,
            sec,
            nanosec,
            self._middle,
            counts[0],
            *position,
            counts[1],
            *velocity,
            counts[2],
            *effort,
        )


def command_cdr(label: str, values) -> bytes:
    """std_msgs/Float64MultiArray: one dimension (label, size = stride = len(values)), the
    values (the lockstep command: label ``controller@t_ns``)."""
    text = label.encode()
    n, count = len(text) + 1, len(values)
    pad = -(8 + n) % 4  # after the label, to the dimension's size
    at = 8 + n + pad + 16  # the data count is at at - 4; the values 8-aligned after it
    pad2 = -at % 8 if count else 0
    fmt = f"<4sII{n}s{pad}xIIII{pad2}x{count}d"  # struct NUL-pads the label: its terminator
    return struct.pack(fmt, LITTLE, 1, n, text, count, count, 0, count, *values)


def time_reference_cdr(stamp_ns: int, frame_id: str, time_ref_ns: int, source: str) -> bytes:
    """sensor_msgs/TimeReference."""
    return TimeReferenceWriter(frame_id, source).encode(stamp_ns, time_ref_ns)


class TimeReferenceWriter:
    """sensor_msgs/TimeReference with a fixed frame and source (a lockstep acknowledgement
    of one kind): each message is one struct.pack of the two times."""

    def __init__(self, frame_id: str, source: str):
        w = Writer()
        w.string(frame_id)
        w.align(4)
        frame = bytes(w.buf[4:])  # after the stamp (4-aligned already): frame and padding
        w = Writer()
        w.string(source)
        self._struct = struct.Struct(f"<4siI{len(frame)}siI{len(w.buf) - 4}s")
        self._frame, self._source = frame, bytes(w.buf[4:])

    def encode(self, stamp_ns: int, time_ref_ns: int) -> bytes:
        sec, nanosec = divmod(int(stamp_ns), NS)
        ref_sec, ref_nanosec = divmod(int(time_ref_ns), NS)
        return self._struct.pack(
            LITTLE, sec, nanosec, self._frame, ref_sec, ref_nanosec, self._source
        )


def trajectory_cdr(stamp_ns: int, frame_id: str, joint_names, offsets_ns, q, dq, d2q) -> bytes:
    """trajectory_msgs/JointTrajectory: point j at stamp + offsets_ns[j] with q[j], dq[j],
    d2q[j] (arrays (n, joints)) and no effort."""
    q, dq, d2q = (np.asarray(a, dtype="<f8") for a in (q, dq, d2q))
    n, joints = q.shape
    w = Writer()
    w.header(stamp_ns, frame_id)
    w.strings(joint_names)
    w.u32(n)
    if n == 0:
        return w.bytes()

    def point(j):
        for rows in (q, dq, d2q):
            w.double_seq(rows[j].tolist())
        w.u32(0)  # effort
        w.time(int(offsets_ns[j]))

    point(0)
    if n == 1 or joints == 0 or (len(w.buf) - 4) % 8 != 4:
        for j in range(1, n):
            point(j)
        return w.bytes()
    # Every later point starts 4 past an 8-byte boundary (a point of 3 sequences of doubles,
    # an empty one and a duration ends so): the same layout each time, built as one block:
    # [count][values] [count][pad][values] [count][pad][values] [0] [sec][nanosec]
    m, size = n - 1, 32 + 24 * joints
    block = np.zeros((m, size), dtype=np.uint8)
    count = np.frombuffer(_I.pack(joints), np.uint8)
    at = 0
    for k, rows in enumerate((q, dq, d2q)):
        block[:, at : at + 4] = count
        at += 4 if k == 0 else 8
        block[:, at : at + 8 * joints] = np.ascontiguousarray(rows[1:]).view(np.uint8)
        at += 8 * joints
    at += 4  # the effort count, 0
    sec, nanosec = np.divmod(np.asarray(offsets_ns[1:], dtype=np.int64), NS)
    block[:, at : at + 4] = sec.astype("<i4").reshape(m, 1).view(np.uint8)
    block[:, at + 4 : at + 8] = nanosec.astype("<u4").reshape(m, 1).view(np.uint8)
    return w.bytes() + block.tobytes()


# ---- reading ----------------------------------------------------------------------------------
class Reader:
    """A cursor over CDR bytes of either byte order."""

    __slots__ = ("data", "pos", "order", "_u32", "_time")

    def __init__(self, data: bytes):
        if len(data) < 4 or data[0] != 0 or data[1] > 1:
            raise CdrError("not a CDR payload (encapsulation header)")
        self.data = data
        self.pos = 4
        self.order = "<" if data[1] == 1 else ">"
        self._u32 = struct.Struct(self.order + "I")
        self._time = struct.Struct(self.order + "iI")

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def u32(self) -> int:
        self.align(4)
        try:
            (value,) = self._u32.unpack_from(self.data, self.pos)
        except struct.error:
            raise CdrError("truncated") from None
        self.pos += 4
        return value

    def time_ns(self) -> int:
        self.align(4)
        try:
            sec, nanosec = self._time.unpack_from(self.data, self.pos)
        except struct.error:
            raise CdrError("truncated") from None
        self.pos += 8
        return sec * NS + nanosec

    def string(self) -> str:
        n = self.u32()
        end = self.pos + n
        if n == 0 or end > len(self.data):
            raise CdrError("truncated or unterminated string")
        text = self.data[self.pos : end - 1]
        self.pos = end
        return text.decode(errors="replace")

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.count(4))]

    def count(self, min_element_size: int) -> int:
        """A sequence's element count, checked against the bytes left."""
        n = self.u32()
        if n * min_element_size > len(self.data) - self.pos:
            raise CdrError(f"sequence of {n} longer than the message")
        return n

    def doubles(self, n: int) -> tuple[float, ...]:
        if n == 0:
            return ()
        self.align(8)
        try:
            values = struct.unpack_from(f"{self.order}{n}d", self.data, self.pos)
        except struct.error:
            raise CdrError("truncated") from None
        self.pos += 8 * n
        return values

    def double_seq(self) -> tuple[float, ...]:
        return self.doubles(self.count(8))

    def skip_doubles(self, n: int) -> None:
        """Past n float64 that are not needed (there must be that many)."""
        self.align(8)
        self.pos += 8 * n
        if self.pos > len(self.data):
            raise CdrError("truncated")


_ODOMETRY_LE, _ODOMETRY_BE = (struct.Struct(f"{o}7d288x6d288x") for o in "<>")


def read_odometry(data: bytes):
    """(stamp ns, position (x, y, z), orientation (x, y, z, w), linear, angular) of a
    nav_msgs/Odometry (twist in child_frame_id)."""
    r = Reader(data)
    stamp = r.time_ns()
    r.string()
    r.string()
    r.align(8)
    try:  # pose, its covariance (skipped), twist, its covariance (skipped): one unpack
        v = (_ODOMETRY_LE if r.order == "<" else _ODOMETRY_BE).unpack_from(data, r.pos)
    except struct.error:
        raise CdrError("truncated") from None
    return stamp, v[0:3], v[3:7], v[7:10], v[10:13]


def read_command(data: bytes) -> tuple[str, tuple[float, ...]]:
    """(first dimension's label or '', data) of a std_msgs/Float64MultiArray."""
    r = Reader(data)
    label = ""
    for k in range(r.count(12)):
        text = r.string()
        r.u32()
        r.u32()
        if k == 0:
            label = text
    r.u32()  # data_offset
    return label, r.double_seq()


def read_joint_state(data: bytes):
    """(stamp ns, frame_id, names, position, velocity, effort) of a sensor_msgs/JointState."""
    r = Reader(data)
    stamp = r.time_ns()
    frame = r.string()
    names = r.strings()
    return stamp, frame, names, r.double_seq(), r.double_seq(), r.double_seq()


def read_time_reference(data: bytes) -> tuple[int, str, int, str]:
    """(header stamp ns, header frame_id, time_ref ns, source) of a sensor_msgs/TimeReference."""
    r = Reader(data)
    stamp = r.time_ns()
    frame = r.string()
    time_ref = r.time_ns()
    return stamp, frame, time_ref, r.string()


def read_clock(data: bytes) -> int:
    return Reader(data).time_ns()


_STAMP = (struct.Struct(">iI"), struct.Struct("<iI"))  # by bit 0 of the encapsulation kind


def read_stamp(data: bytes) -> int:
    """The header stamp (ns) of a message that starts with a std_msgs/Header (a Clock: its
    time): int32 sec, uint32 nanosec right after the encapsulation header, whose kind (XCDR1
    or XCDR2, plain or with parameter lists) gives the byte order in its lowest bit."""
    if len(data) < 12 or data[0] != 0:
        raise CdrError("not a CDR payload with a stamp (too short, or no encapsulation header)")
    sec, nanosec = _STAMP[data[1] & 1].unpack_from(data, 4)
    return sec * NS + nanosec


class TrajectoryPoints:
    """A trajectory_msgs/JointTrajectory as read: stamp, joint names, per point the
    time_from_start (ns) and the positions, velocities, accelerations: ``values`` (n, 3,
    joints) when every point has ``joints`` of each (and no effort), else None; ``points``
    as tuples in either case."""

    __slots__ = ("stamp_ns", "frame_id", "joint_names", "offsets_ns", "values", "_points")

    def __init__(self, stamp_ns, frame_id, joint_names, offsets_ns, values=None, points=None):
        self.stamp_ns, self.frame_id, self.joint_names = stamp_ns, frame_id, joint_names
        self.offsets_ns, self.values, self._points = offsets_ns, values, points

    @property
    def count(self) -> int:
        """How many points (without building ``points``)."""
        return len(self.values) if self._points is None else len(self._points)

    @property
    def points(self) -> list:
        if self._points is None:
            self._points = [tuple(map(tuple, p)) for p in self.values.tolist()]
        return self._points


def read_trajectory(data: bytes, max_points: int) -> TrajectoryPoints:
    """A JointTrajectory; for more than ``max_points`` points only their count is read
    (``points`` then holds that many None)."""
    r = Reader(data)
    stamp = r.time_ns()
    frame = r.string()
    names = r.strings()
    n = r.count(24)  # four empty sequences and a duration at least
    if n > max_points:
        return TrajectoryPoints(stamp, frame, names, [], points=[None] * n)
    points, offsets = [], []

    def point():
        positions, velocities, accelerations = r.double_seq(), r.double_seq(), r.double_seq()
        effort = r.double_seq()
        offsets.append(r.time_ns())
        points.append((positions, velocities, accelerations))
        return len(positions), effort

    if n == 0:
        return TrajectoryPoints(stamp, frame, names, offsets, points=points)
    joints, effort = point()
    block = (
        _regular_block(r, n - 1, joints)
        if not effort and points[0][1:] and all(len(v) == joints for v in points[0][1:])
        else None
    )
    if block is None:
        for _ in range(n - 1):
            point()
        return TrajectoryPoints(stamp, frame, names, offsets, points=points)
    values, more = block
    first = np.array(points[0], dtype=float).reshape(1, 3, joints)
    offsets = np.concatenate((np.array(offsets, dtype=np.int64), more))
    return TrajectoryPoints(stamp, frame, names, offsets, np.concatenate((first, values)))


def _regular_block(r: Reader, m: int, joints: int):
    """The m points after the first as one numpy view, when they all have ``joints`` values
    in each of their three sequences and no effort (the layout trajectory_cdr writes);
    (values (m, 3, joints), offsets ns) or None."""
    size = 32 + 24 * joints
    rest = len(r.data) - r.pos
    if m == 0 or (r.pos - 4) % 8 != 4 or rest < m * size:  # (rclpy leaves bytes after)
        return None
    o = r.order
    fields = [("c0", o + "u4"), ("v0", o + "f8", (joints,))]
    fields += [("c1", o + "u4"), ("p1", "V4"), ("v1", o + "f8", (joints,))]
    fields += [("c2", o + "u4"), ("p2", "V4"), ("v2", o + "f8", (joints,))]
    fields += [("effort", o + "u4"), ("sec", o + "i4"), ("nanosec", o + "u4")]
    block = np.frombuffer(r.data, dtype=np.dtype(fields), count=m, offset=r.pos)
    if block.dtype.itemsize != size or not (
        np.all(block["c0"] == joints)
        and np.all(block["c1"] == joints)
        and np.all(block["c2"] == joints)
        and not np.any(block["effort"])
    ):
        return None
    values = np.stack((block["v0"], block["v1"], block["v2"]), axis=1).astype(float)
    offsets = block["sec"].astype(np.int64) * NS + block["nanosec"]
    r.pos += m * size
    return values, offsets

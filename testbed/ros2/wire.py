"""The hot path's messages as their serialized (CDR) bytes: read and written without rclpy's message objects.

Each control step a robot node receives two ``nav_msgs/Odometry`` (its odometry and its reference)
and sends a ``Twist`` and a ``Vector3Stamped``; the world sends and receives the same per robot.
Taking a message as a Python object costs rclpy a deserialization and a conversion that builds
some twenty nested objects and two 36-element covariance arrays (~3 times the CPU of taking its
bytes, measured here); publishing an object converts and serializes it. The nodes subscribe with
``raw=True`` and publish ``bytes`` instead: the fields they read are at offsets the CDR layout
gives, and the messages they send are templates serialized once by rclpy whose numbers are
written in place. Same topics, same types, the same bytes on the wire as the objects would give.

CDR (the DDS wire encoding; OMG DDS-XTypes 7.4): a 4-byte encapsulation header (representation
id, options), then the fields in declaration order, each primitive aligned to its size from the
start of the data — to at most 4 bytes in XCDR2 (``PLAIN_CDR2``). A string is a uint32 length
(its NUL included) and its bytes. Little- and big-endian CDR and XCDR2 are read here; a message
in any other representation is handed to rclpy's ``deserialize_message`` (``Unreadable``).

Imports rclpy: import only after ``testbed.ros2.environment.ensure_loadable()``.
"""

from __future__ import annotations

import struct

from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

_REPRESENTATIONS = {0x0000: (">", 8), 0x0001: ("<", 8),    # CDR_BE, CDR_LE (XCDR1)
                    0x0006: (">", 4), 0x0007: ("<", 4)}    # PLAIN_CDR2_BE, PLAIN_CDR2_LE (XCDR2)
HEADER = 4   # the encapsulation header; CDR aligns from the byte after it


class Unreadable(ValueError):
    """Bytes in an encapsulation this module does not read."""


def _encoding(buf: bytes) -> tuple[str, int]:
    try:
        return _REPRESENTATIONS[(buf[0] << 8) | buf[1]]
    except (KeyError, IndexError):
        raise Unreadable(f"CDR representation {bytes(buf[:2]).hex()} not read here") from None


def _align(pos: int, size: int) -> int:
    return pos + (-pos % size)


def _string(buf: bytes, pos: int, order: str) -> tuple[str, int]:
    """(the string at data offset ``pos``, the offset after it)."""
    pos = _align(pos, 4)
    (n,) = struct.unpack_from(order + "I", buf, HEADER + pos)
    start = HEADER + pos + 4
    return buf[start:start + max(n - 1, 0)].decode(), pos + 4 + n


def _stamped(buf: bytes) -> tuple[str, tuple[int, int], str, int]:
    """A message that starts with a std_msgs/Header: (byte order, (sec, nanosec), frame_id, the
    data offset after it); ``Unreadable`` for an encapsulation not read here."""
    order, _ = _encoding(buf)
    sec, nanosec = struct.unpack_from(order + "iI", buf, HEADER)
    frame_id, pos = _string(buf, 8, order)
    return order, (sec, nanosec), frame_id, pos


def stamp(buf: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a serialized message that starts with a std_msgs/Header."""
    try:
        order, _ = _encoding(buf)
    except Unreadable:
        return _object_stamp(buf)
    return struct.unpack_from(order + "iI", buf, HEADER)


def _object_stamp(buf: bytes) -> tuple[int, int]:
    s = deserialize_message(buf, Odometry).header.stamp
    return s.sec, s.nanosec


class OdometryView:
    """The fields of a serialized ``nav_msgs/Odometry`` the nodes read: ``stamp`` (sec, nanosec),
    ``frame_id``, ``child_frame_id``, ``position`` (x, y), ``orientation`` (x, y, z, w), ``linear``
    (x, y) of the twist."""

    __slots__ = ("stamp", "frame_id", "child_frame_id", "position", "orientation", "linear")

    def __init__(self, buf: bytes):
        try:
            order, self.stamp, self.frame_id, pos = _stamped(buf)
        except Unreadable:
            self._from_object(deserialize_message(buf, Odometry))
            return
        _, align8 = _encoding(buf)
        self.child_frame_id, pos = _string(buf, pos, order)
        pos = HEADER + _align(pos, align8)
        # pose.pose.position (3), .orientation (4), pose.covariance (36), then twist.twist.linear (3)
        x, y, _, qx, qy, qz, qw = struct.unpack_from(order + "7d", buf, pos)
        self.position, self.orientation = (x, y), (qx, qy, qz, qw)
        self.linear = struct.unpack_from(order + "2d", buf, pos + 8 * (7 + 36))

    def _from_object(self, msg: Odometry) -> None:
        s, p, o, lin = msg.header.stamp, msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        self.stamp, self.frame_id, self.child_frame_id = (s.sec, s.nanosec), msg.header.frame_id, msg.child_frame_id
        self.position, self.orientation, self.linear = (p.x, p.y), (o.x, o.y, o.z, o.w), (lin.x, lin.y)


def twist(buf: bytes) -> tuple[float, float]:
    """(linear.x, angular.z) of a serialized ``geometry_msgs/Twist``: (v m/s, ω rad/s)."""
    try:
        order, _ = _encoding(buf)
    except Unreadable:
        msg = deserialize_message(buf, Twist)
        return msg.linear.x, msg.angular.z
    v, *_, omega = struct.unpack_from(order + "6d", buf, HEADER)
    return v, omega


def vector3_stamped(buf: bytes) -> tuple[tuple[int, int], float]:
    """((sec, nanosec), vector.x) of a serialized ``geometry_msgs/Vector3Stamped``."""
    try:
        order, when, _, pos = _stamped(buf)
    except Unreadable:
        msg = deserialize_message(buf, Vector3Stamped)
        return (msg.header.stamp.sec, msg.header.stamp.nanosec), msg.vector.x
    _, align8 = _encoding(buf)
    (x,) = struct.unpack_from(order + "d", buf, HEADER + _align(pos, align8))
    return when, x


class Template:
    """A message serialized once by rclpy, its fields written in place before each publish.

    ``fields``: name -> (struct format, data offset) of what ``write`` may change; the offsets are
    found by serializing the message with a distinct marker in each field (so they follow whatever
    layout rclpy's serializer uses, not one assumed here)."""

    def __init__(self, msg, fields: dict[str, tuple[str, object]]):
        """``msg``: the message with its constant fields set; ``fields``: name -> (struct format char
        ``d``/``i``/``I``, a setter ``f(msg, value)``) of the fields ``write`` sets."""
        self.buf = bytearray(serialize_message(msg))
        order, _ = _encoding(self.buf)
        probe_msg = deserialize_message(bytes(self.buf), type(msg))
        self.offsets = {}
        for k, (name, (fmt, setter)) in enumerate(fields.items()):
            marker = (-123456.789 - k) if fmt == "d" else (1_000_003 + 7919 * k)
            setter(probe_msg, marker)
            probe, packed = serialize_message(probe_msg), struct.pack(order + fmt, marker)
            at = probe.find(packed)
            if at < 0 or probe.find(packed, at + 1) >= 0:
                raise RuntimeError(f"{type(msg).__name__}.{name}: not found once in its serialized bytes")
            self.offsets[name] = (struct.Struct(order + fmt), at)

    def write(self, **values) -> bytes:
        for name, value in values.items():
            packer, at = self.offsets[name]
            packer.pack_into(self.buf, at, value)
        return bytes(self.buf)


def _set(path: str):
    *parents, leaf = path.split(".")

    def setter(msg, value):
        for p in parents:
            msg = getattr(msg, p)
        setattr(msg, leaf, value)
    return setter


def _fields(**paths: str) -> dict:
    return {name: (("i" if path.endswith(".sec") else "I" if path.endswith(".nanosec") else "d"), _set(path))
            for name, path in paths.items()}


ODOMETRY_FIELDS = _fields(sec="header.stamp.sec", nanosec="header.stamp.nanosec",
                          x="pose.pose.position.x", y="pose.pose.position.y",
                          qx="pose.pose.orientation.x", qy="pose.pose.orientation.y",
                          qz="pose.pose.orientation.z", qw="pose.pose.orientation.w",
                          vx="twist.twist.linear.x", vy="twist.twist.linear.y", wz="twist.twist.angular.z")
REFERENCE_FIELDS = _fields(sec="header.stamp.sec", nanosec="header.stamp.nanosec",
                           x="pose.pose.position.x", y="pose.pose.position.y",
                           vx="twist.twist.linear.x", vy="twist.twist.linear.y")
TWIST_FIELDS = _fields(v="linear.x", omega="angular.z")
RHO_FIELDS = _fields(sec="header.stamp.sec", nanosec="header.stamp.nanosec", rho="vector.x")

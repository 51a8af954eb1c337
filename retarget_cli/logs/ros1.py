"""Decoders for ROS 1 messages (``tf2_msgs/TFMessage``, ``sensor_msgs/JointState``), with rosbags.

A ROS 1 message carries its full definition beside it (a ``.bag`` connection's ``message_definition``;
MCAP's ``ros1msg`` schema encoding holds the same text): the types are registered from that text in
a rosbags typestore of their own and messages are read with ``Typestore.deserialize_ros1``, so a
bag's own (older or patched) definitions decode as written. Fields read are those of the ROS 2
path: ``transforms[].child_frame_id``, ``.header.frame_id``, ``.transform.translation`` (metres);
``name[]``, ``position[]`` (radians). ``msgtype`` may be spelled ``pkg/Type`` or ``pkg/msg/Type``.
A ``TFMessage`` whose definition has exactly the standard fields (``standard_tf``) is read by a small
``struct`` reader instead (the skeleton stream is every message of a bag's /tf; as ``cdr.py`` for ROS 2).
Frame names that are not valid UTF-8 differ between the two paths: the ``struct`` reader replaces each
bad run with U+FFFD, as ``cdr.py`` and the BVH reader do (the name then matches no skeleton joint and
is listed among the ignored frame names), while rosbags refuses the message (a one-line DecodeError).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ..errors import clipped
from . import cdr, decoders
from .decoders import DecodeError

SCHEMA_ENCODING = "ros1msg"
MESSAGE_ENCODING = "ros1"


def _full_name(msgtype: str) -> str:
    package, _, name = msgtype.partition("/")
    return f"{package}/msg/{name.rsplit('/', 1)[-1]}"


def message_decoder(msgtype: str, msgdef: str) -> Callable[[bytes], Any]:
    """bytes -> message object, with the types defined by ``msgdef`` (the ROS 1 definition text)."""
    name = _full_name(msgtype)
    typestore = get_typestore(Stores.EMPTY)
    try:
        typestore.register(get_types_from_msg(msgdef, name))
    except Exception as exc:  # rosbags' parser raises its own error types
        raise DecodeError(f"cannot parse ROS 1 definition of {msgtype!r} ({type(exc).__name__}: {clipped(str(exc))})") from None
    deserialize = typestore.deserialize_ros1

    def decode(data: bytes) -> Any:
        try:
            return deserialize(data, name)
        except Exception as exc:  # struct.error, IndexError, UnicodeDecodeError, ...
            raise DecodeError(f"ROS 1 decoding failed ({type(exc).__name__}: {clipped(str(exc))})") from None

    return decode


_F64 = ("float64", "x"), ("float64", "y"), ("float64", "z")
#: ``tf2_msgs/TFMessage`` as ROS 1 defines it (``cdr.message_layout`` spelling): the fast path's layout.
TF_LAYOUT = {
    "tf2_msgs/TFMessage": (("geometry_msgs/TransformStamped[]", "transforms"),),
    "geometry_msgs/TransformStamped": (("std_msgs/Header", "header"), ("string", "child_frame_id"),
                                       ("geometry_msgs/Transform", "transform")),
    "std_msgs/Header": (("uint32", "seq"), ("time", "stamp"), ("string", "frame_id")),
    "geometry_msgs/Transform": (("geometry_msgs/Vector3", "translation"), ("geometry_msgs/Quaternion", "rotation")),
    "geometry_msgs/Vector3": _F64,
    "geometry_msgs/Quaternion": (*_F64, ("float64", "w")),
}
_U32 = struct.Struct("<I")
_SEVEN_DOUBLES = struct.Struct("<7d")


def standard_tf(msgtype: str, msgdef: str) -> bool:
    """True if ``msgdef`` defines ``tf2_msgs/TFMessage`` with exactly ROS 1's standard fields."""
    try:
        found = cdr.message_layout(msgtype, msgdef)
    except (ValueError, IndexError):
        return False
    return all(found.get(name) == fields for name, fields in TF_LAYOUT.items())


def read_tf_message(data: bytes) -> tuple[list, list]:
    """Child frame names and flat translations of a standard ROS 1 ``TFMessage`` (little-endian, packed;
    strings are a uint32 length then the bytes). About 3x rosbags' ``deserialize_ros1`` of one transform."""
    try:
        (count,) = _U32.unpack_from(data, 0)
        pos = 4
        names, xyz = [], []
        for _ in range(count):
            (length,) = _U32.unpack_from(data, pos + 12)  # after seq, stamp: header.frame_id
            pos += 16 + length
            (length,) = _U32.unpack_from(data, pos)
            names.append(str(data[pos + 4:pos + 4 + length], "utf-8", "replace"))
            pos += 4 + length
            xyz += _SEVEN_DOUBLES.unpack_from(data, pos)[:3]
            pos += 56
    except struct.error as exc:
        raise DecodeError(f"ROS 1 TFMessage runs past the end of the message ({exc})") from None
    if pos != len(data):
        raise DecodeError(f"ROS 1 TFMessage has {len(data) - pos} bytes after its last transform")
    return names, xyz


def skeleton(msgtype: str, msgdef: str) -> decoders.SkeletonDecoder:
    """The fast reader when the bag's definition is the standard TFMessage, else rosbags' generic decoder."""
    if standard_tf(msgtype, msgdef):
        def fast(data: bytes) -> tuple[list, list, None]:
            names, xyz = read_tf_message(data)
            return names, xyz, None

        return fast
    return decoders.object_skeleton(message_decoder(msgtype, msgdef))


def parents(msgtype: str, msgdef: str) -> Callable[[bytes], list]:
    return decoders.object_parents(message_decoder(msgtype, msgdef))


def joints(msgtype: str, msgdef: str) -> decoders.JointDecoder:
    return decoders.object_joints(message_decoder(msgtype, msgdef))


def poses(msgtype: str, msgdef: str) -> decoders.PoseDecoder:
    """Local poses of a TFMessage (a transform tree: ``decoders.object_poses``), with rosbags."""
    return decoders.object_poses(message_decoder(msgtype, msgdef))

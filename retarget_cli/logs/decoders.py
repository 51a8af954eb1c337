"""Message decoders: raw message bytes to plain Python lists, chosen by the schema in the file.

Two message kinds, each with a JSON and a ROS 2 (CDR) decoder:

- skeleton (``foxglove.FrameTransforms`` or single ``foxglove.FrameTransform`` / ``tf2_msgs/msg/TFMessage``
  or ``foxglove_msgs/msg/FrameTransforms``):
  ``bytes -> (frame names, flat translations [x0, y0, z0, x1, ...] metres, confidences or None)``;
- joint states (``foxglove.JointStates`` / ``sensor_msgs/msg/JointState``):
  ``bytes -> (joint names, positions)`` with NaN (or None) where a joint carries no position.

Decoders raise ``DecodeError`` (or KeyError/TypeError/ValueError from malformed content); the
reader turns those into one-line errors naming topic and message index. Value types are checked
afterwards, vectorised, by the reader. What the formats allow is accepted: extra fields, missing
translation axes (0 as in the schema's defaults), the pre-2022 Foxglove ``transform.translation``
nesting (also the JSON of a ROS 2 ``TFMessage``, parent in ``header.frame_id``), per-transform
``confidence`` fields, ROS-style JSON joint states (``name[]``, ``position[]``), JointStates with
no position arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import orjson
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from ..errors import clipped
from . import cdr, schemas

SkeletonDecoder = Callable[[bytes], tuple[list, list, list | None]]
JointDecoder = Callable[[bytes], tuple[list, Any]]

_NAN = float("nan")


class DecodeError(ValueError):
    """A message does not have the layout its schema promises."""


def guarded(decoder: Callable[[bytes], Any], what: str) -> Callable[[bytes], Any]:
    """``decoder`` whose failures (a library's assorted exception types) are DecodeErrors saying
    ``<what> decoding failed (<type>: <message>)``."""
    def decode(data: bytes) -> Any:
        try:
            return decoder(data)
        except Exception as exc:
            raise DecodeError(f"{what} decoding failed ({type(exc).__name__}: {clipped(str(exc))})") from None

    return decode


def _loads(data: bytes) -> Any:
    try:
        return orjson.loads(data)
    except orjson.JSONDecodeError as error:
        if "depth limit" in str(error):  # bounded nesting: the stdlib would recurse until RecursionError
            raise DecodeError("invalid JSON (nested deeper than 1024 levels)") from None
        # The stdlib also reads NaN/Infinity tokens, so such values reach the finiteness check
        # (and get a precise message) instead of failing as unparseable JSON.
        import json

        try:
            return json.loads(data)
        except (ValueError, UnicodeDecodeError) as exc:
            raise DecodeError(f"invalid JSON ({exc})") from None
        except RecursionError:  # orjson stops at 1024 levels; the stdlib recurses until Python's limit
            raise DecodeError("invalid JSON (nested deeper than 1024 levels)") from None


def json_skeleton(data: bytes) -> tuple[list, list, list | None]:
    transforms = _loads(data)["transforms"]
    if not isinstance(transforms, list):
        raise DecodeError("'transforms' is not an array")
    return _transforms(transforms)


def json_transform(data: bytes) -> tuple[list, list, list | None]:
    """A single ``foxglove.FrameTransform`` per message (the reader groups them into frames)."""
    return _transforms([_loads(data)])


def _transforms(transforms: list) -> tuple[list, list, list | None]:
    names = []
    xyz: list = []
    confidences = None
    for index, transform in enumerate(transforms):
        names.append(transform["child_frame_id"])
        translation = transform.get("translation")
        if translation is None:
            translation = (transform.get("transform") or {}).get("translation") or {}
        xyz += (translation.get("x", 0.0), translation.get("y", 0.0), translation.get("z", 0.0))
        if "confidence" in transform:
            if confidences is None:
                confidences = [_NAN] * index
            confidences.append(transform["confidence"])
        elif confidences is not None:
            confidences.append(_NAN)
    return names, xyz, confidences


def json_parents(data: bytes) -> list:
    """Parent frame ids of a FrameTransforms or single FrameTransform message (messages with new names)."""
    message = _loads(data)
    transforms = message["transforms"] if "transforms" in message else [message]
    return [transform.get("parent_frame_id", (transform.get("header") or {}).get("frame_id")) for transform in transforms]


PoseDecoder = Callable[[bytes], tuple[list, list, list]]
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def json_poses(single: bool) -> PoseDecoder:
    """``bytes -> (child frame ids, parent frame ids, flat [tx, ty, tz, qx, qy, qz, qw, ...])`` of a
    FrameTransforms (or, ``single``, one FrameTransform) message: a transform tree's local poses (a
    missing rotation is the identity, a missing axis 0, as the schemas' defaults)."""

    def poses(data: bytes) -> tuple[list, list, list]:
        message = _loads(data)
        transforms = [message] if single else message["transforms"]
        if not isinstance(transforms, list):
            raise DecodeError("'transforms' is not an array")
        children, parents, values = [], [], []
        for transform in transforms:
            nested = transform.get("transform") or {}
            translation = transform.get("translation") or nested.get("translation") or {}
            rotation = transform.get("rotation") or nested.get("rotation") or _IDENTITY
            children.append(transform["child_frame_id"])
            parents.append(transform.get("parent_frame_id", (transform.get("header") or {}).get("frame_id")))
            values += (translation.get("x", 0.0), translation.get("y", 0.0), translation.get("z", 0.0),
                       rotation.get("x", 0.0), rotation.get("y", 0.0), rotation.get("z", 0.0), rotation.get("w", 1.0))
        return children, parents, values

    return poses


def object_poses(decode: Callable[[bytes], Any]) -> PoseDecoder:
    """Local poses (see ``json_poses``) from a generic decoder (``TransformStamped`` or foxglove
    ``FrameTransform`` objects): ROS 2 (``mcap_ros2``), ROS 1 (rosbags) and protobuf."""

    def poses(data: bytes) -> tuple[list, list, list]:
        children, parents, values = [], [], []
        for t in decode(data).transforms:
            p = _translation(t)
            q = _rotation(t)
            children.append(t.child_frame_id)
            parents.append(_parent(t))
            values += (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        return children, parents, values

    return poses


def ros2_poses(schema: Schema) -> PoseDecoder:
    return object_poses(_generic_decoder(schema))


def _rotation(transform: Any) -> Any:
    if hasattr(transform, "transform"):
        return transform.transform.rotation
    if hasattr(transform, "HasField") and not transform.HasField("rotation"):  # protobuf: unset is the identity
        return _Identity
    return transform.rotation


class _Identity:
    x = y = z = 0.0
    w = 1.0


def ros2_parents(schema: Schema) -> Callable[[bytes], list]:
    """Parent frame ids (``header.frame_id``) of a TFMessage, via the generic decoder.

    Called only for messages that bring a frame name not seen before (about 15 per tracked user
    in a per-joint log), so the generic decoder is built once, on the first call.
    """
    decoder: list[Callable[[bytes], Any]] = []

    def parents(data: bytes) -> list:
        if not decoder:
            decoder.append(_generic_decoder(schema))
        return [_parent(t) for t in decoder[0](data).transforms]

    return parents


def json_joints(data: bytes) -> tuple[list, list]:
    message = _loads(data)
    joints = message.get("joints")
    if joints is None and "name" in message:  # ROS-style JSON (rosbridge, foxglove_bridge)
        names, positions = message["name"], message.get("position") or []
        if not isinstance(names, list) or not isinstance(positions, list):  # list("/j1") would be 3 names
            raise DecodeError("'name' and 'position' must be arrays")
        return list(names), list(positions)
    if not isinstance(joints, list):
        raise DecodeError("'joints' is not an array")
    names = [joint["name"] for joint in joints]
    positions = [joint.get("position") for joint in joints]
    return names, positions


def _parent(transform: Any) -> Any:
    """Parent frame of a ``TransformStamped`` (``header.frame_id``) or foxglove ``FrameTransform``."""
    return transform.header.frame_id if hasattr(transform, "header") else transform.parent_frame_id


def _translation(transform: Any) -> Any:
    return transform.transform.translation if hasattr(transform, "transform") else transform.translation


def ros2_skeleton(schema: Schema) -> SkeletonDecoder:
    """``TFMessage`` (hand-written fast path when the layout is standard) or ``foxglove_msgs/msg/FrameTransforms``."""
    is_tf = schemas.SCHEMA_ALIASES.get(schema.name, schema.name) == schemas.TF_MESSAGE
    if is_tf and cdr.standard_layout(schemas.TF_MESSAGE, schema.data.decode("utf-8", "replace")):
        def fast(data: bytes) -> tuple[list, list, None]:
            try:
                names, xyz = cdr.read_tf_message(data)
            except cdr.CdrError as exc:
                raise DecodeError(str(exc)) from None
            return names, xyz, None

        return fast
    return object_skeleton(_generic_decoder(schema))


def object_skeleton(decode: Callable[[bytes], Any]) -> SkeletonDecoder:
    """A skeleton decoder from a generic one (bytes -> message object with ``transforms[]`` of
    ``TransformStamped`` or foxglove ``FrameTransform``): the ROS 2 generic path and ROS 1 (``ros1``)."""

    def generic(data: bytes) -> tuple[list, list, None]:
        transforms = decode(data).transforms
        translations = [_translation(t) for t in transforms]
        return [t.child_frame_id for t in transforms], [v for p in translations for v in (p.x, p.y, p.z)], None

    return generic


def object_parents(decode: Callable[[bytes], Any]) -> Callable[[bytes], list]:
    """Parent frame ids from a generic decoder (see ``object_skeleton``)."""
    return lambda data: [_parent(t) for t in decode(data).transforms]


def ros2_joints(schema: Schema) -> JointDecoder:
    if cdr.standard_layout(schemas.JOINT_STATE, schema.data.decode("utf-8", "replace")):
        def fast(data: bytes) -> tuple[list, Any]:
            try:
                return cdr.read_joint_state(data)
            except cdr.CdrError as exc:
                raise DecodeError(str(exc)) from None

        return fast
    return object_joints(_generic_decoder(schema))


def object_joints(decode: Callable[[bytes], Any]) -> JointDecoder:
    """A joint-state decoder from a generic one (bytes -> object with ``name[]``, ``position[]``)."""

    def generic(data: bytes) -> tuple[list, Any]:
        message = decode(data)
        return list(message.name), list(message.position)

    return generic


def _generic_decoder(schema: Schema) -> Callable[[bytes], Any]:
    try:
        decoder = DecoderFactory().decoder_for("cdr", schema)
    except Exception as exc:  # the vendored rosidl parser raises assorted types
        raise DecodeError(f"cannot parse ROS 2 schema {schema.name!r} ({exc})") from None
    if decoder is None:
        raise DecodeError(f"cannot parse ROS 2 schema {schema.name!r}")
    return guarded(decoder, "CDR")  # struct.error, IndexError, UnicodeDecodeError, ...

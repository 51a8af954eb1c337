"""Decoders for the Foxglove schemas in protobuf encoding (what the Foxglove SDK writes by default).

``foxglove.open_mcap`` with ``FrameTransformsChannel`` / ``FrameTransformChannel`` /
``JointStatesChannel`` stores schema encoding ``protobuf`` (a ``FileDescriptorSet``) and message
encoding ``protobuf``. The message classes are built from the schema stored in the file by
``mcap_protobuf.decoder.DecoderFactory`` (the maintained decoder; it caches one class per schema),
so a file from any SDK version decodes with its own definitions. Fields read are the same as the
JSON path (``decoders``): ``transforms[].child_frame_id``, ``.parent_frame_id``,
``.translation.{x,y,z}`` (metres); ``joints[].name``, ``.position`` (radians). Proto3 scalars have no
presence unless declared ``optional``: the SDK's ``JointState.position`` is (a joint given without a
position is NaN, as in JSON); in a schema where it is not, a missing position reads as 0.0, as every
protobuf reader sees it.

Same signatures as ``decoders``: skeleton ``bytes -> (names, flat xyz, None)``, parents
``bytes -> [parent ids]``, joints ``bytes -> (names, positions)`` (sequences). Errors are ``DecodeError``.

The standard layouts (the SDK's, checked on the descriptor built from the file: ``protowire.standard_kind``)
are read by the hand-written wire reader ``protowire``; a message it does not decode (malformed, or
wire features it leaves to protobuf) goes to the generic decoder, which reads it or raises, so the
result is protobuf's for any bytes. Other layouts use the generic decoder only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from . import protowire, schemas
from .decoders import DecodeError, guarded

ENCODING = "protobuf"
_NAN = float("nan")


def _message_decoder(schema: Schema) -> tuple[Callable[[bytes], Any], str | None]:
    """The generic decoder (guarded) and the wire reader's kind for the schema (None: generic only)."""
    try:
        decoder = DecoderFactory().decoder_for(ENCODING, schema)
        # The descriptor mcap_protobuf built from the file's FileDescriptorSet, of an empty message.
        kind = protowire.standard_kind(decoder(b"").DESCRIPTOR) if decoder is not None else None
    except Exception as exc:  # descriptor errors from a damaged FileDescriptorSet
        raise DecodeError(f"cannot build protobuf schema {schema.name!r} ({type(exc).__name__}: {exc})") from None
    if decoder is None:
        raise DecodeError(f"schema {schema.name!r} is not a protobuf schema (encoding {schema.encoding!r})")
    return guarded(decoder, "protobuf"), kind  # google.protobuf.message.DecodeError and friends


def _or_generic(wire: Callable[[bytes], Any], generic: Callable[[bytes], Any]) -> Callable[[bytes], Any]:
    """``wire``, handing a message it does not decode to ``generic`` (values, or DecodeError)."""

    def read(data: bytes) -> Any:
        try:
            return wire(data)
        except protowire.WireError:
            return generic(data)

    return read


def _transforms_of(schema: Schema, decode: Callable[[bytes], Any]) -> Callable[[bytes], Any]:
    if schemas.SCHEMA_ALIASES.get(schema.name, schema.name) == schemas.FRAME_TRANSFORM:
        return lambda data: (decode(data),)
    return lambda data: decode(data).transforms


def skeleton(schema: Schema) -> Callable[[bytes], tuple[Any, Any, None]]:
    """``foxglove.FrameTransforms`` (or one ``foxglove.FrameTransform`` per message). The returned
    function's ``wire`` is the ``protowire.TransformsReader`` used (None: the generic decoder only)."""
    decode, kind = _message_decoder(schema)
    transforms_of = _transforms_of(schema, decode)

    def generic(data: bytes) -> tuple[list, list, None]:
        transforms = transforms_of(data)
        translations = [t.translation for t in transforms]
        return [t.child_frame_id for t in transforms], [v for p in translations for v in (p.x, p.y, p.z)], None

    if kind not in (schemas.FRAME_TRANSFORMS, schemas.FRAME_TRANSFORM):
        generic.wire = None  # type: ignore[attr-defined]
        return generic
    reader = protowire.TransformsReader(single=kind == schemas.FRAME_TRANSFORM)

    def read(data: bytes) -> tuple[Any, Any, None]:
        try:
            names, xyz = reader(data)
        except protowire.WireError:  # left to protobuf: its values, or DecodeError
            return generic(data)
        return names, xyz, None

    read.wire = reader  # type: ignore[attr-defined]
    return read


def parents(schema: Schema) -> Callable[[bytes], list]:
    decode, kind = _message_decoder(schema)
    transforms_of = _transforms_of(schema, decode)

    def generic(data: bytes) -> list:
        return [t.parent_frame_id for t in transforms_of(data)]

    if kind not in (schemas.FRAME_TRANSFORMS, schemas.FRAME_TRANSFORM):
        return generic
    single = kind == schemas.FRAME_TRANSFORM
    return _or_generic(lambda data: protowire.read_parents(data, single), generic)


def joints(schema: Schema) -> Callable[[bytes], tuple[Any, Any]]:
    """``foxglove.JointStates``: names and positions (radians). ``wire`` as for ``skeleton``."""
    decode, kind = _message_decoder(schema)

    presence: list[bool] = []  # whether JointState.position is optional (known after the first message)

    def generic(data: bytes) -> tuple[list, list]:
        message = decode(data)
        joints = message.joints
        if not presence and joints:
            presence.append(joints[0].DESCRIPTOR.fields_by_name["position"].has_presence)
        if presence and presence[0]:
            return [j.name for j in joints], [j.position if j.HasField("position") else _NAN for j in joints]
        return [j.name for j in joints], [j.position for j in joints]

    if kind != schemas.JOINT_STATES:
        generic.wire = None  # type: ignore[attr-defined]
        return generic
    reader = protowire.JointStatesReader()
    read = _or_generic(reader, generic)
    read.wire = reader  # type: ignore[attr-defined]
    return read


def poses(schema: Schema) -> Callable[[bytes], tuple[list, list, list]]:
    """Local poses of a FrameTransforms (or FrameTransform) message, for a transform tree
    (``decoders.object_poses``; generic decoder only: tree files are read twice, this pass is not hot)."""
    from .decoders import object_poses

    decode, _ = _message_decoder(schema)
    transforms_of = _transforms_of(schema, decode)

    class _Message:
        __slots__ = ("transforms",)

        def __init__(self, transforms: Any) -> None:
            self.transforms = transforms

    return object_poses(lambda data: _Message(transforms_of(data)))
